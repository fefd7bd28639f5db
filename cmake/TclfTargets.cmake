# The helpers every target goes through (the PX4 px4_add_library / px4_add_unit_gtest idea):
#   tclf_add_library(name ...)      add_library + the common flags: a target cannot miss them
#   tclf_add_executable(name ...)   add_executable + the common flags
#   tclf_add_gtest(file.cpp LINKLIBS ... [LABELS ...])  one CTest test named after its file, in
#                                                       its folder's test binary
#   tclf_add_generated_c_library(name ...)  generated C (idlc) with the C subset of the warnings
# The common flags (tclf_add_common_flags): warnings as errors, -fno-exceptions -fno-rtti.
# tclf_check_target_flags() fails the configure on a target of core/, hal/, firmware/ or tools/
# that got none of those, the generated-C or the test flags.

set(TCLF_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                  -Wnon-virtual-dtor -Wold-style-cast -Wcast-align -Woverloaded-virtual
                  -Wnull-dereference -Wdouble-promotion -Wformat=2 -Wimplicit-fallthrough -Werror)

# TCLF_SANITIZE (preset ci: undefined): the sanitizers the code that ships is compiled with, the
# targets of core/, hal/ and firmware/, stopping at the first report. Test and tool sources are
# compiled without: at -O2 the instrumentation takes 2 to 2.7 times as long on their Eigen-heavy
# files (tools/ci/compile-times.py), and what they call of the firmware is instrumented.
# Everything links the runtime.
set(TCLF_SANITIZE "" CACHE STRING
    "-fsanitize= list for the targets of core/, hal/ and firmware/ (e.g. undefined); empty: none")
set(TCLF_SANITIZE_COMPILE_OPTIONS "")
if(TCLF_SANITIZE)
  set(TCLF_SANITIZE_COMPILE_OPTIONS -fsanitize=${TCLF_SANITIZE} -fno-sanitize=vptr
                                    -fno-sanitize-recover=all)
  add_link_options(-fsanitize=${TCLF_SANITIZE})
endif()

# Flags for every non-test target: core/, hal/, firmware/ and the tools that link them.
function(tclf_add_common_flags target)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "INTERFACE_LIBRARY")
    return()
  endif()
  target_compile_options(${target} PRIVATE ${TCLF_WARNINGS} -fno-exceptions -fno-rtti)
  file(RELATIVE_PATH where "${PROJECT_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}")
  if(where MATCHES "^(core|hal|firmware)(/|$)")
    target_compile_options(${target} PRIVATE ${TCLF_SANITIZE_COMPILE_OPTIONS})
  endif()
  set_target_properties(${target} PROPERTIES TCLF_FLAGS common)
endfunction()

# Flags for test and benchmark code: same warnings, exceptions allowed (GoogleTest uses them).
function(tclf_add_test_flags target)
  target_compile_options(${target} PRIVATE ${TCLF_WARNINGS} -Wno-null-dereference)
  set_target_properties(${target} PROPERTIES TCLF_FLAGS test)
endfunction()

# tclf_add_library(<name> [WITH_EXCEPTIONS] [STATIC|SHARED|OBJECT|INTERFACE] <sources...>) and
# tclf_add_executable(<name> [WITH_EXCEPTIONS] <sources...>): add_library / add_executable, then
# the common flags. WITH_EXCEPTIONS is for host tools whose dependencies throw (IPOPT, Google
# Benchmark): the same warnings, exceptions and RTTI on (the test flags).
# Every non-test target in core/, hal/, firmware/ and tools/ is made through these;
# tclf_check_target_flags() fails the configure on one that is not.
function(tclf_add_library name)
  _tclf_add_target(add_library ${name} ${ARGN})
endfunction()

function(tclf_add_executable name)
  _tclf_add_target(add_executable ${name} ${ARGN})
endfunction()

