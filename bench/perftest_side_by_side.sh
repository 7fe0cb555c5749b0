#!/usr/bin/env bash
# perftest beside tw-pingpong, in one soft-RoCE guest, on the same two rxe
# devices (rxe1 -> rxe0 across the veth), same sizes and iteration counts:
# ib_write_lat vs tw-pingpong latency (2 B), ib_write_bw vs tw-pingpong --bw
# (64 KiB), and UCX (bench/ucx_pingpong, UCP puts over rc_verbs, the same
# devices and GID index) where it was built. UCX connects through its
# connection manager (rdmacm; --server/--client): ucx_perftest's worker-
# address wire-up needs ud_verbs as its auxiliary transport, and on rxe that
# UD wire-up times out ("UD endpoint ... unhandled timeout error").
# Prints the reports one under the other, then the ratios: of the medians over
# the rounds, and the median of the rounds' own ratios (a round runs the three
# sides in an order that rotates, so none always goes first). Then UCX's and
# tilewire's latency loops in one launch (ucx_pingpong --beside, alternating
# in blocks), where both share the guest's mode of the moment.
#
#   bench/perftest_side_by_side.sh [BUILD_DIR] [ROUNDS]     (on the host)
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
build=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-3}
if [ -z "${TW_GUEST_DEVS:-}" ]; then
  exec "$here/../tools/softroce-vm/run" -s 4 -m 1024 -t $((300 + 60 * rounds)) -C "$build" -- "$here/perftest_side_by_side.sh" "$build" "$rounds"
fi

lat_size=2 bw_size=65536 iters=1000 beside_n=15000 beside_launches=3
d0=$TW_GUEST_RXE0 d1=$TW_GUEST_RXE1 g0=$TW_GUEST_GID0 g1=$TW_GUEST_GID1 ip0=$TW_GUEST_IP0 ip1=$TW_GUEST_IP1
run_pair() {  # server args / client args: perftest over the veth
  "$@" -d "$d0" -x "$g0" > /tmp/server.out 2>&1 &
  local spid=$!
  local n
  for n in {1..100}; do ss -ltn 2>/dev/null | grep -q ':18515 ' && break; sleep 0.1; done
  "$@" -d "$d1" -x "$g1" "$ip0" > /tmp/client.out 2>&1
  wait $spid
  cat /tmp/client.out
}
# ucx_pingpong: rank 0 on rxe0 listens on its address, rank 1 on rxe1
# connects from its own; prints column COLUMN of the report's SIZE row
# (ucx COLUMN SIZE ucx_pingpong-options; "missing" if
# not built, "failed" if it did not run).
ucx_run() {
  UCX_TLS=rc_verbs,self UCX_IB_GID_INDEX=$g0 "$build/tools/tw-run" -n 2 sh -c \
    "UCX_NET_DEVICES=\$( [ \"\$TW_RANK\" = 0 ] && echo $d0 || echo $d1 ):1 exec '$build/bench/ucx_pingpong' --server $ip0 --client $ip1 $*" \
    > /tmp/ucx.out 2>&1 || true
}
ucx() {
  [ -x "$build/bench/ucx_pingpong" ] || { echo missing; return; }
  local column=$1 size=$2; shift 2
  ucx_run "$@"
  sed 's/^\[0\] //' /tmp/ucx.out | awk -v c="$column" -v s="$size" '$1==s && NF>=c {print $c; found=1} END {if (!found) print "failed"}' | tail -1
}
# UCX's latency loop and tilewire's in one launch (ucx_pingpong --beside,
# alternating in blocks), where both share the guest's mode: UCX's best,
# tilewire's best, and the median of the launch's cycles' own ratios.
beside() {
  [ -x "$build/bench/ucx_pingpong" ] || { echo missing; return; }
  ucx_run --beside "ibverbs:$d0,ibverbs:$d1" -s $lat_size -n $beside_n --json
  sed 's/^\[0\] //' /tmp/ucx.out | python3 -c 'import json, sys
for line in sys.stdin:
    if line.startswith("{"):
        r = json.loads(line)["results"][-1]
        print("%.2f %.2f %.3f" % (r["ucx_best_us"], r["tilewire_best_us"], r["ratio_by_cycle"]["median"]))' | tail -1
}
tw() { "$build/tools/tw-run" -n 2 "$build/bench/tw-pingpong" -d "ibverbs:$d0,ibverbs:$d1" "$@" 2>/dev/null | sed 's/^\[0\] //'; }

