# tclf_loop: the control loop, read → update → write → publish (loop_stages.hpp).
tclf_add_library(tclf_loop STATIC src/control_loop.cpp src/read_stage.cpp src/update_stage.cpp
                                    src/write_stage.cpp src/publish_stage.cpp src/histogram.cpp
                                    src/runner.cpp src/version_publisher.cpp)
add_library(tclf::loop ALIAS tclf_loop)
target_include_directories(tclf_loop PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_loop PUBLIC tclf_bootstrap tclf_config tclf_state_machine tclf_odometry tclf_telemetry
                                       tclf_drive_profiles tclf_reference tclf_localization
                                       tclf_protocol tclf_hal tclf_core tclf_version)
