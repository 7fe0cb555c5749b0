#!/usr/bin/env bash
# The harness must kill a guest that overruns its timeout, say so, and exit
# 124, leaving its own qemu gone (other guests on the machine are not ours
# to judge: the check is by the PID the harness reports).
run=$1
pidfile=$(mktemp /tmp/tw-expect-timeout.XXXXXX)
trap 'rm -f "$pidfile"' EXIT
out=$("$run" -t 15 --setup none --pidfile "$pidfile" sleep 600 2>&1)
rc=$?
echo "$out"
[ "$rc" -eq 124 ] || { echo "expected exit 124 from a timed-out guest, got $rc" >&2; exit 1; }
grep -q "did not finish within 15 s" <<<"$out" || { echo "no timeout message" >&2; exit 1; }
pid=$(cat "$pidfile")
[ -n "$pid" ] || { echo "the harness wrote no qemu PID" >&2; exit 1; }
# Gone, or at least no longer a qemu (a PID may be reused at once).
if [ -e "/proc/$pid" ] && grep -q qemu "/proc/$pid/comm" 2>/dev/null; then
  echo "qemu (PID $pid) left running" >&2
  exit 1
fi
echo "timeout path ok (qemu PID $pid gone)"
