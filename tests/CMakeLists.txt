if(NOT GTest_FOUND)
  message(FATAL_ERROR "GoogleTest not found: install libgtest-dev (tools/test.sh does this as root)")
endif()
tclf_add_subdirectories(support core hal protocol firmware sim e2e hil tools)
