cmake_minimum_required(VERSION 3.25)
project(tclf VERSION 0.1.0 LANGUAGES CXX)

# Layout and data flow: core <- firmware -> hal. tools/ and tests/ sit on top of all three.
set(CMAKE_CXX_STANDARD 23)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Every function and object in a section of its own, and the linker drops what nothing uses: a
# binary carries only the code it calls, however its objects are batched (TCLF_UNITY_BUILD; in
# batches without this, the aarch64 tclf-controller linked every constraint's solvers: its size
# and budget are in tools/ci/size-budget.sh).
add_compile_options(-ffunction-sections -fdata-sections)
add_link_options(LINKER:--gc-sections)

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

# ROS 2 on the wire without ROS (firmware/ros2, docs/ros2.md): Eclipse Cyclone DDS 0.10, the line
# rmw_cyclonedds_cpp uses in Humble and Jazzy (Debian: cyclonedds-dev, cyclonedds-tools for idlc;
# a cross build finds the target's cyclonedds-dev through multiarch, e.g. cyclonedds-dev:arm64).
# On by default where it is found; every other feature builds without it. A preset that turns it
# off says why in TCLF_DDS_OFF_REASON, which the configure prints.
find_package(CycloneDDS 0.10 CONFIG QUIET)
option(TCLF_WITH_DDS "Build the ROS 2 DDS transport (firmware/ros2) into tclf-controller"
       ${CycloneDDS_FOUND})
set(TCLF_DDS_OFF_REASON "" CACHE STRING "Why TCLF_WITH_DDS is off (printed by the configure)")
if(TCLF_WITH_DDS)
  if(NOT CycloneDDS_FOUND)
    message(FATAL_ERROR "TCLF_WITH_DDS=ON but Cyclone DDS 0.10 was not found for "
                        "${CMAKE_SYSTEM_PROCESSOR}: apt-get install cyclonedds-dev "
                        "cyclonedds-tools (cross: dpkg --add-architecture arm64, then "
                        "cyclonedds-dev:arm64), or configure with -DTCLF_WITH_DDS=OFF")
  endif()
  enable_language(C)  # idlc generates C
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): on, Cyclone DDS ${CycloneDDS_VERSION} "
                 "from ${CycloneDDS_DIR}")
  # The arm64 package's dependencies are spelled out in a cross build (cmake/TclfPackage.cmake).
  string(APPEND TCLF_DEB_EXTRA_DEPENDS ", libddsc0debian (>= 0.10.2)")
elseif(TCLF_DDS_OFF_REASON)
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): off: ${TCLF_DDS_OFF_REASON}")
elseif(CycloneDDS_FOUND)
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): off (-DTCLF_WITH_DDS=OFF; Cyclone DDS "
                 "${CycloneDDS_VERSION} is at ${CycloneDDS_DIR})")
else()
  message(STATUS "tclf: ROS 2 over DDS (TCLF_WITH_DDS): off: no Cyclone DDS 0.10 for "
                 "${CMAKE_SYSTEM_PROCESSOR} (install cyclonedds-dev cyclonedds-tools; cross: "
                 "cyclonedds-dev:<arch> through multiarch)")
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