# _tclf_add_target(<add_library|add_executable> <name> [WITH_EXCEPTIONS] <arguments...>)
function(_tclf_add_target command name)
  cmake_parse_arguments(PARSE_ARGV 2 arg "WITH_EXCEPTIONS" "" "")
  cmake_language(CALL ${command} ${name} ${arg_UNPARSED_ARGUMENTS})
  if(arg_WITH_EXCEPTIONS)
    tclf_add_test_flags(${name})
  else()
    tclf_add_common_flags(${name})
  endif()
  get_target_property(type ${name} TYPE)
  if(TCLF_UNITY_BUILD GREATER 0 AND NOT type STREQUAL "INTERFACE_LIBRARY")
    set_target_properties(${name} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE ${TCLF_UNITY_BUILD})
  endif()
endfunction()

# tclf_add_generated_c_library(<name> <sources...>): a static library of generated C (idlc's
# output): the C subset of the common warnings, as errors. Its headers are the generator's, so
# users include them as system headers.
set(TCLF_C_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wconversion -Wno-sign-conversion
                    -Wcast-align -Wnull-dereference -Wdouble-promotion -Wformat=2
                    -Wimplicit-fallthrough -Werror)
function(tclf_add_generated_c_library name)
  add_library(${name} STATIC ${ARGN})
  target_compile_options(${name} PRIVATE ${TCLF_C_WARNINGS})
  set_target_properties(${name} PROPERTIES TCLF_FLAGS generated-c C_STANDARD 11
                                           C_STANDARD_REQUIRED ON)
endfunction()

# tclf_check_target_flags(<folder>...): every compiled target defined in these top-level folders
# (and below) got the common or the test flags; a plain add_library/add_executable there fails the
# configure. Call it from the top-level CMakeLists.txt after its add_subdirectory calls.
function(tclf_check_target_flags)
  get_property(dirs DIRECTORY "${PROJECT_SOURCE_DIR}" PROPERTY SUBDIRECTORIES)
  while(dirs)
    list(POP_FRONT dirs dir)
    get_property(children DIRECTORY "${dir}" PROPERTY SUBDIRECTORIES)
    list(APPEND dirs ${children})
    file(RELATIVE_PATH where "${PROJECT_SOURCE_DIR}" "${dir}")
    string(REGEX REPLACE "/.*" "" top "${where}")
    if(NOT top IN_LIST ARGN)
      continue()
    endif()
    get_property(targets DIRECTORY "${dir}" PROPERTY BUILDSYSTEM_TARGETS)
    foreach(target ${targets})
      get_target_property(type ${target} TYPE)
      get_target_property(flags ${target} TCLF_FLAGS)
      if(type MATCHES "^(STATIC_LIBRARY|SHARED_LIBRARY|MODULE_LIBRARY|OBJECT_LIBRARY|EXECUTABLE)$"
         AND NOT flags)
        message(FATAL_ERROR "${where}/CMakeLists.txt: target ${target} has no tclf flags "
                            "(warnings as errors, -fno-exceptions -fno-rtti): make it with "
                            "tclf_add_library or tclf_add_executable (cmake/TclfTargets.cmake)")
      endif()
    endforeach()
  endwhile()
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

