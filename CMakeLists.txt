cmake_minimum_required(VERSION 3.25)
project(tclf VERSION 0.1.0 LANGUAGES CXX)

# Layout and data flow: core <- firmware -> hal. tools/ and tests/ sit on top of all three.
set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(TCLF_BUILD_TESTS "Build the GoogleTest suites" ON)
option(TCLF_BUILD_TOOLS "Build tools/ (simulators, reproduction, benchmarks)" ON)
option(TCLF_BUILD_FUZZERS "Build libFuzzer harnesses (needs clang)" OFF)
# The tools a chair never needs, for measuring and reproducing the paper: tools/bench (controller
# and NMPC benchmarks, loop latency, SIL speed; IPOPT, Google Benchmark) and tools/reproduce_paper
# (Sec. 6.3 and the figures' data). Off by default and in the release preset; on in the ci, dev
# and aarch64 presets, and in the scripts that run them (tools/reproduce-paper, tools/bench/run.sh,
# tools/bench/loop-latency). Their tests follow it (tclf_folder_skipped); no package ships them.
option(TCLF_BUILD_RESEARCH_TOOLS "Build tools/bench and tools/reproduce_paper (research only)" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(TclfTargets)
include(TclfDocs)

find_package(Eigen3 3.4 REQUIRED NO_MODULE)

# ROS 2 on the wire without ROS (firmware/ros2, tools/nav): Eclipse Cyclone DDS 0.10, the line
# rmw_cyclonedds_cpp uses in Humble and Jazzy (Debian: cyclonedds-dev, cyclonedds-tools for idlc).
# On by default where it is found; every other feature builds without it.
find_package(CycloneDDS 0.10 CONFIG QUIET)
option(TCLF_WITH_DDS "Build the ROS 2 DDS transport (firmware/ros2) and tclf-nav" ${CycloneDDS_FOUND})
if(TCLF_WITH_DDS)
  if(NOT CycloneDDS_FOUND)
    message(FATAL_ERROR "TCLF_WITH_DDS=ON but Cyclone DDS was not found: apt-get install "
                        "cyclonedds-dev cyclonedds-tools (cross: cyclonedds-dev:arm64), or "
                        "configure with -DTCLF_WITH_DDS=OFF")
  endif()
  enable_language(C)  # idlc generates C
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): on, Cyclone DDS ${CycloneDDS_VERSION} "
                 "from ${CycloneDDS_DIR}")
else()
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): off (Cyclone DDS "
                 "${CycloneDDS_FOUND}: install cyclonedds-dev cyclonedds-tools to build it)")
endif()

# Before any add_subdirectory: tools/ registers tests of its own (bench_readme_tables).
if(TCLF_BUILD_TESTS)
  enable_testing()
endif()
add_subdirectory(core)
add_subdirectory(hal)
add_subdirectory(firmware)
if(TCLF_BUILD_TOOLS)
  add_subdirectory(tools)
endif()
if(TCLF_BUILD_TESTS)
  add_subdirectory(tests)
endif()
# Every compiled target of these folders got the common (or, named, the test) flags.
tclf_check_target_flags(core hal firmware tools)
# Install rules and the Debian packages tclf and tclf-tools (CPack DEB).
include(TclfPackage)
