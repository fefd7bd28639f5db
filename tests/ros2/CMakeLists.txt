# The ROS 2 transport's tests. Every one of them runs with CYCLONEDDS_URI pointing at the
# loopback-only configuration beside this file (no multicast, unicast peer 127.0.0.1), so no
# test sends a packet to any other address.
set(TCLF_DDS_TEST_ENV "CYCLONEDDS_URI=file://${CMAKE_CURRENT_SOURCE_DIR}/cyclonedds-loopback.xml")
function(tclf_add_dds_gtest source)
  tclf_add_gtest(${source} ${ARGN})
  get_filename_component(name ${source} NAME_WE)
  set_property(TEST ${name} APPEND PROPERTY ENVIRONMENT "${TCLF_DDS_TEST_ENV}")
endfunction()

tclf_add_dds_gtest(test_ros2_golden_cdr.cpp LINKLIBS tclf_ros2 LABELS ros2)
tclf_add_dds_gtest(test_ros2_decode.cpp LINKLIBS tclf_ros2 tclf_test_alloc_counter LABELS ros2)
tclf_add_dds_gtest(test_ros2_participant.cpp LINKLIBS tclf_ros2 LABELS ros2)
tclf_add_gtest(test_ros2_outbox.cpp LINKLIBS tclf_ros2 tclf_test_alloc_counter LABELS ros2)
# The front end and the loop feed on a lock-step loop under the allocation counter, and the loop's
# thread with a ControllerNode talking to a DDS peer.
tclf_add_dds_gtest(test_ros2_front_end.cpp
                   LINKLIBS tclf_ros2_node tclf_hal_virtual tclf_test_alloc_counter LABELS ros2)

# The transport alone in a process of its own (the RTPS capture, tclf-nav's round trip, figures).
add_executable(tclf_ros2_test_node ros2_node_main.cpp)
target_link_libraries(tclf_ros2_test_node PRIVATE tclf_ros2)
tclf_add_test_flags(tclf_ros2_test_node)

# The announced topic and type names and QoS of every endpoint, from Wireshark's RTPS dissector
# (tshark; needs root or dumpcap's capture capabilities). Captures the domain's ports on every
# interface and fails on any packet that is not 127.0.0.1 → 127.0.0.1.
find_package(Python3 COMPONENTS Interpreter)
find_program(TCLF_TSHARK tshark)
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME ros2_wire_sedp
           COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/test_ros2_wire.py
                   --node $<TARGET_FILE:tclf_ros2_test_node>)
  set_tests_properties(ros2_wire_sedp PROPERTIES LABELS ros2 TIMEOUT 120
                                                 ENVIRONMENT "${TCLF_DDS_TEST_ENV}")
endif()

# Every Cyclone DDS configuration of the project without multicast; the tests' and the
# transport's built-in default on loopback only.
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME dds_configs_no_multicast
           COMMAND Python3::Interpreter ${CMAKE_CURRENT_SOURCE_DIR}/check_dds_configs.py
                   ${PROJECT_SOURCE_DIR})
  set_tests_properties(dds_configs_no_multicast PROPERTIES LABELS ros2)
endif()

# docs/ros2.md's topic table is the endpoint table's (tclf-ros2-doc --markdown).
if(NOT CMAKE_CROSSCOMPILING)
  add_test(NAME ros2_topic_table
           COMMAND ${PROJECT_SOURCE_DIR}/tests/support/check_readme_section.sh ${TCLF_DOC_ROS2}
                   ros2-topic-table $<TARGET_FILE:tclf_ros2_doc_tool> --markdown)
  set_tests_properties(ros2_topic_table PROPERTIES LABELS ros2)
endif()