# How the test binaries are built (not the firmware and tools, which keep the toolchain's defaults):
#   TCLF_TEST_LINKER      -fuse-ld= for the test binaries (default lld, which needs less CPU
#                         than GNU ld for them). Empty: the toolchain's linker.
#   TCLF_VCAN_TESTS       OFF leaves out the vcan-labelled tests (the cross build: they run in a
#                         guest kernel of the native build only).
include(CheckLinkerFlag)
set(TCLF_TEST_LINKER lld CACHE STRING "Linker (-fuse-ld=) of the test binaries; empty: the default")
set(TCLF_TEST_LINK_OPTIONS "")
if(TCLF_TEST_LINKER AND TCLF_BUILD_TESTS)
  check_linker_flag(CXX "-fuse-ld=${TCLF_TEST_LINKER}" TCLF_TEST_LINKER_WORKS_${TCLF_TEST_LINKER})
  if(TCLF_TEST_LINKER_WORKS_${TCLF_TEST_LINKER})
    set(TCLF_TEST_LINK_OPTIONS -fuse-ld=${TCLF_TEST_LINKER})
  else()
    # A cross GCC looks for <triplet>-ld.lld, which Debian's lld does not install: give it a
    # folder (-B) that holds ld.lld alone.
    find_program(TCLF_TEST_LINKER_PROGRAM ld.${TCLF_TEST_LINKER})
    if(TCLF_TEST_LINKER_PROGRAM)
      set(dir ${CMAKE_BINARY_DIR}/tclf-test-linker)
      file(MAKE_DIRECTORY ${dir})
      file(CREATE_LINK ${TCLF_TEST_LINKER_PROGRAM} ${dir}/ld.${TCLF_TEST_LINKER} SYMBOLIC)
      check_linker_flag(CXX "-fuse-ld=${TCLF_TEST_LINKER};-B${dir}"
                        TCLF_TEST_LINKER_WORKS_${TCLF_TEST_LINKER}_B)
      if(TCLF_TEST_LINKER_WORKS_${TCLF_TEST_LINKER}_B)
        set(TCLF_TEST_LINK_OPTIONS -fuse-ld=${TCLF_TEST_LINKER} -B${dir})
      endif()
    endif()
  endif()
  if(NOT TCLF_TEST_LINK_OPTIONS)
    message(STATUS "tclf: -fuse-ld=${TCLF_TEST_LINKER} does not link here: tests use the default "
                   "linker (Debian package lld, or -DTCLF_TEST_LINKER=)")
  endif()
endif()
option(TCLF_VCAN_TESTS "Build the tests that need a vcan0 (label vcan)" ON)
# Unity build of the test binaries: up to N files of a folder compiled as one translation unit, so
# the Eigen and core templates they share are instantiated once (the stage times with and without:
# docs/results/ci-run-time.md). 0: every file on its own (the default, for quick rebuilds of one
# file); the CI presets set 8. The files of a folder must then not define the same names at namespace scope:
# shared helpers go into the folder's header (e.g. tests/firmware/loop_harness.hpp).
set(TCLF_TEST_UNITY_BUILD 0 CACHE STRING "Files per unity translation unit of a test binary (0: off)")
# The same for the libraries and tools (tclf_add_library, tclf_add_executable): the ci, aarch64
# and armhf presets set 8. A batch can hide a missing include: the dev and release presets build
# each file on its own.
set(TCLF_UNITY_BUILD 0 CACHE STRING "Files per unity translation unit of a library or tool (0: off)")

# tclf_add_test_build_flags(<target>): TCLF_TEST_LINKER on a test binary.
function(tclf_add_test_build_flags target)
  get_target_property(type ${target} TYPE)
  if(type STREQUAL "EXECUTABLE" AND TCLF_TEST_LINK_OPTIONS)
    target_link_options(${target} PRIVATE ${TCLF_TEST_LINK_OPTIONS})
  endif()
endfunction()

