# The HIL bench runner (tools/tclf-hil): its judging logic and runner without a bus, and
# the scenario library against the real tclf-controller and tclf-robot-sim on vcan0 (label vcan:
# tools/ci/vcan.sh runs it inside the same guest boot as the other vcan tests). Every scenario must
# give its expected verdict, the broken-DUT ones FAIL. The report stays in <build>/hil/ (the
# timelines are drawn afterwards on the host by tools/ci/vcan.sh: tclf-hil plot).
if(CMAKE_CROSSCOMPILING OR NOT EXISTS /usr/bin/python3)
  return()
endif()
# Each unit-test file once, run as the package tools.hil from the repository's top (no path set-up).
foreach(part checks profiles runner drive_stop attribution cli)
  add_test(NAME hil_${part} COMMAND /usr/bin/python3 -m unittest discover -s tests/hil
                                    -p test_hil_${part}.py
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(hil_${part} PROPERTIES LABELS tools TIMEOUT 120)
endforeach()

set(hil_out ${PROJECT_BINARY_DIR}/hil)
# The scenarios run sharded over vcan0..vcan{N-1} of the one guest (tools/with-vcan creates
# TCLF_VCAN_COUNT = 4 of them); how many hold the verdicts steady: docs/results/hil-load.md.
# 1: the guest has one CPU, and three shards of SCHED_FIFO controllers, sims and recorders on it
# stall one another (measured idle: guest stalls up to 1.8 s, 2 of 32 scenarios failing).
set(TCLF_HIL_SHARDS 1 CACHE STRING "vcan interfaces the HIL scenario library runs sharded over")
# A build without the DDS transport leaves out the scenarios that need it (needs = ["dds"]).
set(hil_without)
if(NOT TCLF_WITH_DDS)
  set(hil_without "--without dds")
endif()
add_test(NAME hil_scenarios
         COMMAND /bin/sh -c "ip link show vcan0 >/dev/null 2>&1 || { echo 'no vcan0 here: run inside tools/with-vcan [  SKIPPED ]'; exit 0; }; rm -rf '${hil_out}' && exec '${PROJECT_SOURCE_DIR}/tools/tclf-hil' run '${PROJECT_SOURCE_DIR}'/tools/hil/scenarios/[!_]*.toml --out '${hil_out}' --bin '$<TARGET_FILE_DIR:tclf_controller>' --shards ${TCLF_HIL_SHARDS} ${hil_without} --no-plots"
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(hil_scenarios PROPERTIES LABELS vcan TIMEOUT 900
                                              SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")

# tclf-hil replay against the deterministic SIL: a fresh tclf-sil --candump log of the
# normal_wheelchair config (nothing committed) replayed into a real tclf-controller on vcan0; its
# commands, states and flags must match the SIL controller's within tools/hil/replay_guest.toml.
# Label guest_qemu: tools/ci/vcan.sh runs it in a QEMU guest, whose stalls under a loaded host
# are at most hundreds of milliseconds (docs/results/hil-replay-load.md), not the seconds of a
# UML guest; TCG makes it slower, hence the timeout.
if(TARGET tclf_sil_tool AND TARGET tclf_controller)
  add_test(NAME hil_replay
           COMMAND /bin/sh ${CMAKE_CURRENT_SOURCE_DIR}/replay_sil.sh ${PROJECT_SOURCE_DIR}
                   $<TARGET_FILE_DIR:tclf_controller> ${PROJECT_BINARY_DIR}/hil-replay
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(hil_replay PROPERTIES LABELS "vcan;guest_qemu" TIMEOUT 600
                                             SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
endif()
