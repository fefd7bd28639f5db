# The two helpers every target goes through (the PX4 px4_add_common_flags / px4_add_unit_gtest idea):
#   tclf_add_common_flags(target)   warnings as errors, and -fno-exceptions -fno-rtti for firmware code
#   tclf_add_gtest(file.cpp LINKLIBS ... [LABELS ...])  one test binary named after its file

set(TCLF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
                  -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough -Werror)

# Flags for every non-test target: core/, hal/, firmware/ and the tools that link them.
function(tclf_add_common_flags target)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    return()
  endif()
  target_compile_options(${target} PRIVATE ${TCLF_WARNINGS} -fno-exceptions -fno-rtti)
endfunction()

# Flags for test and benchmark code: same warnings, exceptions allowed (GoogleTest uses them).
function(tclf_add_test_flags target)
  target_compile_options(${target} PRIVATE ${TCLF_WARNINGS} -Wno-null-dereference)
endfunction()

if(CMAKE_CROSSCOMPILING AND TCLF_BUILD_TESTS)
  include(CrossGTest)  # GoogleTest built for the target from /usr/src/googletest
endif()
find_package(GTest QUIET)
include(GoogleTest)

if(CMAKE_CROSSCOMPILING_EMULATOR)
  # Tests run under the emulator (the aarch64 preset: qemu-aarch64) get TCLF_TEST_SCALE, read by
  # tests/support/test_scale.hpp, and at most this ctest timeout. The native counts under qemu:
  #   cmake --preset aarch64 -DTCLF_EMULATED_TEST_SCALE=1 -DTCLF_EMULATED_TEST_TIMEOUT_S=900
  set(TCLF_EMULATED_TEST_SCALE 0.05 CACHE STRING
      "Fraction (0, 1] of the random case counts run under CMAKE_CROSSCOMPILING_EMULATOR")
  set(TCLF_EMULATED_TEST_TIMEOUT_S 120 CACHE STRING
      "Upper bound of each test's ctest timeout under CMAKE_CROSSCOMPILING_EMULATOR (seconds)")
endif()

# tclf_add_gtest(<source.cpp> LINKLIBS <libs...> [LABELS <labels...>] [TIMEOUT <s>])
# The test binary is named after its file: tests/core/test_ball.cpp -> test_ball.
function(tclf_add_gtest source)
  cmake_parse_arguments(arg "" "TIMEOUT" "LINKLIBS;LABELS" ${ARGN})
  get_filename_component(name ${source} NAME_WE)
  add_executable(${name} ${source})
  target_link_libraries(${name} PRIVATE ${arg_LINKLIBS} tclf::test_scale GTest::gtest
                                        GTest::gtest_main)
  tclf_add_test_flags(${name})
  if(NOT arg_TIMEOUT)
    set(arg_TIMEOUT 300)
  endif()
  if(CMAKE_CROSSCOMPILING_EMULATOR)
    # Under qemu-user: fewer random cases (tests/support/test_scale.hpp) and a timeout that still
    # catches a hang but fails within minutes.
    if(arg_TIMEOUT GREATER TCLF_EMULATED_TEST_TIMEOUT_S)
      set(arg_TIMEOUT ${TCLF_EMULATED_TEST_TIMEOUT_S})
    endif()
    set(props TIMEOUT ${arg_TIMEOUT} ENVIRONMENT "TCLF_TEST_SCALE=${TCLF_EMULATED_TEST_SCALE}")
  else()
    set(props TIMEOUT ${arg_TIMEOUT})
  endif()
  if("vcan" IN_LIST arg_LABELS)
    # A vcan0 test that skips (no vcan0) is reported as skipped, and tools/ci/vcan.sh fails on it.
    list(APPEND props SKIP_REGULAR_EXPRESSION "\\[  SKIPPED \\]")
  endif()
  # One CTest test per binary keeps the run cheap under qemu and inside user-mode Linux.
  add_test(NAME ${name} COMMAND ${name})
  set_tests_properties(${name} PROPERTIES ${props})
  if(arg_LABELS)
    # Set apart: a list value inside ${props} would be flattened into extra arguments.
    set_tests_properties(${name} PROPERTIES LABELS "${arg_LABELS}")
  endif()
endfunction()

# add_subdirectory for each listed child that has a CMakeLists.txt (lets modules arrive one by one).
# Folders listed in TCLF_SKIP_SUBDIRECTORIES (paths from the repo root, e.g. tools/bench) are left
# out: the cross presets use it for host-only tools.
macro(tclf_add_subdirectories)
  foreach(child ${ARGN})
    file(RELATIVE_PATH _tclf_child_path "${tclf_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/${child}")
    if(_tclf_child_path IN_LIST TCLF_SKIP_SUBDIRECTORIES)
      message(STATUS "tclf: ${_tclf_child_path}/ left out (TCLF_SKIP_SUBDIRECTORIES)")
    elseif(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt")
      add_subdirectory(${child})
    endif()
  endforeach()
endmacro()
