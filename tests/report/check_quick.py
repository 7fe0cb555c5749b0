#!/usr/bin/python3
"""Runs `python3 -m bench.report --smoke` (or --quick) on a build and checks the
report's structure (never its speed): every area's section, its table or a
reason, the plots, results.json with every section, and each figure's
command.

  check_quick.py REPO BUILD OUT [--quick]"""

import json
import os
import subprocess
import sys

repo, build, out = sys.argv[1:4]
mode = sys.argv[4] if len(sys.argv) > 4 else "--smoke"
SECTIONS = {
    "pingpong": "## Ping-pong on shared memory",
    "barrier": "## Barrier and routing-record exchange",
    "compositor": "## Compositing kernels against pixman, the compiler, memcpy and the triad",
    "accuracy": "## Speed against error",
    "router": "## Router",
    "pipeline_latency": "## Pipeline latency against the (p + N - 1) dt model",
    "frame": "## End-to-end frame",
    "relay": "## The image relay: frame rate with viewers, speed against error on the wire",
    "softroce": "## Soft-RoCE guest: perftest and UCX beside tilewire",
}
PLOTS = ("pingpong_latency.png", "pingpong_bandwidth.png", "barrier.png", "accuracy.png",
         "pipeline_latency.png", "frame_vs_n.png")

status = subprocess.run([sys.executable, "-m", "bench.report", mode, "--build", build, "--out", out],
                        cwd=repo).returncode
problems = [] if status == 0 else [f"python3 -m bench.report exited with {status}"]
with open(os.path.join(out, "REPORT.md")) as f:
    md = f.read()
with open(os.path.join(out, "results.json")) as f:
    report = json.load(f)
ids = [s["id"] for s in report["sections"]]
for sid, title in SECTIONS.items():
    if title not in md:
        problems.append(f"REPORT.md has no section '{title}'")
    if sid not in ids:
        problems.append(f"results.json has no section '{sid}'")
for s in report["sections"]:
    if s["id"] != "softroce" and not s["figures"]:
        problems.append(f"section {s['id']}: no figures")
    for fig in s["figures"]:
        for role in ("ours", "peer"):
            sd = fig.get(role)
            if sd is None or sd.get("missing"):
                continue
            if not sd.get("command"):
                problems.append(f"{s['id']}: '{fig['name']}' ({sd['label']}) names no command")
            if role == "ours" and not sd["values"]:
                problems.append(f"{s['id']}: '{fig['name']}': tilewire has no figure ({sd.get('failed')})")
for p in PLOTS:
    path = os.path.join(out, p)
    if not os.path.exists(path) or os.path.getsize(path) < 1000:
        problems.append(f"plot {p} not written")
    elif f"]({p})" not in md:
        problems.append(f"plot {p} not shown in REPORT.md")
if "not run: pass --softroce" not in md.lower():
    problems.append("the soft-RoCE section does not say it was not run")
for p in problems:
    print("check_quick:", p)
print(f"check_quick: {len(report['sections'])} sections, "
      f"{sum(len(s['figures']) for s in report['sections'])} figures, {len(problems)} problems")
sys.exit(1 if problems else 0)
