#!/usr/bin/env bash
# The two-guest soft-RoCE suite: two qemu guests, each with its own kernel
# and its own rxe device on a virtio card, joined by a qemu socket network
# (10.9.0.1 and 10.9.0.2); the bootstrap root runs on the first. Each guest
# runs tests/softroce/split.sh with its host index, so the multi-rank tests'
# ranks alternate between the two kernels (TW_TEST_SPLIT), then tw-pingpong,
# tw-barrier and tw-pipeline across them.
#
#   tests/softroce/two-guests.sh RUN BUILD_DIR
#     RUN: tools/softroce-vm/run
set -uo pipefail
here=$(cd "$(dirname "$0")" && pwd)
run=$1
build=$(cd "$2" && pwd)
port=$(python3 -c 'import socket; s=socket.socket(); s.bind(("127.0.0.1",0)); print(s.getsockname()[1])')
common=(-s 2 -m 1024 -t 500 --setup nic -C "$build")
"$run" "${common[@]}" --nic "listen:$port" --ip 10.9.0.1 -- "$here/split.sh" 0 "$build" \
  > >(sed -u 's/^/[guest 0] /') 2> >(sed -u 's/^/[guest 0] /' >&2) &
first=$!
# qemu's socket network connects once: the second guest starts when the
# first one's listener is up (or the first has already failed).
for _ in $(seq 1 300); do
  ss -ltnH "sport = :$port" 2>/dev/null | grep -q . && break
  kill -0 "$first" 2>/dev/null || break
  sleep 0.1
done
"$run" "${common[@]}" --nic "connect:$port" --ip 10.9.0.2 -- "$here/split.sh" 1 "$build" \
  > >(sed -u 's/^/[guest 1] /') 2> >(sed -u 's/^/[guest 1] /' >&2)
second=$?
wait "$first"
first=$?
echo "two guests: guest 0 exit $first, guest 1 exit $second"
[ "$first" = 0 ] && [ "$second" = 0 ]
