# tclf_bootstrap: the one start-up path (bootstrap.hpp): read the config, validate() it once into a
# ValidatedConfig, check the certificate of W, build() the plant (trajectory, U, controller, drive
# profile) and the bus's acceptance filters. The loop is created from what it gives.
tclf_add_library(tclf_bootstrap STATIC src/validate.cpp src/plant.cpp src/bootstrap.cpp)
add_library(tclf::bootstrap ALIAS tclf_bootstrap)
target_include_directories(tclf_bootstrap PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_bootstrap PUBLIC tclf_config tclf_drive_profiles tclf_protocol tclf_hal
                                            tclf_core)
