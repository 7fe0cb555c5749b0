#!/usr/bin/env bash
# tw-barrier beside Open MPI (mpi_barrier), interleaved over several launches
# per rank count because figures on a small VM swing 2-3x between launches:
# tree barrier vs MPI_Barrier and tree exchange vs MPI_Allgather of the same
# 32-byte records, medians of the per-launch medians, and the ratios. With
# more ranks than CPUs both sides yield when idle (OMPI_MCA_mpi_yield_when_idle).
#
#   bench/barrier_side_by_side.sh [BUILD_DIR] [ROUNDS] [N...]
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
b=$(cd "${1:-$here/../build/default}" && pwd)
rounds=${2:-5}
shift 2 2>/dev/null || shift $#
ns=("${@:-2 4 8}")
[ ${#ns[@]} -gt 0 ] || ns=(2 4 8)
[ -x "$b/bench/mpi_barrier" ] || { echo "barrier_side_by_side: $b/bench/mpi_barrier not built (Open MPI missing)" >&2; exit 2; }
# Median column (t_median) of the row whose first field is $1 (and k = $2 for the tree).
# Both sides pinned alike: tw-run binds rank r to core r % cores, and so
# does this for mpirun (overloading cores when ranks outnumber them).
pin=(--map-by core:OVERSUBSCRIBE --bind-to core:overload-allowed)
col() { awk -v a="$1" -v k="$2" '{sub(/^\[0\] /, "")} $1==a && (k=="" || $2==k) {print $6}' | tail -1; }
median() { printf '%s\n' "$@" | sort -g | awk '{a[NR]=$1} END {print (NR%2 ? a[(NR+1)/2] : (a[NR/2]+a[NR/2+1])/2)}'; }
for n in ${ns[@]}; do
  iters=$(( n <= 2 ? 20000 : (n <= 4 ? 5000 : 2000) ))
  env=()
  [ "$n" -gt "$(nproc)" ] && env=(OMPI_MCA_mpi_yield_when_idle=1)
  declare -a tb=() te=() mb=() ma=()
  for r in $(seq 1 "$rounds"); do
    # A failed launch is reported and the round skipped, not the whole run.
    if ! tw=$("$b/tools/tw-run" -n "$n" "$b/bench/tw-barrier" -n "$iters" --warmup 500 -k 4 2>&1) ||
       ! mp=$(env "${env[@]}" mpirun --allow-run-as-root --oversubscribe "${pin[@]}" -np "$n" "$b/bench/mpi_barrier" -n "$iters" --warmup 500 2>&1); then
      echo "N=$n round $r: a launch failed, round skipped:" >&2
      printf '%s\n%s\n' "${tw:-}" "${mp:-}" | tail -5 >&2
      continue
    fi
    tb+=("$(col tree 4 <<< "$tw")"); te+=("$(col tree+exchange 4 <<< "$tw")")
    mb+=("$(col MPI_Barrier "" <<< "$mp")"); ma+=("$(col MPI_Allgather "" <<< "$mp")")
    echo "N=$n round $r: tree ${tb[-1]} us, MPI_Barrier ${mb[-1]} us | exchange ${te[-1]} us, MPI_Allgather ${ma[-1]} us"
  done
  [ ${#tb[@]} -gt 0 ] || { echo "N=$n: no round succeeded" >&2; continue; }
  T=$(median "${tb[@]}") E=$(median "${te[@]}") M=$(median "${mb[@]}") A=$(median "${ma[@]}")
  printf 'N=%s medians of %s interleaved launches: tree %s / MPI_Barrier %s us = %.2f | exchange %s / MPI_Allgather %s us = %.2f\n' \
    "$n" "$rounds" "$T" "$M" "$(awk -v a="$T" -v b="$M" 'BEGIN{print a/b}')" "$E" "$A" "$(awk -v a="$E" -v b="$A" 'BEGIN{print a/b}')"
done
