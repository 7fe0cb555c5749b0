#!/usr/bin/env python3
"""relay_viewers: the pipeline's frame rate with 0, 1 and 8 viewers on the relay.

Runs tw-demo --serve (4 ranks, 512x512 by default) once per viewer count per
round, interleaved round by round, with that many WebSocket viewers reading
every frame; the frame rate is taken from the times rank 0 prints its frame
lines, after the first 10 frames (connections and page faults). Prints each
launch, then the median per viewer count and what each viewer received.

usage: bench/relay_viewers.py BUILD_DIR [--rounds 3] [--frames 60] [--size 512x512] [--viewers 0,1,8] [--json]
"""
import argparse
import json
import re
import statistics
import subprocess
import threading
import time

import websocket


def launch(build, size, frames, viewers):
    cmd = [f"{build}/tools/tw-run", "-n", "4", "--timeout", "600", f"{build}/tools/tw-demo",
           "--size", size, "--serve", "127.0.0.1:0", "--frames", str(frames)]
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    m = None
    for line in p.stdout:
        m = re.search(r"watch and steer at http://([\d.]+):(\d+)/\?token=(\w+)", line)
        if m:
            break
    if not m:
        raise SystemExit("relay_viewers: tw-demo printed no relay address")
    host, port, token = m.groups()
    got = [0] * viewers

    def view(i):
        ws = websocket.create_connection(f"ws://{host}:{port}/ws?token={token}", timeout=600)
        try:
            while True:
                if isinstance(ws.recv(), str):
                    got[i] += 1
        except Exception:
            pass

    for i in range(viewers):
        threading.Thread(target=view, args=(i,), daemon=True).start()
    stamps = []
    for line in p.stdout:  # timestamps as the lines arrive; parsed, not stored
        if re.search(r"\] frame \d+/", line):
            stamps.append(time.monotonic())
    if p.wait() != 0 or len(stamps) < 12:
        raise SystemExit(f"relay_viewers: tw-demo failed (exit {p.returncode})")
    return (len(stamps) - 11) / (stamps[-1] - stamps[10]), got


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("build")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--viewers", default="0,1,8")
    ap.add_argument("--json", action="store_true", help="also one JSON line with every launch")
    a = ap.parse_args()
    counts = [int(v) for v in a.viewers.split(",")]
    fps = {v: [] for v in counts}
    print(f"relay_viewers: tw-demo --serve, 4 ranks, {a.size}, {a.frames} frames a launch, "
          f"{a.rounds} rounds interleaved")
    for r in range(a.rounds):
        for v in counts:
            f, got = launch(a.build, a.size, a.frames, v)
            fps[v].append(f)
            print(f"round {r + 1}: {v} viewers: {f:.2f} frames/s; frames per viewer {got}")
    if a.json:
        print(json.dumps({"program": "relay_viewers", "size": a.size, "frames": a.frames, "ranks": 4,
                          "results": [{"viewers": v, "fps": fps[v]} for v in counts]}))
    for v in counts:
        print(f"{v} viewers: median {statistics.median(fps[v]):.2f} frames/s "
              f"(min {min(fps[v]):.2f}, max {max(fps[v]):.2f})")


if __name__ == "__main__":
    main()
