#!/usr/bin/env bash
# tw-pingpong on shm beside its floor (shm_floor), UCX (UCX_TLS=sm,self:
# ucx_perftest's ucp_put_lat / ucp_put_bw, and bench/ucx_pingpong, the same
# UCP puts with tw-pingpong's method and statistics) and Open MPI (mpi_pingpong),
# interleaved over several launches because figures on a small VM swing 2-3x
# between launches: half round trip at 8 B, 4 KiB and 64 KiB (typical: the
# median), bandwidth at 4 MiB (and with --touch, the receiver reading every
# byte of each message before it answers, for the floor, tilewire and
# ucx_pingpong; ucx_perftest and mpi_pingpong have no such mode); medians
# over launches and tilewire's ratio to each (the floor's, tilewire's and
# ucx_pingpong's latencies read from --json, to 0.1 ns). Every side is
# pinned to cores 0 and 1. A peer that is not installed is reported missing.
# Then the same latencies in one launch (ucx_pingpong --beside shm: UCX's
# loop and tilewire's alternating in blocks, each at its best count of
# pauses a poll), where both sides share the placement of the host's two
# vCPUs, which changes from launch to launch (0.06 to 0.5 us at 8 B here):
# per size the medians over launches of each side's figure and of the
# launches' own ratios (the median over each launch's cycles).
#
#   bench/shm_side_by_side.sh [BUILD_DIR] [ROUNDS]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
b=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-5}
lat_n=20000 bw_n=200 big=$((4 << 20)) beside_n=150000
sizes=(8 4096 65536)
mpi=(mpirun --allow-run-as-root --oversubscribe -np 2 --bind-to core)
have_mpi=0; [ -x "$b/bench/mpi_pingpong" ] && command -v mpirun > /dev/null && have_mpi=1
have_ucx=0; command -v ucx_perftest > /dev/null && have_ucx=1
have_ucxp=0; [ -x "$b/bench/ucx_pingpong" ] && have_ucxp=1
ucxp() { UCX_TLS=sm,self "$b/tools/tw-run" -n 2 "$b/bench/ucx_pingpong" "$@" 2>/dev/null; }
col() { awk -v s="$1" -v c="$2" '{sub(/^\[0\] /, "")} $1==s && NF>=c {print $c}' | tail -1; }
# The typical latency from a --json report, to four decimals (the text
# table's two would round 0.345 and 0.354 alike: a 3% ratio at 4 KiB).
typical() {
  sed 's/^\[0\] //' | python3 -c 'import json, sys
for line in sys.stdin:
    if line.startswith("{"): print("%.4f" % json.loads(line)["results"][-1]["t_typical_us"])' | tail -1
}
# ucx_perftest: server on core 1, client on core 0; the figure is the
# "Final:" row's column $1 (3: 50th percentile latency, 6: average MB/s).
ucx() {
  local test=$1 size=$2 iters=$3 column=$4 port
  port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
  UCX_TLS=sm,self taskset -c 1 ucx_perftest -p "$port" > /dev/null 2>&1 &
  local server=$!
  for _ in $(seq 1 100); do ss -ltnH "sport = :$port" | grep -q . && break; sleep 0.05; done
  UCX_TLS=sm,self taskset -c 0 ucx_perftest -p "$port" 127.0.0.1 -t "$test" -s "$size" -n "$iters" 2>/dev/null |
    awk -v c="$column" '$1=="Final:" {print $c}'
  wait "$server" 2> /dev/null || true
}
# ucx_pingpong --beside's row: UCX's best, tilewire's best, the ratio by cycle.
beside() {
  sed 's/^\[0\] //' | python3 -c 'import json, sys
for line in sys.stdin:
    if line.startswith("{"):
        r = json.loads(line)["results"][-1]
        print("%.4f %.4f %.3f" % (r["ucx_best_us"], r["tilewire_best_us"], r["ratio_by_cycle"]["median"]))' | tail -1
}
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
declare -A fl tl ul ml pl bu bt br
declare -a fb tb ub mb fbt tbt pb pbt
for r in $(seq 1 "$rounds"); do
  line="round $r:"
  for s in "${sizes[@]}"; do
    out=$("$b/bench/shm_floor" -s "$s" -n $lat_n --json); fl[$s]+=" $(typical <<<"$out")"
    out=$("$b/tools/tw-run" -n 2 "$b/bench/tw-pingpong" -d shm -s "$s" -n $lat_n --json 2>/dev/null)
    tl[$s]+=" $(typical <<<"$out")"
    [ $have_ucx = 1 ] && ul[$s]+=" $(ucx ucp_put_lat "$s" $lat_n 3)"
    [ $have_ucxp = 1 ] && { out=$(ucxp -s "$s" -n $lat_n --json); pl[$s]+=" $(typical <<<"$out")"; }
    [ $have_mpi = 1 ] && ml[$s]+=" $("${mpi[@]}" "$b/bench/mpi_pingpong" -s "$s" -n $lat_n 2>/dev/null | col "$s" 5)"
    if [ $have_ucxp = 1 ]; then
      read -r u t q <<<"$(ucxp --beside shm -s "$s" -n $beside_n --json | beside)"
      bu[$s]+=" $u" bt[$s]+=" $t" br[$s]+=" $q"
    fi
    line+=" $s B [us] floor ${fl[$s]##* } tw ${tl[$s]##* } ucx ${ul[$s]:+${ul[$s]##* }} ucx_pingpong ${pl[$s]:+${pl[$s]##* }} mpi ${ml[$s]:+${ml[$s]##* }} beside: tw ${bt[$s]:+${bt[$s]##* }} ucx ${bu[$s]:+${bu[$s]##* }} |"
  done
  fb+=("$("$b/bench/shm_floor" --bw -s $big -n $bw_n | col $big 4)")
  tb+=("$("$b/tools/tw-run" -n 2 "$b/bench/tw-pingpong" -d shm --bw -s $big -n $bw_n 2>/dev/null | col $big 4)")
  # ucx_perftest's MB/s are 2^20 bytes a second; GB/s here are 10^9, as tw-pingpong's.
  [ $have_ucx = 1 ] && ub+=("$(ucx ucp_put_bw $big $bw_n 6 | awk '{printf "%.2f", $1 * 1048576 / 1e9}')")
  [ $have_ucxp = 1 ] && pb+=("$(ucxp --bw -s $big -n $bw_n | col $big 4)")
  [ $have_mpi = 1 ] && mb+=("$("${mpi[@]}" "$b/bench/mpi_pingpong" --bw -s $big -n $bw_n 2>/dev/null | col $big 4)")
  # The data used: the receiver reads every byte before it answers (window 1).
  fbt+=("$("$b/bench/shm_floor" --bw --touch -s $big -n $bw_n | col $big 4)")
  tbt+=("$("$b/tools/tw-run" -n 2 "$b/bench/tw-pingpong" -d shm --bw --touch -s $big -n $bw_n 2>/dev/null | col $big 4)")
  [ $have_ucxp = 1 ] && pbt+=("$(ucxp --bw --touch -s $big -n $bw_n | col $big 4)")
  echo "$line 4 MiB [GB/s] floor ${fb[-1]} tw ${tb[-1]} ucx ${ub[-1]:-} ucx_pingpong ${pb[-1]:-} mpi ${mb[-1]:-} | touched: floor ${fbt[-1]} tw ${tbt[-1]} ucx_pingpong ${pbt[-1]:-}"
