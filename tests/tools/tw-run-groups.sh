#!/usr/bin/env bash
# tw-run ends each rank's whole process group when one rank fails: every
# rank starts a child that would outlive it (sleep 600 in the background),
# rank 1 fails once all three have one, and when tw-run has returned none
# of the three children may be left.
#
#   tests/tools/tw-run-groups.sh TW_RUN
set -uo pipefail
twrun=$1
dir=$(mktemp -d /tmp/tw-run-groups.XXXXXX)
trap 'rm -rf "$dir"' EXIT
# Rank 1 waits (bounded) for the others' children to exist before it fails,
# so the check below never passes for want of a child.
"$twrun" -n 3 --timeout 60 sh -c '
  sleep 600 & echo $! > "$0/$TW_RANK.pid"
  if [ "$TW_RANK" = 1 ]; then
    for _ in $(seq 1 600); do [ -s "$0/0.pid" ] && [ -s "$0/2.pid" ] && exit 1; sleep 0.05; done
    exit 2
  fi
  wait' "$dir"
rc=$?
[ "$rc" -eq 1 ] || { echo "tw-run returned $rc, not rank 1's exit status 1" >&2; exit 1; }
left=0
for r in 0 1 2; do
  pid=$(cat "$dir/$r.pid" 2>/dev/null) || { echo "rank $r wrote no child PID" >&2; exit 1; }
  # Alive: the process is there, still a sleep, and not a zombie (an
  # orphan's zombie waits for its new parent to reap it).
  state=$(awk '{print $3}' "/proc/$pid/stat" 2>/dev/null)
  if [ -n "$state" ] && [ "$state" != Z ] && grep -q '^sleep' "/proc/$pid/comm" 2>/dev/null; then
    echo "rank $r's child (PID $pid) outlived the job" >&2
    kill "$pid" 2>/dev/null
    left=1
  fi
done
[ "$left" -eq 0 ] && echo "tw-run stopped every rank's process group"
