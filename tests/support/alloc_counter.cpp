// Replacement allocation functions that count calls. See include/tclf/test/alloc_counter.hpp.
#include "alloc_counter.hpp"

#include <atomic>
#include <cerrno>
#include <cstddef>
#include <cstdlib>
#include <new>

#if defined(__SANITIZE_ADDRESS__)
#define TCLF_COUNT_MALLOC 0
#elif defined(__has_feature)
#if __has_feature(address_sanitizer)
#define TCLF_COUNT_MALLOC 0
#endif
#endif
#ifndef TCLF_COUNT_MALLOC
#define TCLF_COUNT_MALLOC 1
#endif

namespace {

std::atomic<std::uint64_t> g_allocations{0};
// Initial-exec TLS of the executable: reading it allocates nothing, even in a new thread.
constinit thread_local std::uint64_t t_allocations = 0;

void note_allocation() {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  ++t_allocations;
}

}  // namespace

#if TCLF_COUNT_MALLOC
extern "C" {
void* __libc_malloc(std::size_t size);
void* __libc_calloc(std::size_t count, std::size_t size);
void* __libc_realloc(void* pointer, std::size_t size);
void* __libc_memalign(std::size_t alignment, std::size_t size);
void __libc_free(void* pointer);

void* malloc(std::size_t size) {
  note_allocation();
  return __libc_malloc(size);
}
void* calloc(std::size_t count, std::size_t size) {
  note_allocation();
  return __libc_calloc(count, size);
}
void* realloc(void* pointer, std::size_t size) {
  note_allocation();
  return __libc_realloc(pointer, size);
}
void free(void* pointer) { __libc_free(pointer); }
void* memalign(std::size_t alignment, std::size_t size) {
  note_allocation();
  return __libc_memalign(alignment, size);
}
void* aligned_alloc(std::size_t alignment, std::size_t size) {
  note_allocation();
  return __libc_memalign(alignment, size);
}
int posix_memalign(void** out, std::size_t alignment, std::size_t size) {
  if (alignment < sizeof(void*) || (alignment & (alignment - 1)) != 0) {
    return EINVAL;
  }
  note_allocation();
  void* pointer = __libc_memalign(alignment, size);
  if (pointer == nullptr) {
    return ENOMEM;
  }
  *out = pointer;
  return 0;
}
}  // extern "C"

namespace {
void* raw_alloc(std::size_t size) { return __libc_malloc(size == 0 ? 1 : size); }
void* raw_aligned_alloc(std::size_t size, std::size_t alignment) {
  return __libc_memalign(alignment, size == 0 ? 1 : size);
}
void raw_free(void* pointer) { __libc_free(pointer); }
}  // namespace
#else
namespace {
void* raw_alloc(std::size_t size) { return std::malloc(size == 0 ? 1 : size); }
void* raw_aligned_alloc(std::size_t size, std::size_t alignment) {
  const std::size_t rounded = (size + alignment - 1) / alignment * alignment;
  return std::aligned_alloc(alignment, rounded == 0 ? alignment : rounded);
}
void raw_free(void* pointer) { std::free(pointer); }
}  // namespace
#endif

namespace tclf::test {

std::uint64_t total_allocations() { return g_allocations.load(std::memory_order_relaxed); }
std::uint64_t thread_allocations() { return t_allocations; }

bool counts_malloc() { return TCLF_COUNT_MALLOC != 0; }

}  // namespace tclf::test

namespace {

void* counted_new(std::size_t size) {
  note_allocation();
  for (;;) {
    if (void* pointer = raw_alloc(size)) {
      return pointer;
    }
    std::new_handler handler = std::get_new_handler();
    if (handler == nullptr) {
      throw std::bad_alloc();
    }
    handler();
  }
}

void* counted_new_aligned(std::size_t size, std::align_val_t alignment) {
  note_allocation();
  for (;;) {
    if (void* pointer = raw_aligned_alloc(size, static_cast<std::size_t>(alignment))) {
      return pointer;
    }
    std::new_handler handler = std::get_new_handler();
    if (handler == nullptr) {
      throw std::bad_alloc();
    }
    handler();
  }
}

void* counted_new_nothrow(std::size_t size) noexcept {
  try {
    return counted_new(size);
  } catch (...) {
    return nullptr;
  }
}

void* counted_new_aligned_nothrow(std::size_t size, std::align_val_t alignment) noexcept {
  try {
    return counted_new_aligned(size, alignment);
  } catch (...) {
    return nullptr;
  }
}

}  // namespace

void* operator new(std::size_t size) { return counted_new(size); }
void* operator new[](std::size_t size) { return counted_new(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept {
  return counted_new_nothrow(size);
}
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept {
  return counted_new_nothrow(size);
}
void* operator new(std::size_t size, std::align_val_t alignment) {
  return counted_new_aligned(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment) {
  return counted_new_aligned(size, alignment);
}
void* operator new(std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return counted_new_aligned_nothrow(size, alignment);
}
void* operator new[](std::size_t size, std::align_val_t alignment, const std::nothrow_t&) noexcept {
  return counted_new_aligned_nothrow(size, alignment);
}

void operator delete(void* pointer) noexcept { raw_free(pointer); }
void operator delete[](void* pointer) noexcept { raw_free(pointer); }
void operator delete(void* pointer, std::size_t) noexcept { raw_free(pointer); }
void operator delete[](void* pointer, std::size_t) noexcept { raw_free(pointer); }
void operator delete(void* pointer, const std::nothrow_t&) noexcept { raw_free(pointer); }
void operator delete[](void* pointer, const std::nothrow_t&) noexcept { raw_free(pointer); }
void operator delete(void* pointer, std::align_val_t) noexcept { raw_free(pointer); }
void operator delete[](void* pointer, std::align_val_t) noexcept { raw_free(pointer); }
void operator delete(void* pointer, std::size_t, std::align_val_t) noexcept { raw_free(pointer); }
void operator delete[](void* pointer, std::size_t, std::align_val_t) noexcept { raw_free(pointer); }
void operator delete(void* pointer, std::align_val_t, const std::nothrow_t&) noexcept {
  raw_free(pointer);
}
void operator delete[](void* pointer, std::align_val_t, const std::nothrow_t&) noexcept {
  raw_free(pointer);
}
