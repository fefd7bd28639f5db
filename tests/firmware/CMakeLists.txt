# Firmware unit tests.
tclf_add_gtest(test_odometry.cpp LINKLIBS tclf_odometry LABELS firmware)
tclf_add_gtest(test_state_machine.cpp LINKLIBS tclf_state_machine LABELS firmware)
# kFaultTable against the constants, the bus mapping and the reactions (tclf/firmware/faults.hpp,
# fault_reactions.hpp).
tclf_add_gtest(test_fault_table.cpp LINKLIBS tclf_state_machine LABELS firmware)
tclf_add_gtest(test_config.cpp LINKLIBS tclf_config LABELS firmware
               DEFINITIONS TCLF_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/firmware/deploy")
tclf_add_gtest(test_ros2_config.cpp LINKLIBS tclf_config LABELS firmware)
# The certificate of W: the start-up check, and tclf-controller refusing a stale one.
tclf_add_gtest(test_certificate.cpp LINKLIBS tclf_config LABELS firmware
               DEFINITIONS TCLF_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/firmware/deploy")
if(NOT CMAKE_CROSSCOMPILING)
  # The configuration reference of docs/configuration.md is the schema's (tclf-config-doc).
  add_test(NAME config_readme_table
           COMMAND ${PROJECT_SOURCE_DIR}/tests/support/check_readme_section.sh
                   ${TCLF_DOC_CONFIGURATION} config-table
                   $<TARGET_FILE:tclf_config_doc_tool> --markdown)
  set_tests_properties(config_readme_table PROPERTIES LABELS firmware)
endif()
# The one start-up path: validate() once, the ID plan, the certificate, the plant and the bus plan.
tclf_add_gtest(test_bootstrap.cpp LINKLIBS tclf_bootstrap tclf_protocol LABELS firmware
               DEFINITIONS TCLF_DEPLOY_DIR="${PROJECT_SOURCE_DIR}/firmware/deploy")
tclf_add_gtest(test_telemetry.cpp LINKLIBS tclf_telemetry LABELS firmware)
tclf_add_gtest(test_loop.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
tclf_add_gtest(test_loop_challenge.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
tclf_add_gtest(test_loop_stages.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
# Run-time references through ReferenceService: replace, append and cancel while TRACKING.
tclf_add_gtest(test_loop_reference.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
tclf_add_gtest(test_loop_reference_status.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
# [localization]: pose corrections through CorrectionService, blended; refusals; leaving W.
tclf_add_gtest(test_loop_localization.cpp LINKLIBS tclf_loop tclf_hal_virtual LABELS firmware)
tclf_add_gtest(test_loop_no_allocation.cpp
               LINKLIBS tclf_loop tclf_hal_virtual tclf_test_alloc_counter LABELS firmware)
tclf_add_gtest(test_runner.cpp
               LINKLIBS tclf_loop tclf_hal_virtual tclf_test_alloc_counter LABELS firmware)

# tclf-controller refuses to start on a stale certificate of W (runs the real binary; the check
# comes before the bus is opened, so no CAN interface is needed).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME controller_refuses_stale_certificate
           COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/check_stale_certificate.sh
                   $<TARGET_FILE:tclf_controller>
                   ${PROJECT_SOURCE_DIR}/firmware/deploy/wheelchair.toml)
  set_tests_properties(controller_refuses_stale_certificate PROPERTIES LABELS firmware)
endif()

if(NOT CMAKE_CROSSCOMPILING)
  # tclf-config-doc --effective (what tools/hil reads) prints every value through the schema: its
  # output parses back to the same values (defaults filled in, numbers exact with %.17g).
  add_test(NAME config_effective_round_trip
           COMMAND sh -c "\"$1\" --effective \"$2\" >\"$3\" && \"$1\" --effective \"$3\" | diff -u \"$3\" -"
                   sh $<TARGET_FILE:tclf_config_doc_tool>
                   ${PROJECT_SOURCE_DIR}/firmware/deploy/wheelchair_limits.toml
                   ${CMAKE_CURRENT_BINARY_DIR}/effective_wheelchair_limits.toml)
  set_tests_properties(config_effective_round_trip PROPERTIES LABELS firmware)
endif()

# tclf-controller under systemd: sd_notify READY/WATCHDOG from the watchdog thread, the
# heartbeat the loop feeds (no heap), journal priority prefixes (firmware/service/).
tclf_add_gtest(test_service_notify.cpp
               LINKLIBS tclf_service tclf_hal_clock tclf_test_alloc_counter LABELS firmware)
