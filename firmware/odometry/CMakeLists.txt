add_library(tclf_odometry STATIC src/odometry.cpp)
add_library(tclf::odometry ALIAS tclf_odometry)
target_include_directories(tclf_odometry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
tclf_add_common_flags(tclf_odometry)
