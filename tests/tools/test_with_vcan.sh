#!/usr/bin/env bash
# The way-selection logic of tools/with-vcan, on any CPU: fake linux.uml and QEMU runners stand in
# for the real ones, so every path (fall through on a boot panic, the shim, QEMU, a forced way, no
# way at all, a failing command that must not run twice) is exercised here on the host.
#   tests/tools/test_with_vcan.sh [BUILD_DIR]   BUILD_DIR: a tree with vcan tests, for the skip check
set -uo pipefail
top=$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)
build=${1:-}
work=$(mktemp -d "${TMPDIR:-/tmp}/tclf-with-vcan-test.XXXXXX")
trap 'rm -rf "$work"' EXIT
# shellcheck source=tests/support/check.sh
source "$top/tests/support/check.sh"

# A fake linux.uml that behaves like tools/uml/init.sh once booted (touch started, run cmd.sh,
# write status), and like Debian 12's UML on an AMX host when asked to (panic before init runs).
# FAKE_UML_MODE: boots | panics | needs-shim (panics unless the XSAVE shim is preloaded).
cat >"$work/linux.uml" <<'EOF'
#!/bin/sh
for a in "$@"; do case $a in tclf_run=*) run=${a#tclf_run=} ;; tclf_vcans=*) echo "vcans ${a#tclf_vcans=}" >>"$FAKE_LOG" ;; esac; done
echo "fake-uml $FAKE_UML_MODE LD_PRELOAD=${LD_PRELOAD:-}" >>"$FAKE_LOG"
panic() { echo "userspace - ptrace set fp regs failed, errno = 14"; echo "Kernel panic - not syncing: Attempted to kill init! exitcode=0x0000000b"; exit 0; }
case "$FAKE_UML_MODE" in
  panics) panic ;;
  needs-shim) case "${LD_PRELOAD:-}" in *xstate_shim.so) ;; *) panic ;; esac ;;
esac
: >"$run/started"
/bin/bash "$run/cmd.sh" >"$run/output" 2>&1
echo $? >"$run/status"
EOF
# A fake QEMU runner with the contract of tools/qemu/run-guest. FAKE_QEMU_MODE: boots | fails.
cat >"$work/run-guest" <<'EOF'
#!/bin/sh
echo "fake-qemu $FAKE_QEMU_MODE" >>"$FAKE_LOG"
[ "$FAKE_QEMU_MODE" = fails ] && { echo "insmod vcan.ko failed"; exit 1; }
: >"$1/started"
/bin/bash "$1/cmd.sh" >"$1/output" 2>&1
echo $? >"$1/status"
EOF
chmod +x "$work/linux.uml" "$work/run-guest"
export FAKE_LOG="$work/log" TCLF_VCAN_UML="$work/linux.uml" TCLF_VCAN_QEMU_RUN="$work/run-guest"
export TCLF_VCAN_TIMEOUT_S=60
counter="$work/ran"

# with_vcan UML_MODE QEMU_MODE [env...] -- CMD...: run tools/with-vcan; stderr -> $work/err
with_vcan() {
  local uml=$1 qemu=$2
  shift 2
  : >"$FAKE_LOG"
  : >"$counter"
  env FAKE_UML_MODE="$uml" FAKE_QEMU_MODE="$qemu" TCLF_VCAN_BACKENDS="uml uml-shim qemu" "$@" \
    >"$work/out" 2>"$work/err"
}
runs() { wc -l <"$counter" | tr -d ' '; }
said() { grep -q -- "$1" "$work/err"; }
tried() { grep -c -- "$1" "$FAKE_LOG" | tr -d ' '; }
cmd=(sh -c "echo x >>$counter; exit 7")

# 1. An AMX host: plain UML panics at boot, the shim makes it boot; CMD's status comes back.
with_vcan needs-shim boots "$top/tools/with-vcan" "${cmd[@]}"
rc=$?
check "needs-shim: CMD's exit status (7) is returned" test "$rc" -eq 7
check "needs-shim: uml-shim was the way used, and said so" said "vcan0 from uml-shim"
check "needs-shim: the uml panic is named" said "uml: no vcan0 (userspace - ptrace set fp regs failed"
check "needs-shim: CMD ran exactly once" test "$(runs)" -eq 1
check "needs-shim: QEMU was not tried" test "$(tried fake-qemu)" -eq 0

