#include <gtest/gtest.h>

#include <bit>
#include <cerrno>
#include <cmath>
#include <vector>

#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"

namespace tclf::hal {
namespace {

constexpr TimeNs kMs = 1'000'000;

CanFrame counter_frame(std::uint32_t id, std::uint32_t counter) {
  CanFrame frame;
  frame.id = id;
  frame.dlc = 8;
  for (std::size_t i = 0; i < 4; ++i) {
    frame.data[i] = static_cast<std::uint8_t>(counter >> (8 * i));
  }
  frame.data[4] = 0xA5;
  return frame;
}

std::uint32_t counter_of(const CanFrame& frame) {
  std::uint32_t counter = 0;
  for (std::size_t i = 0; i < 4; ++i) {
    counter |= static_cast<std::uint32_t>(frame.data[i]) << (8 * i);
  }
  return counter;
}

struct Fixture {
  explicit Fixture(const VirtualCanConfig& config = {}) : bus(clock, config) {}
  VirtualCanEndpoint& attach(const VirtualCanEndpointConfig& config = {}) {
    auto endpoint = bus.attach(config);
    EXPECT_TRUE(endpoint.has_value());
    return **endpoint;
  }
  SimulatedClock clock;
  VirtualCanBus bus;
};

TEST(VirtualCan, DeliversInSendOrder) {
  Fixture f;
  auto& a = f.attach();
  auto& b = f.attach();
  for (std::uint32_t i = 0; i < 200; ++i) {
    ASSERT_TRUE(a.send(counter_frame(0x100 + (i % 3), i)).ok());
  }
  CanFrame frame;
  for (std::uint32_t i = 0; i < 200; ++i) {
    ASSERT_TRUE(b.receive(frame, 0).ok());
    EXPECT_EQ(counter_of(frame), i);
    EXPECT_EQ(frame.id, 0x100 + (i % 3));
  }
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
  EXPECT_EQ(a.stats().frames_out, 200U);
  EXPECT_EQ(b.stats().frames_in, 200U);
}

TEST(VirtualCan, FansOutToEveryOtherEndpointButNotTheSender) {
  Fixture f;
  auto& a = f.attach();
  auto& b = f.attach();
  auto& c = f.attach();
  ASSERT_TRUE(a.send(counter_frame(0x10, 7)).ok());
  ASSERT_TRUE(b.send(counter_frame(0x20, 8)).ok());
  CanFrame frame;
  ASSERT_TRUE(c.receive(frame, 0).ok());
  EXPECT_EQ(frame.id, 0x10U);
  ASSERT_TRUE(c.receive(frame, 0).ok());
  EXPECT_EQ(frame.id, 0x20U);
  ASSERT_TRUE(b.receive(frame, 0).ok());
  EXPECT_EQ(frame.id, 0x10U);
  ASSERT_TRUE(a.receive(frame, 0).ok());
  EXPECT_EQ(frame.id, 0x20U);
  EXPECT_EQ(a.receive(frame, 0).status, IoStatus::would_block);  // no own frames
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
}

TEST(VirtualCan, FiltersLikeCanRawFilter) {
  Fixture f;
  auto& a = f.attach();
  VirtualCanEndpointConfig config;
  config.filters[0] = CanFilter{0x100, 0x7F0, false};
  config.filter_count = 1;
  auto& b = f.attach(config);
  ASSERT_TRUE(a.send(counter_frame(0x105, 1)).ok());
  ASSERT_TRUE(a.send(counter_frame(0x205, 2)).ok());
  CanFrame extended = counter_frame(0x105, 3);
  extended.extended = true;
  ASSERT_TRUE(a.send(extended).ok());
  CanFrame frame;
  ASSERT_TRUE(b.receive(frame, 0).ok());
  EXPECT_EQ(counter_of(frame), 1U);
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
}

TEST(VirtualCan, LatencyDelaysDeliveryOnTheClock) {
  VirtualCanConfig config;
  config.latency_ns = 5 * kMs;
  Fixture f(config);
  auto& a = f.attach();
  auto& b = f.attach();
  ASSERT_TRUE(a.send(counter_frame(0x1, 1)).ok());
  CanFrame frame;
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
  f.clock.advance_ns(4 * kMs);
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
  f.clock.advance_ns(1 * kMs);
  ASSERT_TRUE(b.receive(frame, 0).ok());
  EXPECT_EQ(frame.rx_time_ns, 5 * kMs);
}

TEST(VirtualCan, TimeoutWaitsOnlyForFramesInFlightLockStep) {
  VirtualCanConfig config;
  config.latency_ns = 5 * kMs;
  Fixture f(config);
  auto& a = f.attach();
  auto& b = f.attach();
  CanFrame frame;
  // Nothing in flight: returns at once and leaves the clock alone (it can never block forever).
  EXPECT_EQ(b.receive(frame, 100 * kMs).status, IoStatus::would_block);
  EXPECT_EQ(f.clock.now_ns(), 0);
  ASSERT_TRUE(a.send(counter_frame(0x1, 1)).ok());
  // Due after the timeout: no wait.
  EXPECT_EQ(b.receive(frame, 2 * kMs).status, IoStatus::would_block);
  EXPECT_EQ(f.clock.now_ns(), 0);
  // Due within the timeout: the simulated clock jumps to the delivery time.
  ASSERT_TRUE(b.receive(frame, 10 * kMs).ok());
  EXPECT_EQ(f.clock.now_ns(), 5 * kMs);
  EXPECT_EQ(frame.rx_time_ns, 5 * kMs);
}

TEST(VirtualCan, RxOverflowIsCountedAndKeepsTheOldest) {
  Fixture f;
  auto& a = f.attach();
  VirtualCanEndpointConfig config;
  config.rx_queue_length = 16;
  auto& b = f.attach(config);
  for (std::uint32_t i = 0; i < 20; ++i) {
    ASSERT_TRUE(a.send(counter_frame(0x1, i)).ok());
  }
  EXPECT_EQ(b.stats().rx_overflow_drops, 4U);
  CanFrame frame;
  for (std::uint32_t i = 0; i < 16; ++i) {
    ASSERT_TRUE(b.receive(frame, 0).ok());
    EXPECT_EQ(counter_of(frame), i);
  }
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
}

TEST(VirtualCan, TxQueueFullIsWouldBlockAndCounted) {
  VirtualCanConfig config;
  config.latency_ns = 1 * kMs;
  Fixture f(config);
  VirtualCanEndpointConfig tx_config;
  tx_config.tx_queue_length = 2;
  auto& a = f.attach(tx_config);
  auto& b = f.attach();
  EXPECT_TRUE(a.send(counter_frame(0x1, 0)).ok());
  EXPECT_TRUE(a.send(counter_frame(0x1, 1)).ok());
  EXPECT_EQ(a.send(counter_frame(0x1, 2)).status, IoStatus::would_block);
  EXPECT_EQ(a.stats().tx_queue_full, 1U);
  f.clock.advance_ns(1 * kMs);  // the two in flight are delivered: room again
  EXPECT_TRUE(a.send(counter_frame(0x1, 3)).ok());
  a.set_tx_blocked(true);
  EXPECT_EQ(a.send(counter_frame(0x1, 4)).status, IoStatus::would_block);
  EXPECT_EQ(a.stats().tx_queue_full, 2U);
  a.set_tx_blocked(false);
  EXPECT_EQ(a.stats().frames_out, 3U);
  f.clock.advance_ns(1 * kMs);
  CanFrame frame;
  std::vector<std::uint32_t> got;
  while (b.receive(frame, 0).ok()) {
    got.push_back(counter_of(frame));
  }
  EXPECT_EQ(got, (std::vector<std::uint32_t>{0, 1, 3}));
}

TEST(VirtualCan, RejectsFramesNoControllerCouldSend) {
  Fixture f;
  auto& a = f.attach();
  CanFrame bad_dlc = counter_frame(0x1, 0);
  bad_dlc.dlc = 9;
  CanFrame bad_id = counter_frame(0x800, 0);  // 12 bits on a standard frame
  EXPECT_EQ(a.send(bad_dlc).errno_value, EINVAL);
  EXPECT_EQ(a.send(bad_id).errno_value, EINVAL);
  bad_id.extended = true;  // fine as a 29-bit identifier
  EXPECT_TRUE(a.send(bad_id).ok());
  EXPECT_EQ(a.stats().rejected_frames, 2U);
}

TEST(VirtualCan, AttachIsBounded) {
  Fixture f;
  for (std::size_t i = 0; i < kVirtualCanMaxEndpoints; ++i) {
    EXPECT_TRUE(f.bus.attach().has_value());
  }
  const auto extra = f.bus.attach();
  ASSERT_FALSE(extra.has_value());
  EXPECT_EQ(extra.error().errno_value, ENOSPC);
}

// |count - n p| within 5 binomial standard deviations (a fixed seed makes it deterministic; the
// bound only says the draws have the configured rates).
void expect_rate(std::uint64_t count, double n, double p) {
  const double sigma = std::sqrt(n * p * (1.0 - p));
  EXPECT_NEAR(static_cast<double>(count), n * p, 5.0 * sigma + 1.0);
}

TEST(VirtualCan, LossDuplicationAndCorruptionHaveTheirRates) {
  VirtualCanConfig config;
  config.loss_probability = 0.10;
  config.duplication_probability = 0.05;
  config.corruption_probability = 0.20;
  config.seed = 42;
  constexpr int kFrames = 20'000;
  Fixture f(config);
  auto& a = f.attach();
  auto& b = f.attach();
  CanFrame frame;
  std::uint64_t received = 0;
  std::uint64_t one_bit = 0;
  std::uint64_t worse = 0;
  for (int i = 0; i < kFrames; ++i) {
    const CanFrame sent = counter_frame(0x42, static_cast<std::uint32_t>(i));
    ASSERT_TRUE(a.send(sent).ok());
    while (b.receive(frame, 0).ok()) {
      ++received;
      int flipped = 0;
      for (std::size_t k = 0; k < 8; ++k) {
        flipped += std::popcount(static_cast<unsigned>(frame.data[k] ^ sent.data[k]));
      }
      one_bit += flipped == 1 ? 1U : 0U;
      worse += flipped > 1 ? 1U : 0U;
    }
  }
  const auto& faults = f.bus.fault_stats();
  expect_rate(faults.lost, kFrames, 0.10);
  const double kept = static_cast<double>(kFrames - static_cast<int>(faults.lost));
  expect_rate(faults.duplicated, kept, 0.05);
  expect_rate(faults.corrupted, kept, 0.20);
  EXPECT_EQ(received, static_cast<std::uint64_t>(kFrames) - faults.lost + faults.duplicated);
  EXPECT_EQ(worse, 0U);  // corruption flips exactly one payload bit
  // Every corrupted frame shows one flipped bit (duplicates carry the same flip).
  EXPECT_GE(one_bit, faults.corrupted);
}

std::vector<CanFrame> trace(std::uint64_t seed) {
  VirtualCanConfig config;
  config.loss_probability = 0.2;
  config.duplication_probability = 0.2;
  config.corruption_probability = 0.2;
  config.latency_ns = 1 * kMs;
  config.seed = seed;
  Fixture f(config);
  auto& a = f.attach();
  auto& b = f.attach();
  auto& c = f.attach();
  std::vector<CanFrame> out;
  CanFrame frame;
  for (std::uint32_t i = 0; i < 500; ++i) {
    EXPECT_TRUE(a.send(counter_frame(0x10, i)).ok());
    if (i % 3 == 0) {
      EXPECT_TRUE(c.send(counter_frame(0x20, i)).ok());
    }
    f.clock.advance_ns(kMs / 2);
    while (b.receive(frame, 0).ok()) {
      out.push_back(frame);
    }
  }
  return out;
}

bool same(const std::vector<CanFrame>& x, const std::vector<CanFrame>& y) {
  if (x.size() != y.size()) {
    return false;
  }
  for (std::size_t i = 0; i < x.size(); ++i) {
    if (x[i].id != y[i].id || x[i].data != y[i].data || x[i].rx_time_ns != y[i].rx_time_ns) {
      return false;
    }
  }
  return true;
}

TEST(VirtualCan, SameSeedSameTrace) {
  const auto first = trace(7);
  const auto second = trace(7);
  ASSERT_FALSE(first.empty());
  EXPECT_TRUE(same(first, second));
  EXPECT_FALSE(same(first, trace(8)));
}

TEST(VirtualCan, DownHookFailsIoUntilServiceReopens) {
  Fixture f;
  auto& a = f.attach();
  auto& b = f.attach();
  ASSERT_TRUE(a.send(counter_frame(0x1, 0)).ok());
  f.bus.set_bus_state(BusState::down);
  EXPECT_EQ(a.stats().bus_state, BusState::down);
  EXPECT_EQ(a.send(counter_frame(0x1, 1)).errno_value, ENETDOWN);
  CanFrame frame;
  EXPECT_EQ(b.receive(frame, 0).errno_value, ENETDOWN);  // the queued frame went with the socket
  f.bus.set_bus_state(BusState::error_active);
  EXPECT_EQ(b.stats().bus_state, BusState::down);  // back only after service(), like a reopen
  a.service(f.clock.now_ns());
  b.service(f.clock.now_ns());
  EXPECT_EQ(b.stats().bus_state, BusState::error_active);
  EXPECT_EQ(b.stats().reopen_count, 1U);
  EXPECT_EQ(b.receive(frame, 0).status, IoStatus::would_block);
  ASSERT_TRUE(a.send(counter_frame(0x1, 2)).ok());
  ASSERT_TRUE(b.receive(frame, 0).ok());
  EXPECT_EQ(counter_of(frame), 2U);
}

TEST(VirtualCan, BusOffAndErrorPassiveHooks) {
  Fixture f;
  auto& a = f.attach();
  auto& b = f.attach();
  a.set_bus_state(BusState::bus_off);
  EXPECT_EQ(a.stats().bus_state, BusState::bus_off);
  EXPECT_EQ(a.send(counter_frame(0x1, 0)).status, IoStatus::error);
  ASSERT_TRUE(b.send(counter_frame(0x2, 0)).ok());
  CanFrame frame;
  EXPECT_EQ(a.receive(frame, 0).status, IoStatus::would_block);  // a bus-off node hears nothing
  a.set_bus_state(BusState::error_passive);
  EXPECT_EQ(a.stats().bus_state, BusState::error_passive);
  EXPECT_TRUE(a.send(counter_frame(0x1, 1)).ok());  // degraded but still talking
  ASSERT_TRUE(b.receive(frame, 0).ok());
  EXPECT_EQ(counter_of(frame), 1U);
}

}  // namespace
}  // namespace tclf::hal
