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
