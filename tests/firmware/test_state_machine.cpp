#include <gtest/gtest.h>

#include "tclf/firmware/state_machine.hpp"

namespace tclf::firmware {
namespace {

constexpr TimeNs kMs = 1'000'000;

// A healthy cycle at time now: fresh odometry and drive status, neutral drive, bus up.
StateMachineInputs healthy(TimeNs now_ns) {
  StateMachineInputs in;
  in.now_ns = now_ns;
  in.odometry_ever_valid = true;
  in.last_valid_odometry_ns = now_ns;
  in.drive_status_ever_valid = true;
  in.last_drive_status_ns = now_ns;
  in.drive_neutral = true;
  in.bus_ok = true;
  return in;
}

StateMachineInputs reversed(TimeNs now_ns) {
  StateMachineInputs in = healthy(now_ns);
  in.reverse_heading = true;
  return in;
}

class StateMachineTest : public ::testing::Test {
 protected:
  StateMachine sm{StateMachineConfig{}};
  TimeNs now = 1000 * kMs;

  StateMachineOutput enable() {
    StateMachineInputs in = healthy(now);
    in.enable_request = true;
    return sm.step(in);
  }
  StateMachineOutput tick(StateMachineInputs in) {
    now += 10 * kMs;
    in.now_ns = now;
    return sm.step(in);
  }
  StateMachineOutput tick() { return tick(healthy(now + 10 * kMs)); }
};

TEST_F(StateMachineTest, PowersUpIdleAndCommandsZero) {
  const auto out = sm.step(healthy(now));
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_TRUE(out.zero_now);
}

TEST_F(StateMachineTest, ValidEnableWithFreshInputsStartsTracking) {
  const auto out = enable();
  EXPECT_EQ(out.state, ControllerState::tracking);
  EXPECT_TRUE(out.entered_tracking);
  EXPECT_FALSE(out.zero_now);
  EXPECT_EQ(tick().state, ControllerState::tracking);
}

TEST_F(StateMachineTest, EnableRefusedWithoutFreshOdometry) {
  StateMachineInputs in = healthy(now);
  in.enable_request = true;
  in.last_valid_odometry_ns = now - 31 * kMs;
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::odometry_timeout, 0u);
}

TEST_F(StateMachineTest, EnableRefusedWhenTheDriveReportsAFaultOrIsSilent) {
  StateMachineInputs in = healthy(now);
  in.enable_request = true;
  in.drive_fault = true;
  EXPECT_EQ(sm.step(in).state, ControllerState::idle);
  in = healthy(now);
  in.enable_request = true;
  in.drive_status_ever_valid = false;
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::drive_status_timeout, 0u);
}

TEST_F(StateMachineTest, EnableRefusedWhenTheDriveIsNotNeutral) {
  StateMachineInputs in = healthy(now);
  in.enable_request = true;
  in.drive_neutral = false;
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::drive_not_neutral, 0u);
}

TEST_F(StateMachineTest, OdometryTimeoutStopsThenReturnsToIdleIfItComesBack) {
  enable();
  StateMachineInputs in = healthy(now);
  in.last_valid_odometry_ns = now - 25 * kMs;  // 35 ms old at the next tick
  auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::odometry_timeout, 0u);
  EXPECT_TRUE(out.ramp_to_zero);
  // Odometry back, chair at rest: IDLE, not FAULT.
  in = healthy(now + 10 * kMs);
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, OdometryLostWhileStoppingLatchesFault) {
  enable();
  const TimeNs last = now;
  StateMachineInputs in = healthy(now);
  in.last_valid_odometry_ns = last;
  for (int k = 0; k < 25; ++k) {
    tick(in);
  }
  EXPECT_EQ(sm.state(), ControllerState::fault);
  EXPECT_NE(sm.reasons() & fault_bit::odometry_lost, 0u);
}

