# tclf-loop-latency: the firmware ControlLoop in real time (MonotonicClock, absolute deadlines) on
# the in-process virtual bus with the simulated drive stepped in the same thread, against
# cyclictest (rt-tests) at the same period and priority; --requests-per-s adds a flood of run-time
# references through ReferenceService (request_flood.hpp), --dds-traffic (with TCLF_WITH_DDS) the
# controller's ROS 2 node and a peer process sending it paths and tf (dds_traffic.hpp). Run it
# through tools/bench/loop-latency.
tclf_add_executable(tclf-loop-latency src/loop_latency_main.cpp src/request_flood.cpp)
target_link_libraries(tclf-loop-latency PRIVATE tclf_bench_scenarios tclf_loop tclf_config tclf_robot_sim tclf_version
                                                tclf_hal_virtual tclf_hal_clock tclf_protocol
                                                tclf_reference tclf_localization)
target_compile_definitions(tclf-loop-latency
                           PRIVATE TCLF_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/firmware/deploy/wheelchair.toml")
if(TCLF_WITH_DDS)
  target_sources(tclf-loop-latency PRIVATE src/dds_traffic.cpp)
  target_link_libraries(tclf-loop-latency PRIVATE tclf_ros2_node tclf_bootstrap)
  # Both processes run Cyclone DDS on the project's loopback-only configuration.
  target_compile_definitions(
    tclf-loop-latency
    PRIVATE TCLF_WITH_DDS=1
            TCLF_DDS_LOOPBACK_CONFIG="${PROJECT_SOURCE_DIR}/tests/ros2/cyclonedds-loopback.xml")
endif()
