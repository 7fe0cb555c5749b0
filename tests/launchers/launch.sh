#!/usr/bin/env bash
# Launches a tilewire program the way a user's launcher would, with no TW_*
# variable set, and checks every rank's exit status and rank 0's report:
#   launch.sh mpirun N PROGRAM ARGS...   # Open MPI's mpirun (PMIx finds the root)
#   launch.sh slurm N PROGRAM ARGS...    # the variables srun sets, without srun
# The program must print "N ranks composited" on rank 0.
set -uo pipefail
mode=$1 n=$2
shift 2
out=$(mktemp /tmp/tw-launch-XXXXXX)
trap 'rm -f "$out" "$out".*' EXIT
# Nothing of tilewire's own: the launcher alone says who is who.
for v in $(env | sed -n 's/^\(TW_[A-Z0-9_]*\)=.*/\1/p'); do unset "$v"; done
case "$mode" in
  mpirun)
    OMPI_MCA_mpi_yield_when_idle=1 timeout 120 mpirun --allow-run-as-root --oversubscribe \
      -np "$n" "$@" >"$out" 2>&1
    rc=$?
    ;;
  slurm)
    # srun's variables for one step of a job on this host (block distribution:
    # rank 0 on the first node of the step's list).
    job=$((RANDOM * 32768 + RANDOM))
    pids=()
    for ((r = 0; r < n; r++)); do
      SLURM_JOB_ID=$job SLURM_STEP_ID=0 SLURM_PROCID=$r SLURM_NTASKS=$n SLURM_NTASKS_PER_NODE=$n \
        SLURM_STEP_NODELIST=localhost SLURM_JOB_NODELIST=localhost \
        timeout 120 "$@" >"$out.$r" 2>&1 &
      pids+=($!)
    done
    rc=0
    for ((r = 0; r < n; r++)); do
      wait "${pids[$r]}" || { echo "rank $r exited with status $?" >>"$out"; rc=1; }
    done
    cat "$out".* >>"$out"
    ;;
  *) echo "launch.sh: unknown mode $mode" >&2; exit 2 ;;
esac
cat "$out"
[ "$rc" -eq 0 ] || { echo "launch.sh: $mode run exited with status $rc" >&2; exit 1; }
grep -q "$n ranks composited" "$out" || { echo "launch.sh: no report of $n ranks composited" >&2; exit 1; }
echo "launch.sh: $mode: $n ranks, no TW_* variable: ok"
