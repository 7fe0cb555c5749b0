#!/usr/bin/env bash
# tw-model as a user runs it: the paper's tables, a projection with its
# plot, a layout file, and bad parameters that exit 1 naming themselves.
# Every command's exit status is checked, not only its output.
set -uo pipefail
model=$1
dir=$(mktemp -d /tmp/tw-model-cli-XXXXXX)
trap 'rm -rf "$dir"' EXIT
fail() { echo "model_cli: $*" >&2; exit 1; }

out=$("$model" --paper) || fail "--paper exited $?"
grep -q "Table 1, 1280x1024" <<<"$out" || fail "--paper printed no table 1"
grep -q "Table 2, 2048x1536" <<<"$out" || fail "--paper printed no table 2"
grep -q "interactive latency (min) does not follow" <<<"$out" ||
  fail "--paper did not report the row that does not follow"
"$model" --paper --json >"$dir/paper.json" || fail "--paper --json exited $?"
grep -q '"cells_agreeing":22' "$dir/paper.json" || fail "--paper --json: not 22 cells agreeing"

"$model" --machine cluster -N 16,1024,4096,65536 --plot "$dir/p.png" >"$dir/p.txt" ||
  fail "the cluster projection exited $?"
for n in 16 1024 4096 65536; do
  grep -qE "^ +$n " "$dir/p.txt" || fail "no row for N = $n"
done
grep -q "Serial part of the frame" "$dir/p.txt" || fail "no serial-part table"
[ "$(head -c 8 "$dir/p.png" | od -An -tx1 | tr -d ' \n')" = 89504e470d0a1a0a ] ||
  fail "--plot wrote no PNG"

cat >"$dir/layout.json" <<'JSON'
{"width": 512, "height": 256, "tile": 256,
 "sources": [{"rank": 0, "x": 0, "y": 0, "w": 300, "h": 128, "layer": 1},
             {"rank": 1, "x": 260, "y": 0, "w": 252, "h": 256, "layer": 0}],
 "displays": [{"rank": 2, "x": 0, "y": 0, "w": 512, "h": 256}]}
JSON
"$model" --layout "$dir/layout.json" --json >"$dir/l.json" || fail "a layout file exited $?"
grep -q '"ranks":3' "$dir/l.json" || fail "the layout file's N is not 3"

# Bad parameters: a nonzero exit (1 from the model's checks, 105 from the
# command line's) and a message naming the parameter.
expect_error() {
  local what=$1; shift
  local err
  err=$("$model" "$@" 2>&1 >/dev/null)
  local rc=$?
  [ "$rc" -eq 1 ] || [ "$rc" -eq 105 ] || fail "'$*' exited $rc, expected 1 or 105"
  grep -q -- "$what" <<<"$err" || fail "'$*' did not name $what: $err"
}
expect_error "packet size 0" --packet 0
expect_error "tw-model: --ranks 0: expected a whole number from 1" -N 0
expect_error "acquisition rate" --acquire-gbs -3
expect_error "link bandwidth" --link-gbs 0
echo '{"width": 512,' >"$dir/bad.json"
expect_error "is not JSON" --layout "$dir/bad.json"
expect_error "cannot read the machine file" --machine "$dir/none.json"
echo '{"width": 64, "height": 64, "tile": 64, "sources": [{"rank": 0, "x": 0, "y": 0, "w": 64, "h": 64}],
  "displays": [{"rank": 1000000, "x": 0, "y": 0, "w": 64, "h": 64}]}' >"$dir/gap.json"
expect_error "rank 1 is in no source or display, but rank 1000000 is" --layout "$dir/gap.json"
echo '{"hop_us": 1e308}' >"$dir/far.json"
expect_error "machine key 'hop_us' is 1e+308: expected a number from 0 to 1e12" --machine "$dir/far.json"
echo '{"hop_us": 1e400}' >"$dir/past.json"
expect_error "is not JSON it can read" --machine "$dir/past.json"
echo "model_cli: passed"
