# tclf-loop-latency: the firmware ControlLoop in real time (MonotonicClock, absolute deadlines) on
# the in-process virtual bus with the simulated drive stepped in the same thread, against
# cyclictest (rt-tests) at the same period and priority; --requests-per-s adds a flood of run-time
# references through ReferenceService (request_flood.hpp). Run it through tools/bench/loop-latency.
tclf_add_executable(tclf-loop-latency src/loop_latency_main.cpp src/request_flood.cpp)
target_link_libraries(tclf-loop-latency PRIVATE tclf_bench_scenarios tclf_loop tclf_config tclf_robot_sim tclf_version
                                                tclf_hal_virtual tclf_hal_clock tclf_protocol
                                                tclf_reference tclf_localization)
target_compile_definitions(tclf-loop-latency
                           PRIVATE TCLF_DEFAULT_CONFIG="${PROJECT_SOURCE_DIR}/firmware/deploy/wheelchair.toml")
