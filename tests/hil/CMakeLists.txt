# The HIL bench runner (tools/tclf-hil): its judging logic on recorded frames (no CAN needed), and
# the scenario library against the real tclf-controller and tclf-robot-sim on vcan0 (label vcan:
# tools/ci/vcan.sh runs it inside the same guest boot as the other vcan tests). Every scenario must
# give its expected verdict, the broken-DUT ones FAIL. The report stays in <build>/hil/.
if(CMAKE_CROSSCOMPILING OR NOT EXISTS /usr/bin/python3)
  return()
endif()
add_test(NAME hil_checks COMMAND /usr/bin/python3 -m unittest discover -s ${CMAKE_CURRENT_SOURCE_DIR})
set_tests_properties(hil_checks PROPERTIES LABELS tools TIMEOUT 120)

set(hil_out ${PROJECT_BINARY_DIR}/hil)
add_test(NAME hil_scenarios
         COMMAND /bin/sh -c "ip link show vcan0 >/dev/null 2>&1 || { echo 'no vcan0 here: run inside tools/with-vcan [  SKIPPED ]'; exit 0; }; rm -rf '${hil_out}' && exec /usr/bin/python3 '${PROJECT_SOURCE_DIR}/tools/tclf-hil' run '${PROJECT_SOURCE_DIR}'/tools/hil/scenarios/[!_]*.toml --out '${hil_out}' --bin '$<TARGET_FILE_DIR:tclf_controller>'"
         WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
set_tests_properties(hil_scenarios PROPERTIES LABELS vcan TIMEOUT 900
                                              SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
