#!/usr/bin/env bash
# The harness must kill a guest that overruns its timeout, say so, and exit 124.
run=$1
out=$("$run" -t 15 --setup none sleep 600 2>&1)
rc=$?
echo "$out"
[ "$rc" -eq 124 ] || { echo "expected exit 124 from a timed-out guest, got $rc" >&2; exit 1; }
grep -q "did not finish within 15 s" <<<"$out" || { echo "no timeout message" >&2; exit 1; }
pgrep -f "tw-softroce" >/dev/null && pgrep -a qemu-system | grep -q tw-softroce && { echo "qemu left running" >&2; exit 1; }
echo "timeout path ok"