# One measurement each, run in the round's order: the guest's speed drifts
# within a round as well as between rounds, and the side that always ran
# first would carry the drift. A perftest that failed (its row says "inf")
# counts as missing.
lat_perftest() {
  out=$(run_pair ib_write_lat -s $lat_size -n $iters -F); echo "$out"
  pl[$r]=$(awk -v s=$lat_size '$1==s && NF>=5 && $5!="inf" {print $5}' <<<"$out" | tail -1)
}
lat_tw() {
  out=$(tw -s $lat_size -n $iters); echo "$out"
  tl[$r]=$(awk -v s=$lat_size '$1==s && NF>=5 {print $5}' <<<"$out" | tail -1)
}
lat_ucx() {
  ul[$r]=$(ucx 5 $lat_size -s $lat_size -n $iters); echo "ucx_pingpong UCP put latency $lat_size B: t_typical ${ul[$r]} us"
}
bw_perftest() {
  out=$(run_pair ib_write_bw -s $bw_size -n $iters -F); echo "$out"
  pb[$r]=$(awk -v s=$bw_size '$1==s && NF>=4 && $4!="inf" {print $4}' <<<"$out" | tail -1)
}
bw_tw() {
  out=$(tw --bw -s $bw_size -n $iters); echo "$out"
  tb[$r]=$(awk -v s=$bw_size '$1==s && NF>=3 {print $3}' <<<"$out" | tail -1)
}
bw_ucx() {
  ub[$r]=$(ucx 3 $bw_size --bw -s $bw_size -n $iters); echo "ucx_pingpong UCP put bandwidth $bw_size B: ${ub[$r]} MB/s"
}
sides=(perftest tw ucx)
declare -A pl tl pb tb ul ub
for r in $(seq 1 "$rounds"); do
  order=("${sides[@]:$(( (r - 1) % 3 ))}" "${sides[@]:0:$(( (r - 1) % 3 ))}")
  echo "=== round $r of $rounds: latency, $lat_size B, $iters iterations (order: ${order[*]})"
  for side in "${order[@]}"; do "lat_$side"; done
  echo "=== round $r of $rounds: bandwidth, $bw_size B, $iters iterations (order: ${order[*]})"
  for side in "${order[@]}"; do "bw_$side"; done
done
median() { printf '%s\n' "$@" | grep -E '^[0-9.]+$' | sort -g | awk '{a[NR]=$1} END {if (NR == 0) print "-"; else print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
# The median over rounds of tilewire's ratio within each round (ROUND_A
# tilewire's array name, ROUND_B the peer's), rounds where either is missing
# left out: a drift between rounds moves both sides of a round alike.
paired() {
  local -n a=$1 b=$2
  local k ratios=()
  for k in $(seq 1 "$rounds"); do
    [[ "${a[$k]:-}" =~ ^[0-9.]+$ && "${b[$k]:-}" =~ ^[0-9.]+$ ]] || continue
    ratios+=("$(awk -v x="${a[$k]}" -v y="${b[$k]}" 'BEGIN{ if (y > 0) printf "%.4f", x / y }')")
  done
  if [ ${#ratios[@]} -gt 0 ]; then printf '%.3f' "$(median "${ratios[@]}")"; else echo -; fi
}
ratio() { awk -v a="$1" -v b="$2" 'BEGIN{ if (a+0 > 0 && b+0 > 0) printf "%.3f", a / b; else print "-" }'; }
in_rounds() { local -n v=$1; local k out=(); for k in $(seq 1 "$rounds"); do out+=("${v[$k]:-failed}"); done; echo "${out[*]}"; }
mpl=$(median "${pl[@]}") mtl=$(median "${tl[@]}") mpb=$(median "${pb[@]}") mtb=$(median "${tb[@]}")
mul=$(median "${ul[@]}") mub=$(median "${ub[@]}")
echo "=== summary ($rounds rounds, the order rotating; $d1 -> $d0 across the veth): medians over the rounds, their ratio, and the median of the rounds' own ratios"
printf '%-34s %12s %12s %8s %14s\n' "" peer tw-pingpong ratio "ratio a round"
printf '%-34s %12s %12s %8s %14s\n' "perftest write latency $lat_size B [us]" "$mpl" "$mtl" "$(ratio "$mtl" "$mpl")" "$(paired tl pl)"
printf '%-34s %12s %12s %8s %14s\n' "perftest write bandwidth $bw_size B [MB/s]" "$mpb" "$mtb" "$(ratio "$mtb" "$mpb")" "$(paired tb pb)"
printf '%-34s %12s %12s %8s %14s\n' "UCX put latency $lat_size B [us]" "$mul" "$mtl" "$(ratio "$mtl" "$mul")" "$(paired tl ul)"
printf '%-34s %12s %12s %8s %14s\n' "UCX put bandwidth $bw_size B [MB/s]" "$mub" "$mtb" "$(ratio "$mtb" "$mub")" "$(paired tb ub)"
echo "per round: perftest lat $(in_rounds pl) | tw lat $(in_rounds tl) | perftest bw $(in_rounds pb) | tw bw $(in_rounds tb) | ucx lat $(in_rounds ul) | ucx bw $(in_rounds ub)"
bu=() bt=() br=()
for k in $(seq 1 $beside_launches); do
  read -r u t q <<<"$(beside)"
  echo "=== in one launch ($k of $beside_launches): ucx_pingpong --beside, $lat_size B, $beside_n iterations each side: UCX ${u:-failed} us, tw ${t:-} us, tw/UCX by cycle ${q:-}"
  [[ "${q:-}" =~ ^[0-9.]+$ ]] && { bu+=("$u"); bt+=("$t"); br+=("$q"); }
done
echo "in one launch, medians of ${#br[@]} launches: UCX $(median "${bu[@]}") us, tw-pingpong's loop $(median "${bt[@]}") us, tw/UCX by cycle $(median "${br[@]}")"
