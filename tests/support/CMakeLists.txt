# Allocation counter for tests that assert "no heap after start-up". Link it into a test binary and
# every operator new/delete (and, without ASan, malloc/calloc/realloc/free) is counted.
add_library(tclf_test_alloc_counter STATIC alloc_counter.cpp)
add_library(tclf::test_alloc_counter ALIAS tclf_test_alloc_counter)
target_include_directories(tclf_test_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
tclf_add_test_flags(tclf_test_alloc_counter)

# Case counts scaled by TCLF_TEST_SCALE (test_scale.hpp): header-only, linked into every
# tclf_add_gtest binary by cmake/TclfTargets.cmake.
add_library(tclf_test_scale INTERFACE)
add_library(tclf::test_scale ALIAS tclf_test_scale)
target_include_directories(tclf_test_scale INTERFACE ${CMAKE_CURRENT_SOURCE_DIR})
tclf_add_gtest(test_scaled_counts.cpp LABELS support)
