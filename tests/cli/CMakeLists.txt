# Every program's command line (--help, --version, exit codes, the exit-status table of docs/deploy.md),
# tclf-supervisor's state file and status decoding, and FirmwareVersion from the controller.
tclf_add_gtest(test_firmware_version.cpp
               LINKLIBS tclf_loop tclf_hal_virtual tclf_test_alloc_counter LABELS cli)

# tclf::cli: the exit-status table every program's --help prints and docs/deploy.md is made from.
tclf_add_gtest(test_cli_help.cpp LINKLIBS tclf_version LABELS cli)

# tclf-supervisor: status decoding on golden frames, the counter's state file and its lock.
tclf_add_gtest(test_supervisor_status.cpp LINKLIBS tclf_supervisor LABELS cli)
tclf_add_gtest(test_supervisor_state.cpp LINKLIBS tclf_supervisor LABELS cli)

# Every program: --help (stdout, exit 0, an "Exit status:" section), -h, --version (the build's
# git hash), an unknown option (exit 2, the usage line on stderr); and the table of exit statuses
# in docs/deploy.md, generated from the programs' own --help, which prints each program's
# ExitStatus table (tests/cli/exit_status_table.sh). Native builds (the programs run on the host).
if(NOT CMAKE_CROSSCOMPILING)
  # target, then program name, in the doc table's order
  set(tclf_cli_programs
      tclf_controller tclf-controller
      tclf_supervisor_tool tclf-supervisor
      tclf_robot_sim_tool tclf-robot-sim
      tclf_sil_tool tclf-sil
      tclf-estimate-region tclf-estimate-region
      tclf_config_doc_tool tclf-config-doc
      tclf_protocol_doc_tool tclf-protocol-doc
      tclf_cia402_doc_tool tclf-cia402-doc
      tclf_ros2_doc_tool tclf-ros2-doc
      tclf_odrive_setup_tool tclf-odrive-setup
      tclf-reproduce-paper tclf-reproduce-paper
      tclf-bench tclf-bench
      tclf-bench-compare tclf-bench-compare
      tclf-loop-latency tclf-loop-latency
      tclf-sil-speed tclf-sil-speed
      tclf-envelope-check tclf-envelope-check
      tclf_nav_tool tclf-nav)
  set(tclf_cli_paths)
  set(tclf_cli_left_out)
  while(tclf_cli_programs)
    list(POP_FRONT tclf_cli_programs target name)
    if(NOT TARGET ${target})
      list(APPEND tclf_cli_left_out ${name})  # TCLF_SKIP_SUBDIRECTORIES, TCLF_BUILD_RESEARCH_TOOLS
      continue()
    endif()
    add_test(NAME cli_${name}
             COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_program_cli.sh $<TARGET_FILE:${target}>
                     ${name} ${TCLF_GIT_REVISION_HEADER})
    set_tests_properties(cli_${name} PROPERTIES LABELS cli TIMEOUT 60)
    list(APPEND tclf_cli_paths $<TARGET_FILE:${target}>)
  endwhile()
  # The table has a row for every program: checked only in a build that has them all.
  if(tclf_cli_left_out)
    message(STATUS "tclf: exit_status_readme_table left out (not built: ${tclf_cli_left_out})")
  else()
    add_test(NAME exit_status_readme_table
             COMMAND ${PROJECT_SOURCE_DIR}/tests/support/check_readme_section.sh
                     ${TCLF_DOC_DEPLOY} exit-status-table
                     ${CMAKE_CURRENT_SOURCE_DIR}/exit_status_table.sh ${tclf_cli_paths})
    set_tests_properties(exit_status_readme_table PROPERTIES LABELS cli TIMEOUT 60)
  endif()
endif()

# tclf-supervisor's counter and batch mode through the program (no CAN bus needed).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME supervisor_counter
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_supervisor_counter.sh
                   $<TARGET_FILE:tclf_supervisor_tool>)
  set_tests_properties(supervisor_counter PROPERTIES LABELS cli TIMEOUT 60)
  add_test(NAME supervisor_batch
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_supervisor_batch.sh
                   $<TARGET_FILE:tclf_supervisor_tool>)
  set_tests_properties(supervisor_batch PROPERTIES LABELS cli TIMEOUT 60)
endif()

# tclf-supervisor status against the real controller and simulator on vcan0 (tools/with-vcan).
tclf_add_gtest(test_vcan_supervisor_status.cpp LINKLIBS tclf_config tclf_protocol tclf_version
               LABELS vcan TIMEOUT 300
               DEFINITIONS TCLF_CONTROLLER_BIN="$<TARGET_FILE:tclf_controller>"
                           TCLF_ROBOT_SIM_BIN="$<TARGET_FILE:tclf_robot_sim_tool>"
                           TCLF_SUPERVISOR_BIN="$<TARGET_FILE:tclf_supervisor_tool>"
               DEPENDS tclf_controller tclf_robot_sim_tool tclf_supervisor_tool)
