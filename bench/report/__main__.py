"""python3 -m bench.report (from the repository's root): every benchmark and its peer in one run, interleaved where a
peer exists, written up as a Markdown report with PNG plots and the raw
figures as JSON (docs/PERFORMANCE.md has the hand-written analysis; this is
the one command that measures again).

  python3 -m bench.report [--quick | --smoke] [--softroce] [--build DIR] [--out DIR] [--compare OLD.json]

--quick takes a few minutes (fewer launches, sizes and iterations); the
default is the thorough run; --smoke is the least run that fills every
section (one launch, a few iterations: its figures mean nothing, it checks
that the benchmarks and the report still fit together). --compare puts an earlier results.json beside
this run and marks every figure that moved by more than its own spread.
Exit status: 0, or 1 if one of tilewire's own runs failed (a peer's failure
is reported, not fatal), 2 for bad arguments."""

import argparse
import datetime
import json
import os
import shlex
import sys

from . import machine, plots
from .areas_compositing import Accuracy, Compositor, Frame, PipelineLatency, Router
from .areas_relay import Relay
from .areas_transport import Barrier, PingPong, SoftRoce
from .compare import compare
from .context import Context
from .render import report_markdown
from .runner import Runner

# The repository: bench/report/ is two levels below it.
REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

AREAS = (PingPong, Barrier, Compositor, Accuracy, Router, PipelineLatency, Frame, Relay, SoftRoce)


def main(argv):
    repo = REPO
    ap = argparse.ArgumentParser(prog="python3 -m bench.report", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a run of a few minutes")
    ap.add_argument("--smoke", action="store_true", help="the least run that fills every section (no real figures)")
    ap.add_argument("--softroce", action="store_true", help="also perftest and UCX in the soft-RoCE guest")
    ap.add_argument("--build", default=os.path.join(repo, "build", "default"), help="the build to measure")
    ap.add_argument("--out", default=os.path.join(repo, "report"), help="where REPORT.md, the plots and "
                    "results.json go (default: report/)")
    ap.add_argument("--compare", metavar="OLD.json", help="an earlier report's results.json")
    ap.add_argument("--only", nargs="+", metavar="AREA", choices=[a.id for a in AREAS],
                    help="just these areas")
    args = ap.parse_args(argv)
    build = os.path.abspath(args.build)
    if not os.access(os.path.join(build, "bench", "tw-pingpong"), os.X_OK):
        ap.error(f"no benchmarks in {build} (build them: cmake --preset default && cmake --build build/default)")
    old = None
    if args.compare:
        try:
            with open(args.compare) as f:
                old = json.load(f)
        except (OSError, json.JSONDecodeError) as e:
            ap.error(f"--compare {args.compare}: {e}")
    out = os.path.abspath(args.out)
    os.makedirs(out, exist_ok=True)

    ctx = Context(build, args.quick, args.softroce, repo, smoke=args.smoke)
    areas = [a(ctx) for a in AREAS if not args.only or a.id in args.only]
    steps = [s for a in areas for s in a.steps()]
    raw = os.path.join(out, "raw")
    results = Runner(raw).run_all(steps)  # everything runs first; the reading comes after

    report = {
        "command": "python3 -m bench.report " + " ".join(shlex.quote(a) for a in argv),
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        "mode": "smoke" if args.smoke else "quick" if args.quick else "thorough",
        "machine": machine.describe(build),
        "sections": [a.section(results, raw) for a in areas],
    }
    plots.draw(report, out)
    comparison = None
    if old is not None:
        comparison, _ = compare(old, report, args.compare)
    with open(os.path.join(out, "results.json"), "w") as f:
        json.dump(report, f, indent=1)
    with open(os.path.join(out, "REPORT.md"), "w") as f:
        f.write(report_markdown(report, comparison))
    ours_failed = [k for k, r in results.items() if not r.ok and not r.step.peer]
    print(f"bench.report: {os.path.join(out, 'REPORT.md')} ({len(steps)} runs"
          + (f"; tilewire's own runs failed: {', '.join(ours_failed)}" if ours_failed else "") + ")")
    return 1 if ours_failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
