# Allocation counter for tests that assert "no heap after start-up". Link it into a test binary and
# every operator new/delete (and, without ASan, malloc/calloc/realloc/free) is counted.
add_library(tclf_test_alloc_counter STATIC alloc_counter.cpp)
add_library(tclf::test_alloc_counter ALIAS tclf_test_alloc_counter)
target_include_directories(tclf_test_alloc_counter PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
tclf_add_test_flags(tclf_test_alloc_counter)