TEST_F(StateMachineTest, DriveStatusMissingStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy(now);
  in.last_drive_status_ns = now - 205 * kMs;
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in.stopped = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::drive_status_timeout, 0u);
}

TEST_F(StateMachineTest, DriveFaultStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy(now);
  in.drive_fault = true;
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy(now);
  in.drive_fault = true;
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);
}

TEST_F(StateMachineTest, BadOdometryCountersStopButDoNotFault) {
  enable();
  StateMachineInputs in = healthy(now);
  in.odometry_e2e_bad = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::odometry_e2e, 0u);
  in = healthy(now);
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, EstopZeroesAtOnceAndFaults) {
  enable();
  StateMachineInputs in = healthy(now);
  in.estop_request = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_TRUE(out.zero_now);
  EXPECT_NE(out.reasons & fault_bit::estop, 0u);
}

TEST_F(StateMachineTest, FaultHoldsUntilResetThenNeedsAFreshEnable) {
  enable();
  StateMachineInputs in = healthy(now);
  in.estop_request = true;
  tick(in);
  EXPECT_EQ(tick().state, ControllerState::fault);  // no reset: stays
  in = healthy(now);
  in.enable_request = true;  // enable alone does nothing in FAULT
  EXPECT_EQ(tick(in).state, ControllerState::fault);
  in = healthy(now);
  in.fault_reset_request = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_TRUE(out.zero_now);
  EXPECT_EQ(tick().state, ControllerState::idle);  // not tracking without enable
}

TEST_F(StateMachineTest, BusOffFaultsAndResetNeedsTheBusBack) {
  enable();
  StateMachineInputs in = healthy(now);
  in.bus_ok = false;
  EXPECT_EQ(tick(in).state, ControllerState::fault);
  in.fault_reset_request = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);  // bus still down: reset refused
  in = healthy(now);
  in.fault_reset_request = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, NonFiniteZeroesAndFaults) {
  enable();
  StateMachineInputs in = healthy(now);
  in.non_finite = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_TRUE(out.zero_now);
  EXPECT_NE(out.reasons & fault_bit::non_finite, 0u);
}

TEST_F(StateMachineTest, EndOfTrajectoryStopsThenIdle) {
  enable();
  StateMachineInputs in = healthy(now);
  in.trajectory_finished = true;
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy(now);
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, DisableStopsThenIdle) {
  enable();
  StateMachineInputs in = healthy(now);
  in.disable_request = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::disabled, 0u);
}

TEST_F(StateMachineTest, OverrunsInARowFault) {
  enable();
  StateMachineInputs in = healthy(now);
  in.overruns_in_row = 19;
  EXPECT_EQ(tick(in).state, ControllerState::tracking);
  in.overruns_in_row = 20;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::overruns, 0u);
}

TEST_F(StateMachineTest, HeadingHeldNearPiStopsThenFaults) {
  enable();
  // Held for less than reverse_hold (1 s): still tracking.
  for (int k = 0; k < 100; ++k) {
    ASSERT_EQ(tick(reversed(now + 10 * kMs)).state, ControllerState::tracking) << k;
  }
  EXPECT_EQ(tick(reversed(now + 10 * kMs)).state, ControllerState::stopping);
  StateMachineInputs in = reversed(now + 10 * kMs);
  in.stopped = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::reverse_tracking, 0u);
}

TEST_F(StateMachineTest, BriefHeadingExcursionDoesNotStop) {
  enable();
  for (int k = 0; k < 50; ++k) tick(reversed(now + 10 * kMs));
  tick();  // back below the threshold: the hold timer restarts
  for (int k = 0; k < 50; ++k) {
    ASSERT_EQ(tick(reversed(now + 10 * kMs)).state, ControllerState::tracking);
  }
}

TEST_F(StateMachineTest, ImplausibleOdometryStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy(now);
  in.odometry_implausible = true;
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy(now);
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);
}

}  // namespace
}  // namespace tclf::firmware