done
ratio() { awk -v a="$1" -v b="$2" 'BEGIN{ if (b > 0) printf "%.2f", a / b; else printf "-" }'; }
missing() { [ "$1" = 1 ] && echo "" || echo " (not installed)"; }
shown() { [ "$1" = 0 ] && echo missing || echo "$1 $2"; }
echo "medians of $rounds interleaved launches ($(nproc) CPUs, cores 0 and 1; ucx_perftest$(missing $have_ucx), ucx_pingpong$(missing $have_ucxp), Open MPI$(missing $have_mpi)):"
echo "| size | floor | tw-pingpong | UCX put (ucx_perftest) | UCX put (ucx_pingpong) | Open MPI | tw/floor | tw/UCX perftest | tw/UCX pingpong | tw/MPI |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for s in "${sizes[@]}"; do
  f=$(median ${fl[$s]}) t=$(median ${tl[$s]})
  u=$([ $have_ucx = 1 ] && median ${ul[$s]} || echo 0) m=$([ $have_mpi = 1 ] && median ${ml[$s]} || echo 0)
  p=$([ $have_ucxp = 1 ] && median ${pl[$s]} || echo 0)
  echo "| $s B half RTT | $f us | $t us | $(shown "$u" us) | $(shown "$p" us) | $(shown "$m" us) | $(ratio "$t" "$f") | $(ratio "$t" "$u") | $(ratio "$t" "$p") | $(ratio "$t" "$m") |"
done
F=$(median "${fb[@]}") T=$(median "${tb[@]}")
U=$([ $have_ucx = 1 ] && median "${ub[@]}" || echo 0) M=$([ $have_mpi = 1 ] && median "${mb[@]}" || echo 0)
P=$([ $have_ucxp = 1 ] && median "${pb[@]}" || echo 0)
echo "| 4 MiB bandwidth | $F GB/s | $T GB/s | $(shown "$U" GB/s) | $(shown "$P" GB/s) | $(shown "$M" GB/s) | $(ratio "$T" "$F") | $(ratio "$T" "$U") | $(ratio "$T" "$P") | $(ratio "$T" "$M") |"
F=$(median "${fbt[@]}") T=$(median "${tbt[@]}") P=$([ $have_ucxp = 1 ] && median "${pbt[@]}" || echo 0)
echo "| 4 MiB bandwidth, the receiver reads every byte (window 1) | $F GB/s | $T GB/s | no touch mode in ucx_perftest | $(shown "$P" GB/s) | no touch mode in mpi_pingpong | $(ratio "$T" "$F") | - | $(ratio "$T" "$P") | - |"
if [ $have_ucxp = 1 ]; then
  echo "in one launch (ucx_pingpong --beside shm, $beside_n iterations each side), medians of $rounds launches:"
  echo "| size | tilewire | UCX put | tw/UCX | tw/UCX by launch (each launch's median over its cycles) |"
  echo "|---|---|---|---|---|"
  for s in "${sizes[@]}"; do
    t=$(median ${bt[$s]}) u=$(median ${bu[$s]})
    echo "| $s B half RTT | $t us | $u us | $(ratio "$t" "$u") | $(median ${br[$s]}) |"
  done
fi
