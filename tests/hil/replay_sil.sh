#!/bin/sh
# The ctest hil_replay (label vcan): tclf-hil replay against the deterministic SIL. A fresh
# tclf-sil run of the normal_wheelchair scenario's config writes a candump -L log (nothing is
# committed); its drive and supervisor frames are replayed into a real tclf-controller on vcan0
# and its outputs must match the SIL controller's within tools/hil/replay_guest.toml. Then the
# replay must be able to fail: the same log into a controller with c_gain = 3 (a broken DUT)
# must give FAIL on the commands.
#   replay_sil.sh TOP BIN OUT
set -eu
top=$1 bin=$2 out=$3
if ! ip link show vcan0 >/dev/null 2>&1; then
  echo "no vcan0 here: run inside tools/with-vcan [  SKIPPED ]"
  exit 0
fi
rm -rf "$out"
mkdir -p "$out/sil"
hil="$top/tools/tclf-hil"
tol="$top/tools/hil/replay_guest.toml"
$hil config "$top/tools/hil/scenarios/normal_wheelchair.toml" -o "$out/config.toml"
"$bin/tclf-sil" --config "$out/config.toml" --out "$out/sil" --duration 8 --quiet \
  --candump "$out/sil/sil.log"
# A replay the host disturbed (a measured stall of the guest or the feed explains its failure)
# is inconclusive: tclf-hil replay runs it once more itself, and fails on a second one.
$hil replay "$out/sil/sil.log" --config "$out/config.toml" --out "$out/same" --bin "$bin" \
  --tolerances "$tol" --name sil_replay

# The broken DUT: another gain (W and W by envelope uncertified, so that the controller starts
# without their certificates).
sed -e 's/^c_gain = .*/c_gain = 3.0/' -e 's/^region = .*/region = "uncertified"/' \
  -e 's/^mode = "certified"/mode = "uncertified"/' \
  -e 's/^alpha_max = .*/alpha_max = 0.0/' -e '/^certificate = /d' \
  "$out/config.toml" >"$out/broken.toml"
set +e
$hil replay "$out/sil/sil.log" --config "$out/broken.toml" --out "$out/broken" --bin "$bin" \
  --tolerances "$tol" --name sil_replay_broken_gain
rc=$?
set -e
commands_failed() {
  /usr/bin/python3 -c 'import json, sys
r = json.load(open(sys.argv[1]))["scenarios"][0]
sys.exit(0 if any(a["name"] == "commands" and not a["passed"] and not a.get("inconclusive")
                 for a in r["assertions"]) else 1)' "$1"
}
if [ "$rc" -ne 1 ] || ! commands_failed "$out/broken/results.json"; then
  echo "hil_replay: FAIL: the replay into a controller with c_gain = 3 did not fail on the commands, conclusively (exit $rc)" >&2
  exit 1
fi
echo "hil_replay: the SIL log replays into the real controller within tolerance, and a controller with another gain FAILS"
