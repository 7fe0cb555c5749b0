#!/usr/bin/env python3
"""A stalled viewer costs the pipeline nothing: tw-demo --serve runs a fixed
number of frames while one viewer completes the WebSocket handshake and never
reads, and another reads everything. Asserts the demo finishes every frame
(exit 0), the reading viewer receives the last frame, and the stalled one had
frames dropped for it rather than holding anything up.

usage: stalled_viewer_test.py TW_RUN TW_DEMO
"""
import json
import re
import socket
import subprocess
import sys
import threading
import time

import websocket

FRAMES = 30


def main():
    tw_run, tw_demo = sys.argv[1:3]
    demo = subprocess.Popen([tw_run, "-n", "4", "--timeout", "300", tw_demo, "--size", "384x384",
                             "--voxels", "64", "--codec", "png", "--serve", "127.0.0.1:0",
                             "--frames", str(FRAMES)],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    lines = []
    for line in demo.stdout:
        lines.append(line)
        m = re.search(r"watch and steer at http://([\d.]+):(\d+)/\?token=(\w+)", line)
        if m:
            break
    assert m, "no relay address:\n" + "".join(lines)
    host, port, token = m.group(1), int(m.group(2)), m.group(3)

    stalled = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    stalled.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4096)
    stalled.connect((host, port))
    stalled.sendall((f"GET /ws?token={token} HTTP/1.1\r\nHost: {host}:{port}\r\n"
                     "Upgrade: websocket\r\nConnection: Upgrade\r\n"
                     "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n"
                     "Sec-WebSocket-Version: 13\r\n\r\n").encode())

    seen = []
    def read():
        ws = websocket.create_connection(f"ws://{host}:{port}/ws?token={token}", timeout=120)
        try:
            while True:
                msg = ws.recv()
                if isinstance(msg, str):
                    seen.append(json.loads(msg)["meta"]["frame"])
        except Exception:
            pass
    reader = threading.Thread(target=read, daemon=True)
    reader.start()

    for line in demo.stdout:
        lines.append(line)
    status = demo.wait(300)
    out = "".join(lines)
    assert status == 0, f"tw-demo exited {status}:\n{out[-3000:]}"
    assert f"tw-demo: {FRAMES} frames, medians" in out, out[-3000:]
    # The relay closes its viewers when the demo ends, maybe in the middle of
    # the last frames: the reader saw most, up to near the end.
    reader.join(30)
    assert len(seen) >= FRAMES // 2 and seen[-1] >= FRAMES - 4, \
        f"the reading viewer saw {len(seen)} frames, the last {seen[-5:]}"
    m = re.search(r"relay: (\d+) frames published, (\d+) sent to viewers, (\d+) dropped", out)
    assert m and int(m.group(1)) == FRAMES, out[-2000:]
    assert int(m.group(3)) > 0, "nothing was dropped for the stalled viewer: " + m.group(0)
    stalled.close()
    print(f"stalled viewer: {FRAMES} frames done, reader saw {len(seen)} (last {seen[-1]}); "
          f"{m.group(0)}")


if __name__ == "__main__":
    main()
