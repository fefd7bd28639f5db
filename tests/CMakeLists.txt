if(NOT GTest_FOUND)
  message(FATAL_ERROR "GoogleTest not found: install libgtest-dev (tools/test.sh does this as root)")
endif()
tclf_add_subdirectories(support core hal protocol firmware localization reference drive package)
# The simulator, SIL, end-to-end, HIL and tool tests run programs from tools/.
if(TCLF_BUILD_TOOLS)
  tclf_add_subdirectories(sim drive_sim e2e hil qemu tools cli)
endif()
