# tclf_telemetry: lock-free SPSC telemetry ring (Boost.Lockfree) and the CSV logger thread with
# its files (a new one per start and per size cap, the newest kept: telemetry_files.hpp).
find_package(Boost 1.74 REQUIRED)
find_package(Threads REQUIRED)
tclf_add_library(tclf_telemetry STATIC src/telemetry.cpp src/telemetry_files.cpp)
add_library(tclf::telemetry ALIAS tclf_telemetry)
target_include_directories(tclf_telemetry PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(tclf_telemetry PUBLIC tclf_localization tclf_core Boost::headers Threads::Threads)
