#!/usr/bin/env bash
# tw-pingpong on shm beside its floor (shm_floor) and Open MPI (mpi_pingpong),
# interleaved over several launches because figures on a small VM swing 2-3x
# between launches: 8 B latency and 4 MiB bandwidth, medians and ratios.
#
#   bench/shm_side_by_side.sh [BUILD_DIR] [ROUNDS]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
b=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-5}
lat_n=20000 bw_n=200 big=$((4 << 20))
mpi=(mpirun --allow-run-as-root --oversubscribe -np 2 --bind-to core)
col() { awk -v s="$1" -v c="$2" '{sub(/^\[0\] /, "")} $1==s && NF>=c {print $c}' | tail -1; }
declare -a fl tl ml fb tb mb
for r in $(seq 1 "$rounds"); do
  fl+=("$("$b/bench/shm_floor" -s 8 -n $lat_n | col 8 5)")
  tl+=("$("$b/tools/tw-run" -n 2 "$b/bench/tw-pingpong" -d shm -s 8 -n $lat_n 2>/dev/null | col 8 5)")
  [ -x "$b/bench/mpi_pingpong" ] && ml+=("$("${mpi[@]}" "$b/bench/mpi_pingpong" -s 8 -n $lat_n 2>/dev/null | col 8 5)")
  fb+=("$("$b/bench/shm_floor" --bw -s $big -n $bw_n | col $big 4)")
  tb+=("$("$b/tools/tw-run" -n 2 "$b/bench/tw-pingpong" -d shm --bw -s $big -n $bw_n 2>/dev/null | col $big 4)")
  [ -x "$b/bench/mpi_pingpong" ] && mb+=("$("${mpi[@]}" "$b/bench/mpi_pingpong" --bw -s $big -n $bw_n 2>/dev/null | col $big 4)")
  echo "round $r: 8 B half RTT [us] floor ${fl[-1]} tw ${tl[-1]} mpi ${ml[-1]:-} | 4 MiB [GB/s] floor ${fb[-1]} tw ${tb[-1]} mpi ${mb[-1]:-}"
done
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
f=$(median "${fl[@]}") t=$(median "${tl[@]}") m=$(median "${ml[@]:-0}")
F=$(median "${fb[@]}") T=$(median "${tb[@]}") M=$(median "${mb[@]:-0}")
echo "medians of $rounds interleaved launches ($(nproc) CPUs):"
printf '  8 B half round trip: floor %s us, tw-pingpong %s us, Open MPI %s us -> tw/floor %.2f, tw/MPI %.2f\n' \
  "$f" "$t" "$m" "$(awk -v a="$t" -v b="$f" 'BEGIN{print a/b}')" "$(awk -v a="$t" -v b="$m" 'BEGIN{print (b>0)?a/b:0}')"
printf '  4 MiB bandwidth: floor %s GB/s, tw-pingpong %s GB/s, Open MPI %s GB/s -> tw/floor %.2f, tw/MPI %.2f\n' \
  "$F" "$T" "$M" "$(awk -v a="$T" -v b="$F" 'BEGIN{print a/b}')" "$(awk -v a="$T" -v b="$M" 'BEGIN{print (b>0)?a/b:0}')"
