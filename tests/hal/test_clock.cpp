#include <gtest/gtest.h>

#include "tclf/hal/monotonic_clock.hpp"
#include "tclf/hal/simulated_clock.hpp"

namespace tclf::hal {
namespace {

TEST(SimulatedClock, MovesOnlyWhenTold) {
  SimulatedClock clock(1'000);
  EXPECT_EQ(clock.now_ns(), 1'000);
  EXPECT_EQ(clock.now_ns(), 1'000);
  clock.advance_ns(500);
  EXPECT_EQ(clock.now_ns(), 1'500);
  EXPECT_TRUE(clock.set_ns(10'000));
  EXPECT_EQ(clock.now_ns(), 10'000);
}

TEST(SimulatedClock, NeverGoesBackwards) {
  SimulatedClock clock(5'000);
  EXPECT_FALSE(clock.set_ns(4'000));
  clock.advance_ns(-100);
  EXPECT_EQ(clock.now_ns(), 5'000);
}

TEST(SimulatedClock, SleepJumpsToTheDeadline) {
  SimulatedClock clock;
  Clock& as_clock = clock;
  as_clock.sleep_until_ns(20'000'000);  // lock-step: one 20 ms period passes at once
  EXPECT_EQ(clock.now_ns(), 20'000'000);
  as_clock.sleep_until_ns(10'000'000);  // a deadline in the past returns at once
  EXPECT_EQ(clock.now_ns(), 20'000'000);
}

TEST(MonotonicClock, IsMonotonicAndSleepsToTheDeadline) {
  MonotonicClock clock;
  const TimeNs t0 = clock.now_ns();
  EXPECT_GT(t0, 0);
  const TimeNs deadline = t0 + 2'000'000;
  clock.sleep_until_ns(deadline);
  EXPECT_GE(clock.now_ns(), deadline);  // absolute sleep: never returns early
  clock.sleep_until_ns(t0);             // past deadline: returns at once
  EXPECT_GE(monotonic_now_ns(), deadline);
}

}  // namespace
}  // namespace tclf::hal
