# Core tests: pure maths, no OS. Every test_*.cpp here is one test binary (tclf_add_gtest) linking
# tclf::core; the allocation test also links the counter from tests/support.
file(GLOB TCLF_CORE_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.cpp)
foreach(test_source ${TCLF_CORE_TESTS})
  get_filename_component(test_name ${test_source} NAME_WE)
  if(test_name STREQUAL "test_core_no_allocation")
    tclf_add_gtest(${test_source} LINKLIBS tclf::core tclf::test_alloc_counter LABELS core)
  else()
    tclf_add_gtest(${test_source} LINKLIBS tclf::core LABELS core)
  endif()
endforeach()
