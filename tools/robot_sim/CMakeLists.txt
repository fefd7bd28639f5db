# The simulated wheelchair. tclf_wheelchair_model is the plant alone (no bus, no OS);
# tclf_robot_sim adds the CAN adapter (RobotSimNode) and the [sim] config table (the shared
# tables are read through the firmware's schema, tclf_config);
# tclf-robot-sim runs it in real time on SocketCAN.
add_library(tclf_wheelchair_model STATIC src/wheelchair_model.cpp)
target_include_directories(tclf_wheelchair_model PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
tclf_add_common_flags(tclf_wheelchair_model)

add_library(tclf_robot_sim STATIC src/robot_sim_node.cpp src/sim_config.cpp)
target_link_libraries(tclf_robot_sim PUBLIC tclf_wheelchair_model tclf_protocol tclf_hal tclf_core
                                     PRIVATE tclf_config tclf_toml)
tclf_add_common_flags(tclf_robot_sim)

add_executable(tclf_robot_sim_tool src/main.cpp)
set_target_properties(tclf_robot_sim_tool PROPERTIES OUTPUT_NAME tclf-robot-sim
                                                     RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(tclf_robot_sim_tool PRIVATE tclf_robot_sim tclf_hal_socketcan tclf_hal_clock)
tclf_add_common_flags(tclf_robot_sim_tool)
