#!/usr/bin/env bash
# tw-pipeline beside IceT 2.2 (icet_peer) on the same full-overlap images,
# interleaved over several launches per rank count: tilewire speed-first
# (RGBA8 throughout) and with the default error budget, IceT with each
# single-image strategy (the best one counts); medians of the per-launch
# medians, and tilewire's ratio to IceT's best. Both sides pinned alike.
# icet_peer is built only when CMake found IceT (-DIceT_DIR=...).
#
#   bench/icet_side_by_side.sh [BUILD_DIR] [ROUNDS] [N...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
b=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-3}
shift 2 2>/dev/null || shift $#
ns=("${@:-2 4 8}")
[ ${#ns[@]} -gt 0 ] || ns=(2 4 8)
[ -x "$b/bench/icet_peer" ] || { echo "icet_side_by_side: $b/bench/icet_peer not built (configure with -DIceT_DIR=<IceT's cmake dir>)" >&2; exit 2; }
pin=(--map-by core:OVERSUBSCRIBE --bind-to core:overload-allowed)
strategies=(automatic bswap radixk tree)
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
field() { grep -o "\"$1\":[0-9.e+-]*" | tail -1 | cut -d: -f2; }
for n in ${ns[@]}; do
  env=()
  [ "$n" -gt "$(nproc)" ] && env=(OMPI_MCA_mpi_yield_when_idle=1)
  declare -a sp=() df=() ib=()
  declare -A is=()
  for r in $(seq 1 "$rounds"); do
    # Output captured first, parsed after: nothing runs beside a timed launch.
    a=$("$b/tools/tw-run" -n "$n" "$b/bench/tw-pipeline" --budget speed -n 100 --no-floor --json 2>&1)
    c=$("$b/tools/tw-run" -n "$n" "$b/bench/tw-pipeline" --budget default -n 100 --no-floor --json 2>&1)
    sp+=("$(field frame_us_median <<< "$a")"); df+=("$(field frame_us_median <<< "$c")")
    best=""
    for s in "${strategies[@]}"; do
      o=$(env "${env[@]}" mpirun --allow-run-as-root --oversubscribe "${pin[@]}" -np "$n" "$b/bench/icet_peer" --strategy "$s" -n 100 --json 2>&1)
      v=$(field frame_us_median <<< "$o")
      is[$s]="${is[$s]:-} $v"
      best=$(awk -v a="$v" -v b="$best" 'BEGIN{print (b=="" || a<b) ? a : b}')
    done
    ib+=("$best")
    echo "N=$n round $r: tilewire speed-first ${sp[-1]} us, default budget ${df[-1]} us | IceT best ${ib[-1]} us"
  done
  S=$(median "${sp[@]}") D=$(median "${df[@]}") I=$(median "${ib[@]}")
  per=""
  for s in "${strategies[@]}"; do per+=" $s $(median ${is[$s]})"; done
  printf 'N=%s medians of %s interleaved launches: tilewire speed-first %s us (%.2fx IceT), default budget %s us (%.2fx) | IceT best %s us (%s )\n' \
    "$n" "$rounds" "$S" "$(awk -v a="$S" -v b="$I" 'BEGIN{print a/b}')" "$D" "$(awk -v a="$D" -v b="$I" 'BEGIN{print a/b}')" "$I" "$per"
  unset is
done
