#!/usr/bin/env bash
# A live session (tw-demo --serve --frames 0 --out DIR) keeps the PNGs of
# only its last --keep frames: once it has written more frames than that,
# it is interrupted, and DIR may hold no more than --keep PNGs.
#
#   tests/tools/live-demo-keeps.sh TW_RUN TW_DEMO
set -uo pipefail
twrun=$1 demo=$2
dir=$(mktemp -d /tmp/tw-live-keeps.XXXXXX)
trap 'rm -rf "$dir"' EXIT
"$twrun" -n 2 --timeout 120 "$demo" --size 64x64 --serve 127.0.0.1:0 --frames 0 --out "$dir/out" --keep 3 \
  > "$dir/log" 2>&1 &
job=$!
# Until it has written three times more frames than it keeps (bounded).
for _ in $(seq 1 1200); do
  [ "$(grep -c 'wrote' "$dir/log")" -ge 9 ] && break
  kill -0 "$job" 2>/dev/null || break
  sleep 0.05
done
kill -INT "$job"
wait "$job"
wrote=$(grep -c 'wrote' "$dir/log")
kept=$(find "$dir/out" -name '*.png' | wc -l)
echo "wrote $wrote frames, kept $kept PNGs"
[ "$wrote" -ge 9 ] || { echo "the session wrote only $wrote frames:" >&2; tail -5 "$dir/log" >&2; exit 1; }
[ "$kept" -le 3 ] || { echo "more PNGs kept than --keep 3" >&2; exit 1; }
