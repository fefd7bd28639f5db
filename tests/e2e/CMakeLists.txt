# End-to-end over a real vcan0 (label vcan: the CI runs these inside tools/with-vcan and fails on
# skips). The binaries under test are passed by path.
if(NOT (TARGET tclf_controller AND TARGET tclf_robot_sim_tool AND TARGET tclf_supervisor_tool))
  message(STATUS "tests/e2e: tclf-controller, tclf-robot-sim or tclf-supervisor missing, skipped")
  return()
endif()
tclf_add_gtest(test_vcan_e2e.cpp LINKLIBS tclf_config tclf_protocol LABELS vcan TIMEOUT 600)
target_compile_definitions(test_vcan_e2e PRIVATE
  TCLF_CONTROLLER_BIN="$<TARGET_FILE:tclf_controller>"
  TCLF_ROBOT_SIM_BIN="$<TARGET_FILE:tclf_robot_sim_tool>"
  TCLF_SUPERVISOR_BIN="$<TARGET_FILE:tclf_supervisor_tool>")
# The test runs the binaries: build them with it.
add_dependencies(test_vcan_e2e tclf_controller tclf_robot_sim_tool tclf_supervisor_tool)
