#!/bin/sh
# check_supervisor_batch.sh TCLF_SUPERVISOR: `batch` answers every stdin line with the exit status
# that call would have had ("tclf-supervisor: exit N"), refuses bad lines without touching the bus
# (so no CAN interface is needed here), and ends with 0 at the end of stdin. The commands that do
# reach a controller are run by every HIL scenario (tools/hil/supervisor_session.py).
set -eu
supervisor=$1
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
fail() { echo "FAIL: $*" >&2; exit 1; }

printf 'bogus\nselect\nenable 3\n\nselect 256\n' |
  "$supervisor" --can vcan0 --state-file "$work/counter" batch >"$work/out" 2>&1 ||
  fail "batch exited $? at the end of its input (want 0)"
cat "$work/out"
[ "$(grep -c '^tclf-supervisor: exit 2$' "$work/out")" = 4 ] ||
  fail "want one 'exit 2' answer per bad line (4; the empty line is skipped)"
grep -q 'unknown command bogus' "$work/out" || fail "the unknown command is not named"
[ ! -e "$work/counter" ] || fail "a refused line advanced the alive counter"
rc=0
"$supervisor" --can vcan0 --print batch </dev/null >/dev/null 2>&1 || rc=$?
[ "$rc" = 2 ] || fail "--print batch exited $rc (want 2: usage error)"
echo "tclf-supervisor batch: answers and refusals as expected"
