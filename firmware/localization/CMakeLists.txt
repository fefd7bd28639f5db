# tclf_localization: map-frame pose corrections from a localizer on top of wheel odometry
# (PoseCorrector: the odometry history, the latency composition, gating and blending).
tclf_add_library(tclf_localization STATIC src/pose_corrector.cpp)
add_library(tclf::localization ALIAS tclf_localization)
target_include_directories(tclf_localization PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_localization PUBLIC tclf_odometry tclf_core)
