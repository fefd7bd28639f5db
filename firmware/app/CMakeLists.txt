# tclf-controller: the firmware executable. Built into <build>/bin so that --sil finds the
# sibling tclf-sil (tools/sil puts it there too).
# The shipping binary is never skipped: without its bus backend the configure stops.
if(NOT TARGET tclf_hal_socketcan)
  message(FATAL_ERROR "tclf-controller needs tclf_hal_socketcan (hal/socketcan/): "
                      "do not list hal/socketcan in TCLF_SKIP_SUBDIRECTORIES")
endif()
tclf_add_executable(tclf_controller src/main.cpp)
set_target_properties(tclf_controller PROPERTIES OUTPUT_NAME tclf-controller
                                                 RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(tclf_controller PRIVATE tclf_loop tclf_service tclf_hal_socketcan
                                              tclf_hal_clock tclf_version)
install(TARGETS tclf_controller RUNTIME DESTINATION bin)
# [ros2] mode = "on" needs the DDS transport in the binary; without it the mode is refused at
# start-up with the reason (main.cpp).
if(TCLF_WITH_DDS)
  target_link_libraries(tclf_controller PRIVATE tclf_ros2_node)
  target_compile_definitions(tclf_controller PRIVATE TCLF_WITH_DDS=1)
endif()
