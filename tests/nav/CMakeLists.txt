# tclf-nav: its path files without a bus (label tools), and its client against the ROS 2
# transport's participant in the same process, on loopback (label ros2; CYCLONEDDS_URI is
# tests/ros2/cyclonedds-loopback.xml, as for every DDS test).
tclf_add_gtest(test_nav_path_file.cpp LINKLIBS tclf_nav LABELS tools)
tclf_add_gtest(test_nav_client.cpp LINKLIBS tclf_nav LABELS ros2)
set_property(TEST test_nav_client APPEND PROPERTY ENVIRONMENT
             "CYCLONEDDS_URI=file://${PROJECT_SOURCE_DIR}/tests/ros2/cyclonedds-loopback.xml")
target_include_directories(tests_nav PRIVATE ${PROJECT_SOURCE_DIR}/tests/ros2)
