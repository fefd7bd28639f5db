# tclf-nav: its path files without a bus (label tools), and its client against the ROS 2
# transport's participant in the same process, on loopback (label ros2; CYCLONEDDS_URI is
# tests/ros2/cyclonedds-loopback.xml, as for every DDS test).
tclf_add_gtest(test_nav_path_file.cpp LINKLIBS tclf_nav LABELS tools)
tclf_add_gtest(test_nav_client.cpp LINKLIBS tclf_nav LABELS ros2)
set_property(TEST test_nav_client APPEND PROPERTY ENVIRONMENT
             "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/ros2/cyclonedds-loopback.xml")
target_include_directories(tests_nav PRIVATE ${PROJECT_SOURCE_DIR}/tests/ros2)
# tclf-nav batch (one participant, one command a stdin line, as the HIL runner drives it): the
# exit line after each command, without a controller.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME nav_batch COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_nav_batch.sh
                                  $<TARGET_FILE:tclf_nav_tool>
                                  ${PROJECT_SOURCE_DIR}/firmware/deploy/mission.toml)
  set_tests_properties(nav_batch PROPERTIES LABELS tools TIMEOUT 60 FAIL_REGULAR_EXPRESSION "FAIL - "
                       ENVIRONMENT
                       "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/ros2/cyclonedds-loopback.xml")
endif()
