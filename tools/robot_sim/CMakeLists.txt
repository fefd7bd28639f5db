# The simulated wheelchair. tclf_wheelchair_model is the plant alone (no bus, no OS);
# tclf_robot_sim adds the CAN adapter (RobotSimNode) and the [sim] config table (the shared
# tables are read through the firmware's schema, tclf_config);
# tclf-robot-sim runs it in real time on SocketCAN.
tclf_add_library(tclf_wheelchair_model STATIC src/wheelchair_model.cpp)
target_include_directories(tclf_wheelchair_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
# tclf::wrap_angle; the protocol's 24-bit tick counter (protocol::kTickCounterMask).
target_link_libraries(tclf_wheelchair_model PUBLIC tclf_protocol PRIVATE tclf_core)

# The drive-profile front ends (cia402_front_end.cpp, odrive_front_end.cpp) put the simulated
# drives of tools/drive_sim on the bus; SimConfig holds the [drive] table (tclf_config).
tclf_add_library(tclf_robot_sim STATIC src/robot_sim_node.cpp src/sim_config.cpp
                 src/cia402_front_end.cpp src/odrive_front_end.cpp src/sim_localizer.cpp)
target_link_libraries(tclf_robot_sim PUBLIC tclf_wheelchair_model tclf_protocol tclf_hal tclf_core
                                            tclf_config
                                     PRIVATE tclf_toml tclf_cia402_slave tclf_odrive_axis_sim)

tclf_add_executable(tclf_robot_sim_tool src/main.cpp)
set_target_properties(tclf_robot_sim_tool PROPERTIES OUTPUT_NAME tclf-robot-sim
                                                     RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(tclf_robot_sim_tool PRIVATE tclf_robot_sim tclf_bootstrap tclf_hal_socketcan
                                                  tclf_hal_clock tclf_version)