# tclf_add_gtest(<source.cpp> LINKLIBS <libs...> [LABELS <labels...>] [TIMEOUT <s>]
#                [DEFINITIONS <defs...>] [DEPENDS <targets...>] [OWN_EXECUTABLE])
# One CTest test per file, named after it (tests/core/test_ball.cpp -> test_ball), but not one
# binary per file: the files of one folder are compiled into that folder's binary
# (tests/core -> tests_core), which the file's CTest test runs as
#   tests_core --tclf_test_file=tests/core/test_ball.cpp   (tests/support/test_main.cpp)
# so a failure names its file and `ctest -R test_ball` selects it. A CTest test tests_core_files
# fails when a test of the binary is defined outside its files (e.g. in a header).
# Kept apart:
#   - a file linking the allocation counter (tclf_test_alloc_counter), or given OWN_EXECUTABLE,
#     is its own binary named after the file: the counter replaces operator new and malloc for
#     the whole process;
#   - files labelled vcan share tests_<folder>_vcan (they run inside the guest kernel).
# The target test_ball exists either way (for a shared binary, a utility target that builds it):
# `cmake --build ... --target test_ball`. DEFINITIONS are compile definitions of this file only
# (generator expressions allowed); DEPENDS are targets built before the binary (programs the test
# runs). LINKLIBS go to the whole binary.
function(tclf_add_gtest source)
  cmake_parse_arguments(arg "OWN_EXECUTABLE" "TIMEOUT" "LINKLIBS;LABELS;DEFINITIONS;DEPENDS" ${ARGN})
  get_filename_component(name ${source} NAME_WE)
  if("vcan" IN_LIST arg_LABELS AND NOT TCLF_VCAN_TESTS)
    return()
  endif()
  get_filename_component(path ${source} ABSOLUTE BASE_DIR ${CMAKE_CURRENT_SOURCE_DIR})
  file(RELATIVE_PATH file ${PROJECT_SOURCE_DIR} ${path})
  file(RELATIVE_PATH folder ${PROJECT_SOURCE_DIR}/tests ${CMAKE_CURRENT_SOURCE_DIR})
  string(MAKE_C_IDENTIFIER "${folder}" folder)
  if(arg_OWN_EXECUTABLE OR tclf_test_alloc_counter IN_LIST arg_LINKLIBS
     OR tclf::test_alloc_counter IN_LIST arg_LINKLIBS)
    set(exe ${name})
  elseif("vcan" IN_LIST arg_LABELS)
    set(exe tests_${folder}_vcan)
  else()
    set(exe tests_${folder})
  endif()
  if(NOT TARGET ${exe})
    _tclf_add_test_executable(${exe})
  endif()
  target_sources(${exe} PRIVATE ${path})
  target_link_libraries(${exe} PRIVATE ${arg_LINKLIBS})
  if(arg_DEFINITIONS)
    set_property(SOURCE ${path} TARGET_DIRECTORY ${exe} APPEND PROPERTY COMPILE_DEFINITIONS
                 ${arg_DEFINITIONS})
    if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
      # GCC 12 at -O2 reports false -Warray-bounds, -Wrestrict, -Wstringop-overflow/-overread in
      # libstdc++'s std::string operator+ on a path macro + literal (known GCC 12 false
      # positives), depending on the length of the checkout path: not in the code under test.
      set_property(SOURCE ${path} TARGET_DIRECTORY ${exe} APPEND PROPERTY COMPILE_OPTIONS
                   -Wno-array-bounds -Wno-restrict -Wno-stringop-overflow
                   -Wno-stringop-overread)
    endif()
  endif()
  if(arg_DEPENDS)
    add_dependencies(${exe} ${arg_DEPENDS})
  endif()
  set_property(TARGET ${exe} APPEND PROPERTY TCLF_TEST_FILES ${file})
  if(exe STREQUAL name)
    set(command ${exe})
  else()
    add_custom_target(${name})
    add_dependencies(${name} ${exe})
    set(command ${exe} --tclf_test_file=${file})
  endif()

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
  # One CTest test per file, no gtest_discover_tests: cheap under qemu and inside user-mode Linux.
  add_test(NAME ${name} COMMAND ${command})
  set_tests_properties(${name} PROPERTIES ${props})
  if(arg_LABELS)
    # Set apart: a list value inside ${props} would be flattened into extra arguments.
    set_tests_properties(${name} PROPERTIES LABELS "${arg_LABELS}")
  endif()
endfunction()

