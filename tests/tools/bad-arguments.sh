#!/usr/bin/env bash
# Every program refuses a bad argument with one line "PROGRAM: --flag VALUE:
# why" and a nonzero exit, before it starts any work (the cases a new user
# met: negative counts that wrapped, NaN, trailing junk, zero iterations,
# sizes past the machine's memory, unknown names).
#
#   tests/tools/bad-arguments.sh BUILD_DIR
set -uo pipefail
b=$1
failed=0
# refuses PROGRAM EXPECTED-TEXT ARGS...: a nonzero exit whose output names
# the expected text.
refuses() {
  local prog=$1 want=$2; shift 2
  local out rc
  out=$(timeout 30 "$b/$prog" "$@" 2>&1); rc=$?
  if [ "$rc" -eq 0 ] || [ "$rc" -eq 124 ] || ! grep -qF -- "$want" <<<"$out"; then
    echo "FAIL: $prog $* (exit $rc) did not refuse with '$want':" >&2
    head -3 <<<"$out" >&2
    failed=1
  fi
}
refuses tools/tw-demo "tw-demo: --frames abc: expected a whole number" --frames abc
refuses tools/tw-demo "tw-demo: --size 100000x100000: expected" --size 100000x100000
refuses tools/tw-demo "tw-demo: --size 4294967297x1: expected" --size 4294967297x1
refuses tools/tw-demo "tw-demo: --size 64x64junk: expected" --size 64x64junk
refuses tools/tw-demo "GiB; this machine has" --size 65536x65536
refuses tools/tw-demo "tw-demo: --budget -1: expected" --budget -1
refuses tools/tw-demo "tw-demo: --budget nan: expected" --budget nan
refuses tools/tw-demo "tw-demo: --timeout 0: expected" --timeout 0
refuses tools/tw-run "tw-run: --np 0: expected" -n 0 true
if [ -x "$b/bench/tw-pingpong" ]; then
  refuses bench/tw-pingpong "tw-pingpong: --iters -1: expected" -n -1
  refuses bench/tw-pingpong "tw-pingpong: --window 0: expected" --bw --window 0
  refuses bench/tw-pingpong "tw-pingpong: --size 0: expected" -s 0
  refuses bench/tw-barrier "tw-barrier: --iters -1: expected" -n -1
  refuses bench/tw-pipeline "tw-pipeline: --budget abc: expected" --budget abc
  refuses bench/tw-pipeline "tw-pipeline: --frames 0: expected" -n 0
  refuses bench/tw-pipeline "tw-pipeline: --render-us 1e99: expected" --render-us 1e99
  refuses bench/tw-accuracy "tw-accuracy: --reps 0: expected" --reps 0
  refuses bench/tw-accuracy "tw-accuracy: --ranks 0: expected" --frame --ranks 0
  refuses bench/tw-accuracy "tw-accuracy: --scenes bogus" --frame --scenes bogus
  refuses tools/tw-model "tw-model: --ranks 2147483647: expected" -N 2147483647
  # The in-process fault transport, in a program not linked with it, says what it is.
  refuses tools/tw-run "transport 'loop' is tilewire's test transport" -n 2 --timeout 30 \
    "$b/bench/tw-pingpong" -d loop -n 10
fi
if [ -x "$b/tools/tw-relay" ]; then
  # A relay to feed that is never reached fails the run, naming it.
  refuses tools/tw-run "no frame reached the relay at ws://127.0.0.1:1/feed" -n 2 --timeout 60 \
    "$b/tools/tw-demo" --size 64x64 --serve 127.0.0.1:0 --frames 3 --relay-to 'ws://127.0.0.1:1/feed?token=x'
  refuses tools/tw-relay "tw-relay: --seconds nan: expected" --seconds nan
  refuses tools/tw-relay "tw-relay: --seconds -1: expected" --seconds -1
fi
[ "$failed" -eq 0 ] && echo "every bad argument refused, naming its flag"
exit "$failed"
