#pragma once
// #include "alloc_counter.hpp" (link tclf_test_alloc_counter).
// Counts heap allocations made while an AllocationCounter is alive:
//
//   tclf::test::AllocationCounter counter;
//   run_the_loop();
//   EXPECT_EQ(counter.count(), 0);
//
// Linking tclf_test_alloc_counter replaces every global operator new/delete (plain, array,
// nothrow, aligned, sized) and, when not built with AddressSanitizer, malloc/calloc/realloc/free
// and the memalign family, forwarding to glibc's __libc_* functions. Counts are process-wide
// (every thread), so keep other threads quiet while counting, or count one thread's own
// (ThreadAllocationCounter).
#include <cstdint>

namespace tclf::test {

// Allocations (new, malloc, calloc, realloc, aligned variants) since the process started.
[[nodiscard]] std::uint64_t total_allocations();

// Allocations made by the calling thread since it started.
[[nodiscard]] std::uint64_t thread_allocations();

// True when malloc & co. are counted too (false under ASan, which owns malloc).
[[nodiscard]] bool counts_malloc();

class AllocationCounter {
 public:
  AllocationCounter() : start_(total_allocations()) {}
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;

  // Allocations since construction (or the last reset()).
  [[nodiscard]] std::uint64_t count() const { return total_allocations() - start_; }
  void reset() { start_ = total_allocations(); }

 private:
  std::uint64_t start_;
};

// The calling thread's allocations only, while other threads (a DDS participant) allocate as
// they please: for the real-time thread's "no heap" with the rest of the process running.
class ThreadAllocationCounter {
 public:
  ThreadAllocationCounter() : start_(thread_allocations()) {}
  ThreadAllocationCounter(const ThreadAllocationCounter&) = delete;
  ThreadAllocationCounter& operator=(const ThreadAllocationCounter&) = delete;
  [[nodiscard]] std::uint64_t count() const { return thread_allocations() - start_; }

 private:
  std::uint64_t start_;
};

}  // namespace tclf::test