# A test binary of tclf_add_gtest: the test flags, tests/support's main and the shared
# precompiled header (TCLF_TEST_PCH), a unity build if TCLF_TEST_UNITY_BUILD; for a binary of
# several files, the CTest test <exe>_files.
function(_tclf_add_test_executable exe)
  add_executable(${exe})
  target_link_libraries(${exe} PRIVATE tclf::test_scale tclf_test_main GTest::gtest
                                       Eigen3::Eigen)
  tclf_add_test_flags(${exe})
  tclf_add_test_build_flags(${exe})
  if(TCLF_TEST_PCH)
    target_precompile_headers(${exe} REUSE_FROM tclf_test_main)
  endif()
  if(TCLF_TEST_UNITY_BUILD GREATER 0)
    set_target_properties(${exe} PROPERTIES UNITY_BUILD ON
                                            UNITY_BUILD_BATCH_SIZE ${TCLF_TEST_UNITY_BUILD})
  endif()
  if(exe MATCHES "^tests_")
    add_test(NAME ${exe}_files
             COMMAND ${exe}
                     "--tclf_check_test_files=$<JOIN:$<TARGET_PROPERTY:${exe},TCLF_TEST_FILES>,$<COMMA>>")
    set_tests_properties(${exe}_files PROPERTIES TIMEOUT 60)
  endif()
endfunction()

# The folders of the research tools, left out unless TCLF_BUILD_RESEARCH_TOOLS (CMakeLists.txt).
set(TCLF_RESEARCH_SUBDIRECTORIES tools/bench tools/reproduce_paper)

# _tclf_left_out(<var> <path>): why <path> (from the repo root) is left out, empty if it is not:
# listed in TCLF_SKIP_SUBDIRECTORIES, or a research folder with TCLF_BUILD_RESEARCH_TOOLS off.
function(_tclf_left_out var path)
  set(${var} "" PARENT_SCOPE)
  if(path IN_LIST TCLF_SKIP_SUBDIRECTORIES)
    set(${var} "TCLF_SKIP_SUBDIRECTORIES" PARENT_SCOPE)
  elseif(path IN_LIST TCLF_RESEARCH_SUBDIRECTORIES AND NOT TCLF_BUILD_RESEARCH_TOOLS)
    set(${var} "TCLF_BUILD_RESEARCH_TOOLS is OFF" PARENT_SCOPE)
  endif()
endfunction()

# add_subdirectory for each listed child that has a CMakeLists.txt (lets modules arrive one by one).
# Folders listed in TCLF_SKIP_SUBDIRECTORIES (paths from the repo root, e.g. tools/bench) are left
# out: the cross presets use it for host-only tools. So are the research folders when
# TCLF_BUILD_RESEARCH_TOOLS is off.
macro(tclf_add_subdirectories)
  foreach(child ${ARGN})
    file(RELATIVE_PATH _tclf_child_path "${tclf_SOURCE_DIR}" "${CMAKE_CURRENT_SOURCE_DIR}/${child}")
    _tclf_left_out(_tclf_child_reason "${_tclf_child_path}")
    if(_tclf_child_reason)
      message(STATUS "tclf: ${_tclf_child_path}/ left out (${_tclf_child_reason})")
    elseif(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/${child}/CMakeLists.txt")
      add_subdirectory(${child})
    endif()
  endforeach()
endmacro()

# tclf_folder_skipped(<var> <path>): TRUE when <path> (from the repo root, e.g. tools/bench) or a
# folder above it is left out (TCLF_SKIP_SUBDIRECTORIES, or TCLF_BUILD_RESEARCH_TOOLS off for a
# research folder). Tests of a left-out tool use it as their condition, so a build leaves them
# out by the same rule that leaves out the tool.
function(tclf_folder_skipped var path)
  set(${var} FALSE PARENT_SCOPE)
  while(path)
    _tclf_left_out(reason "${path}")
    if(reason)
      set(${var} TRUE PARENT_SCOPE)
      return()
    endif()
    get_filename_component(path "${path}" DIRECTORY)
  endwhile()
endfunction()
