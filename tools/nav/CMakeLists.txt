# tclf-nav: a command-line DDS client of tclf-controller's ROS 2 interface (docs/ros2.md,
# "tclf-nav"). Built with TCLF_WITH_DDS (tools/CMakeLists.txt); tclf_nav: its path files and DDS
# client, for the tests.
tclf_add_library(tclf_nav STATIC src/path_file.cpp src/client.cpp)
target_include_directories(tclf_nav PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_nav PUBLIC tclf_ros2 tclf_config)

tclf_add_executable(tclf_nav_tool src/main.cpp)
set_target_properties(tclf_nav_tool PROPERTIES OUTPUT_NAME tclf-nav
                                               RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(tclf_nav_tool PRIVATE tclf_nav tclf_version)
