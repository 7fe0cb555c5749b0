#!/usr/bin/env bash
# What a rank holds for the transport against N, with connections on demand:
# tw-pipeline over a layout where each image overlaps a few others (--layout
# wall: a grid of images, each a quarter larger than its cell), N = 2..64 on
# the default transport (oversubscribed past the host's CPUs, marked), ROUNDS
# launches each; per N the medians over launches of: connected peers (the
# largest of any rank, and the mean), receive rings of the largest rank, the
# first frame (which connects) and the steady frame. With OLD_BUILD (a build
# of an earlier tilewire) its tw-pipeline runs interleaved with this one.
#
#   bench/connections_sweep.sh [BUILD_DIR] [ROUNDS] [N...]
#   OLD_BUILD=/tmp/old/build/default bench/connections_sweep.sh
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
b=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-3}
shift 2 2>/dev/null || shift $#
ns=("${@:-2 4 8 16 32 64}")
[ ${#ns[@]} -gt 0 ] || ns=(2 4 8 16 32 64)
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
builds=("$b")
[ -n "${OLD_BUILD:-}" ] && builds+=("$(cd "$OLD_BUILD" && pwd)")
args=(--layout wall --frames 40 --warmup 5 --json)
echo "connections_sweep: $(uname -r), $(nproc) CPUs, tw-pipeline ${args[*]}, $rounds launches each"
# Capture every launch first; parse after (nothing runs beside a launch).
for n in ${ns[@]}; do
  for r in $(seq 1 "$rounds"); do
    for i in "${!builds[@]}"; do
      f="$out/$i-$n-$r.json"
      if ! "${builds[$i]}/tools/tw-run" -n "$n" "${builds[$i]}/bench/tw-pipeline" "${args[@]}" \
          > "$f" 2> "$out/err" ; then
        echo "connections_sweep: N=$n launch $r of ${builds[$i]} failed:" >&2
        tail -3 "$out/err" >&2
        rm -f "$f"
      fi
    done
  done
done
python3 - "$out" "$(nproc)" "${#builds[@]}" "${builds[@]}" <<'EOF'
import glob, json, os, statistics, sys
out, cpus, nb, builds = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), sys.argv[4:]
def rows(i, n):
    r = []
    for f in sorted(glob.glob(f"{out}/{i}-{n}-*.json")):
        for line in open(f):
            line = line.strip().removeprefix("[0] ")
            if line.startswith("{"):
                r.append(json.loads(line))
    return r
ns = sorted({int(os.path.basename(f).split("-")[1]) for f in glob.glob(f"{out}/*.json")})
med = lambda rs, k: statistics.median(x.get(k, 0) for x in rs)
for i in range(nb):
    print(f"\n{builds[i]}")
    print("| N | peers max | peers mean | receive rings max (MiB) | registered max (MiB) | "
          "first frame (ms) | steady frame median (ms) | launches |")
    print("|---|---|---|---|---|---|---|---|")
    for n in ns:
        rs = rows(i, n)
        if not rs:
            print(f"| {n} | failed | | | | | | 0 |")
            continue
        mark = " (oversubscribed)" if n > cpus else ""
        print(f"| {n}{mark} | {med(rs, 'connected_peers_max'):.0f} | "
              f"{med(rs, 'connected_peers_mean'):.1f} | "
              f"{med(rs, 'receive_bytes_max') / 2**20:.1f} | "
              f"{med(rs, 'registered_bytes_max') / 2**20:.1f} | "
              f"{med(rs, 'first_frame_us') / 1e3:.2f} | {med(rs, 'frame_us_median') / 1e3:.2f} | "
              f"{len(rs)} |")
EOF
