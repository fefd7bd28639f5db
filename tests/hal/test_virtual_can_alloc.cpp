// No heap allocation after construction: a full send/receive/fault/hook cycle on the virtual bus
// must not call operator new.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdlib>
#include <new>

#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"

namespace {
std::atomic<std::size_t> g_allocations{0};
}  // namespace

// This binary's own counting allocator (tests/support's shared one did not exist when this was
// written; do not link both: they would both replace operator new).
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) {
    return p;
  }
  throw std::bad_alloc();
}
void* operator new[](std::size_t size) { return operator new(size); }
void operator delete(void* p) noexcept { std::free(p); }
void operator delete[](void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }
void operator delete[](void* p, std::size_t) noexcept { std::free(p); }

namespace tclf::hal {
namespace {

TEST(VirtualCanAlloc, NoHeapAfterConstruction) {
  SimulatedClock clock;
  VirtualCanConfig config;
  config.latency_ns = 1'000'000;
  config.loss_probability = 0.1;
  config.duplication_probability = 0.1;
  config.corruption_probability = 0.1;
  VirtualCanBus bus(clock, config);
  auto a = bus.attach();
  auto b = bus.attach();
  ASSERT_TRUE(a.has_value() && b.has_value());

  const std::size_t before = g_allocations.load();
  CanFrame frame;
  frame.id = 0x123;
  frame.dlc = 8;
  std::uint64_t received = 0;
  for (int i = 0; i < 5'000; ++i) {
    frame.data[0] = static_cast<std::uint8_t>(i);
    (void)(*a)->send(frame);
    CanFrame in;
    while ((*b)->receive(in, 2'000'000).ok()) {
      ++received;
    }
    if (i == 2'000) {
      bus.set_bus_state(BusState::down);
    } else if (i == 2'100) {
      bus.set_bus_state(BusState::error_active);
    }
    (*a)->service(clock.now_ns());
    (*b)->service(clock.now_ns());
    clock.advance_ns(500'000);
  }
  const std::size_t after = g_allocations.load();
  EXPECT_EQ(after - before, 0U);
  EXPECT_GT(received, 0U);
}

}  // namespace
}  // namespace tclf::hal
