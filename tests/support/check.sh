# shellcheck shell=bash
# The verdict lines of the shell tests: `check NAME CONDITION...` prints "ok   - NAME" or
# "FAIL - NAME" (CTest's FAIL_REGULAR_EXPRESSION) and counts the failures in $failures.
failures=0
check() {
  local name=$1
  shift
  if "$@"; then echo "ok   - $name"; else echo "FAIL - $name"; failures=$((failures + 1)); fi
}