# 2. An AMD host: plain UML boots; nothing else is tried.
with_vcan boots boots "$top/tools/with-vcan" "${cmd[@]}"
check "boots: plain uml used" said "vcan0 from uml;"
check "boots: one boot only" test "$(tried fake-)" -eq 1

# 3. UML dies with and without the shim: QEMU gives the vcan0.
with_vcan panics boots "$top/tools/with-vcan" "${cmd[@]}"
rc=$?
check "panics: qemu used, status 7" test "$rc" -eq 7
check "panics: said qemu" said "vcan0 from qemu"
check "panics: CMD ran exactly once" test "$(runs)" -eq 1

# 4. No way works: exit 125, and every way is listed with its reason.
with_vcan panics fails "$top/tools/with-vcan" "${cmd[@]}"
rc=$?
check "none: exit status 125" test "$rc" -eq 125
check "none: says no way gave a vcan0" said "FAIL: no way gave a vcan0 on this host"
check "none: lists uml-shim's reason" said "uml-shim: userspace - ptrace set fp regs failed"
check "none: lists qemu's reason" said "qemu: insmod vcan.ko failed"
check "none: CMD never ran" test "$(runs)" -eq 0

# 5. A forced way is the only one tried.
with_vcan panics boots TCLF_VCAN_BACKEND=uml "$top/tools/with-vcan" "${cmd[@]}"
rc=$?
check "forced uml: 125 without trying others" test "$rc" -eq 125 -a "$(tried fake-)" -eq 1
with_vcan needs-shim boots TCLF_VCAN_BACKEND=uml-shim "$top/tools/with-vcan" "${cmd[@]}"
check "forced uml-shim: used" said "vcan0 from uml-shim"
with_vcan boots boots TCLF_VCAN_BACKEND=bogus "$top/tools/with-vcan" true
check "forced bogus: refused with 2" test $? -eq 2

# 6. A command that fails after it started is the answer: no other way runs it again.
with_vcan boots boots "$top/tools/with-vcan" sh -c "echo x >>$counter; exit 1"
rc=$?
check "failing CMD: status 1, ran once, one boot" test "$rc" -eq 1 -a "$(runs)" -eq 1 -a "$(tried fake-)" -eq 1

# 6b. The guest gets vcan0..vcan{N-1}: TCLF_VCAN_COUNT (default 4) on the kernel command line.
with_vcan boots boots "$top/tools/with-vcan" true
check "vcans: 4 by default" grep -q "^vcans 4$" "$FAKE_LOG"
with_vcan boots boots TCLF_VCAN_COUNT=2 "$top/tools/with-vcan" true
check "vcans: TCLF_VCAN_COUNT=2 passed on" grep -q "^vcans 2$" "$FAKE_LOG"
with_vcan boots boots TCLF_VCAN_COUNT=0 "$top/tools/with-vcan" true
check "vcans: 0 refused with 2" test $? -eq 2

# 7. The real shim builds and wraps ptrace (exported symbol), whatever the CPU.
if "$top/tools/uml/build-shim" "$work" >/dev/null 2>&1; then
  check "shim: exports ptrace" sh -c "nm -D '$work/xstate_shim.so' | grep -q ' T ptrace$'"
else
  check "shim: builds" false
fi

# 8. The vcan stage fails when vcan tests skip (here: run on the host, which has no vcan0).
if [ -n "$build" ] && ! ip link show vcan0 >/dev/null 2>&1; then
  TCLF_VCAN_BUILD_DIR="$build" TCLF_VCAN_WRAPPER=env "$top/tools/ci/vcan.sh" >"$work/out" 2>"$work/err"
  rc=$?
  check "vcan stage: fails when its tests skip" test "$rc" -ne 0
  check "vcan stage: says they were skipped" said "vcan tests were skipped"
fi

echo "test_with_vcan: $failures failed check(s)"
[ "$failures" -eq 0 ]
