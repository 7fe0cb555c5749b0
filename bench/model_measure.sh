#!/usr/bin/env bash
# bench/model_measure.sh: measures the figures tw-model predicts from, and
# the frames it is validated against, on this host (shm) or, with
# --softroce, inside the soft-RoCE guest (rxe); interleaved launches.
#
#   bench/model_measure.sh [--softroce] [--rounds R] [--build DIR] [--out DIR]
#
# Writes into OUT (default model-shm or model-rxe): latency.jsonl,
# barrier.jsonl, frames.jsonl and router.json (the benchmarks' own JSON),
# machine.json (tw-model --fit of them), and prints
#   tw-model --machine OUT/machine.json --validate OUT/frames.jsonl
# for N = 2..8 (shm) or N = 2 (rxe), with a plot in OUT/model.png.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$here/../build/default rounds=3 softroce=0 out=""
while [ $# -gt 0 ]; do
  case "$1" in
    --softroce) softroce=1; shift ;;
    --rounds) rounds=$2; shift 2 ;;
    --build) build=$(cd "$2" && pwd); shift 2 ;;
    --out) out=$2; shift 2 ;;
    -h|--help) sed -n '2,/^set -euo/p' "$0" | sed '$d; s/^# \{0,1\}//'; exit 0 ;;
    *) echo "model_measure.sh: unknown option $1 (see --help)" >&2; exit 2 ;;
  esac
done
[ -n "$out" ] || out=model-$([ "$softroce" = 1 ] && echo rxe || echo shm)
mkdir -p "$out"
out=$(cd "$out" && pwd)
run=$build/tools/tw-run bench=$build/bench

# Inside the guest (re-entered through the harness with TW_MODEL_IN_GUEST).
measure_rxe() {
  # Both ranks on rxe0 (rxe loops back inside the guest kernel).
  export TW_TRANSPORT=ibverbs:${TW_GUEST_RXE0:-rxe0}
  for r in $(seq "$rounds"); do
    echo "round $r of $rounds (rxe)" >&2
    "$run" -n 2 "$bench/tw-pipeline" --mode latency --json -n 20 --warmup 3 >>"$out/latency.jsonl"
    "$run" -n 2 "$bench/tw-barrier" --json -n 500 >>"$out/barrier.jsonl"
    "$run" -n 2 "$bench/tw-pipeline" --json -n 10 --warmup 2 -W 512 -H 512 >>"$out/frames.jsonl"
  done
}
if [ "${TW_MODEL_IN_GUEST:-0}" = 1 ]; then measure_rxe; exit 0; fi

: >"$out/latency.jsonl"; : >"$out/barrier.jsonl"; : >"$out/frames.jsonl"
if [ "$softroce" = 1 ]; then
  "$here/../tools/softroce-vm/run" -s 3 -m 1024 -t 900 -w "$out" -e TW_MODEL_IN_GUEST=1 -- \
    "$here/model_measure.sh" --rounds "$rounds" --build "$build" --out "$out"
  transport=rxe cores=3 ns=2
else
  for r in $(seq "$rounds"); do
    echo "round $r of $rounds (shm)" >&2
    for packet in 16384 65536; do
      "$run" -n 2 "$bench/tw-pipeline" --mode latency --json -n 200 --packet "$packet" >>"$out/latency.jsonl"
    done
    "$run" -n 2 "$bench/tw-barrier" --json -n 5000 >>"$out/barrier.jsonl"
    for n in 2 3 4 6 8; do
      for layout in full wall; do
        "$run" -n "$n" "$bench/tw-pipeline" --json --layout "$layout" -n 40 >>"$out/frames.jsonl"
      done
    done
  done
  transport=shm cores=$(nproc) ns=2,3,4,6,8
fi
# The router's cost does not depend on the transport: measured on the host.
"$bench/router_bench" --benchmark_filter=OneRank --benchmark_min_time=0.3 \
  --benchmark_format=json >"$out/router.json" 2>/dev/null
"$build/tools/tw-model" --fit "$out" --transport "$transport" --host-cores "$cores" >"$out/machine.json"
# The model as the benchmark ran (images in memory: nothing acquired; no
# scan-out), validated; then the wall's plot.
size=$([ "$softroce" = 1 ] && echo "-W 512 -H 512" || echo "-W 1280 -H 1024")
model() { "$build/tools/tw-model" --machine "$out/machine.json" $size --no-vsync --acquire-bpp 0 -N "$ns" \
  --validate "$out/frames.jsonl" "$@"; }
model --layout full
# Plots of the terms to 65,536 ranks with the measured frames on them.
all=$ns,16,64,256,1024,4096,16384,65536
model --layout full -N "$all" --plot "$out/model-full.png" >/dev/null
model --layout wall -N "$all" --plot "$out/model-wall.png" >/dev/null
# The projected cluster (200 Gb/s, 1.5 us hop, a core per rank; this host's
# compositing and routing rates, not the emulated guest's), 3840x2160 RGBA8
# at 60 fps.
[ "$softroce" = 1 ] && exit 0
for layout in full wall; do
  "$build/tools/tw-model" --machine cluster --rates-from "$out/machine.json" -W 3840 -H 2160 \
    --layout "$layout" -N 16,1024,4096,65536 --plot "$out/cluster-$layout.png"
done
