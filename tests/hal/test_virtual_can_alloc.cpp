// No heap allocation after construction: a full send/receive/fault/hook cycle on the virtual bus
// must not allocate (tests/support counts new and malloc).
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"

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

  const tclf::test::AllocationCounter allocations;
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
  EXPECT_EQ(allocations.count(), 0U);
  EXPECT_GT(received, 0U);
}

}  // namespace
}  // namespace tclf::hal
