# tclf-sil: the firmware ControlLoop + the simulated wheelchair, lock-step on the virtual bus.
# Binaries go to <build>/bin, next to tclf-controller, which execs its sibling tclf-sil for --sil.
tclf_add_library(tclf_sil STATIC src/sil_runner.cpp src/sil_script.cpp src/sil_localization.cpp)
target_include_directories(tclf_sil PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_sil PUBLIC tclf_core tclf_reference tclf_loop tclf_config
                               PRIVATE tclf_localization tclf_bootstrap tclf_robot_sim
                                       tclf_hal_virtual tclf_hal_clock tclf_protocol tclf_toml)

tclf_add_executable(tclf_sil_tool src/main.cpp)
set_target_properties(tclf_sil_tool PROPERTIES OUTPUT_NAME tclf-sil
                                               RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)
target_link_libraries(tclf_sil_tool PRIVATE tclf_sil tclf_version)
