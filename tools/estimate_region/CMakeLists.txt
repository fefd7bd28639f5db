# The certified region W (Definition 4, Remark 11): α_max estimate, slice data, validation and
# the certificate in the firmware config. Tool code (threads, heap); the maths is core's, the
# config reading and the objects built from it are the firmware's (tclf_bootstrap, tclf_config).
find_package(Threads REQUIRED)
tclf_add_library(tclf_region INTERFACE)
target_include_directories(tclf_region INTERFACE ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_region INTERFACE tclf_core Threads::Threads)

tclf_add_executable(tclf-estimate-region src/main.cpp src/trajectory_mode.cpp src/envelope_mode.cpp
                                           src/certify.cpp)
target_link_libraries(tclf-estimate-region PRIVATE tclf_region tclf_bootstrap tclf_config tclf_version)
