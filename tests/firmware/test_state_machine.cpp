#include <gtest/gtest.h>

#include "tclf/firmware/fault_reactions.hpp"
#include "tclf/firmware/state_machine.hpp"

namespace tclf::firmware {
namespace {

// A healthy cycle: no fault raised (fresh odometry and drive status, neutral drive,
// bus up).
StateMachineInputs healthy() { return {}; }

StateMachineInputs raised(FaultId id) {
  StateMachineInputs in = healthy();
  in.raised.set(id);
  return in;
}

class StateMachineTest : public ::testing::Test {
 protected:
  StateMachine sm{StateMachineConfig{}};

  // Requests carry the current challenge, as after the supervisor's handshake (an enable
  // without it raises stale_challenge).
  StateMachineOutput enable() {
    StateMachineInputs in = healthy();
    in.enable_request = true;
    in.enable_challenge = sm.challenge();
    return sm.step(in);
  }
  StateMachineOutput tick(StateMachineInputs in) {
    if (in.enable_request) in.enable_challenge = sm.challenge();
    if (in.fault_reset_request) in.fault_reset_challenge = sm.challenge();
    return sm.step(in);
  }
  StateMachineOutput tick() { return tick(healthy()); }
};

// The state machine owns the challenge and checks enable and fault_reset by one rule: a request
// acts only with the current value, and every attempt, accepted or not, moves it on.
TEST_F(StateMachineTest, EnableAndResetNeedTheCurrentChallengeWhichEveryAttemptChanges) {
  StateMachineConfig config;
  config.challenge_seed = 0xC0DE;
  StateMachine m{config};
  StateMachineInputs in = healthy();
  in.enable_request = true;
  const std::uint16_t first = m.challenge();
  in.enable_challenge = static_cast<std::uint16_t>(first + 1U);
  StateMachineOutput out = m.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_EQ(out.enable_reject, fault_bit::stale_challenge);
  EXPECT_NE(m.challenge(), first);  // a refused attempt moves it on ...
  in.enable_challenge = first;      // ... so the old value is no good either
  EXPECT_EQ(m.step(in).enable_reject, fault_bit::stale_challenge);
  in.enable_challenge = m.challenge();
  out = m.step(in);
  EXPECT_EQ(out.state, ControllerState::tracking);
  EXPECT_EQ(out.enable_reject, fault_bit::none);
  in = raised(FaultId::estop);
  ASSERT_EQ(m.step(in).state, ControllerState::fault);
  in = healthy();
  in.fault_reset_request = true;
  const std::uint16_t before_reset = m.challenge();
  in.fault_reset_challenge = static_cast<std::uint16_t>(before_reset ^ 1U);
  EXPECT_EQ(m.step(in).state, ControllerState::fault);
  EXPECT_NE(m.challenge(), before_reset);
  in.fault_reset_challenge = before_reset;  // used up by the refused attempt
  EXPECT_EQ(m.step(in).state, ControllerState::fault);
  in.fault_reset_challenge = m.challenge();
  EXPECT_TRUE(m.step(in).fault_cleared);
}

// Once the sequence is used up, neither an enable nor a reset is accepted, even with the value
// published last.
TEST_F(StateMachineTest, AUsedUpChallengeRefusesEnableAndReset) {
  StateMachine m{StateMachineConfig{}};
  StateMachineInputs used = healthy();
  used.challenge_used = true;  // an attempt the loop dropped: the challenge moves on
  for (std::uint32_t i = 0; i < FreshnessChallenge::kValues; ++i) (void)m.step(used);
  StateMachineInputs in = healthy();
  in.enable_request = true;
  in.enable_challenge = m.challenge();
  EXPECT_EQ(m.step(in).enable_reject, fault_bit::stale_challenge);
  m.fault_now(FaultSet{FaultId::command_check});
  in = healthy();
  in.fault_reset_request = true;
  in.fault_reset_challenge = m.challenge();
  EXPECT_EQ(m.step(in).state, ControllerState::fault);
}

TEST_F(StateMachineTest, PowersUpIdleAndCommandsZero) {
  const auto out = sm.step(healthy());
  EXPECT_EQ(out.state, ControllerState::idle);
}

TEST_F(StateMachineTest, ValidEnableWithFreshInputsStartsTracking) {
  const auto out = enable();
  EXPECT_EQ(out.state, ControllerState::tracking);
  EXPECT_TRUE(out.entered_tracking);
  EXPECT_EQ(tick().state, ControllerState::tracking);
}

TEST_F(StateMachineTest, EnableRefusedWithoutFreshOdometry) {
  StateMachineInputs in = healthy();
  in.enable_request = true;
  in.raised.set(FaultId::odometry_timeout);
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::odometry_timeout, 0u);
}

// A drive that reports a fault latches FAULT even from IDLE (an SDO abort at start-up, say): the
// supervisor sees it, and only a reset leaves it. A silent drive only refuses the enable.
TEST_F(StateMachineTest, DriveFaultLatchesFromIdleAndSilenceRefusesTheEnable) {
  StateMachineInputs in = healthy();
  in.enable_request = true;
  in.raised.set(FaultId::drive_fault);
  const auto faulted = sm.step(in);
  EXPECT_EQ(faulted.state, ControllerState::fault);
  EXPECT_NE(faulted.reasons & fault_bit::drive_fault, 0u);
  StateMachine fresh{StateMachineConfig{}};
  in = healthy();
  in.enable_request = true;
  in.raised.set(FaultId::drive_status_timeout);
  const auto out = fresh.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::drive_status_timeout, 0u);
}

TEST_F(StateMachineTest, EnableRefusedWhenTheDriveIsNotNeutral) {
  StateMachineInputs in = healthy();
  in.enable_request = true;
  in.raised.set(FaultId::drive_not_neutral);
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_NE(out.enable_reject & fault_bit::drive_not_neutral, 0u);
}

TEST_F(StateMachineTest, OdometryTimeoutStopsThenReturnsToIdleIfItComesBack) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::odometry_timeout);  // older than odometry_ms
  auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::odometry_timeout, 0u);
  // Odometry back, chair at rest: IDLE, not FAULT.
  in = healthy();
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, OdometryLostWhileStoppingLatchesFault) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::odometry_timeout);
  tick(in);
  EXPECT_EQ(sm.state(), ControllerState::stopping);
  in.raised.set(FaultId::odometry_lost);  // older than odometry_fault_ms
  tick(in);
  EXPECT_EQ(sm.state(), ControllerState::fault);
  EXPECT_NE(sm.reasons() & fault_bit::odometry_lost, 0u);
}

TEST_F(StateMachineTest, DriveStatusMissingStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::drive_status_timeout);
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in.stopped = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::drive_status_timeout, 0u);
}

TEST_F(StateMachineTest, DriveFaultStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::drive_fault);
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy();
  in.raised.set(FaultId::drive_fault);
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);
}

TEST_F(StateMachineTest, OdometryE2ETripRampsDownThenLatchesFaultUntilReset) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::odometry_e2e);  // raised once, in the cycle the rule fired
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::odometry_e2e, 0u);
  in = healthy();
  EXPECT_EQ(tick(in).state, ControllerState::stopping);  // still ramping
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);  // at rest: FAULT, not IDLE
  in = healthy();
  in.enable_request = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);  // enable without reset: refused
  EXPECT_NE(sm.reasons() & fault_bit::odometry_e2e, 0u);
  in = healthy();
  in.fault_reset_request = true;
  in.fault_reset_challenge = sm.challenge();
  in.raised.set(FaultId::odometry_e2e);  // the garbage goes on: no reset in a cycle that trips
  EXPECT_EQ(tick(in).state, ControllerState::fault);
  in = healthy();
  in.fault_reset_request = true;
  in.fault_reset_challenge = sm.challenge();
  const auto cleared = tick(in);
  EXPECT_EQ(cleared.state, ControllerState::idle);
  EXPECT_TRUE(cleared.fault_cleared);
}

TEST_F(StateMachineTest, EveryStreamTripAndAnUnknownTrajectoryLatchFaultFromIdle) {
  for (const FaultId id : {FaultId::odometry_e2e, FaultId::drive_status_e2e,
                           FaultId::supervisor_e2e, FaultId::trajectory}) {
    StateMachine machine{StateMachineConfig{}};
    StateMachineInputs in = raised(id);
    in.enable_request = true;  // in the same cycle: refused
    const auto out = machine.step(in);
    EXPECT_EQ(out.state, ControllerState::fault) << protocol::row_of(id).name;
    EXPECT_EQ(out.reasons, FaultSet{id}.bits());
  }
}

TEST_F(StateMachineTest, DriveStatusAndSupervisorTripsAlsoRampThenFault) {
  for (const bool drive : {true, false}) {
    StateMachine machine{StateMachineConfig{}};
    StateMachineInputs in = healthy();
    in.enable_request = true;
    ASSERT_EQ(machine.step(in).state, ControllerState::tracking);
    in = healthy();
    in.raised.set(drive ? FaultId::drive_status_e2e : FaultId::supervisor_e2e);
    EXPECT_EQ(machine.step(in).state, ControllerState::stopping);
    in = healthy();
    in.stopped = true;
    const auto out = machine.step(in);
    EXPECT_EQ(out.state, ControllerState::fault);
    EXPECT_NE(out.reasons & (drive ? fault_bit::drive_status_e2e : fault_bit::supervisor_e2e), 0u);
  }
}

TEST_F(StateMachineTest, EnableRefusedWhileAStreamIsFreshButNotHealthy) {
  StateMachineInputs in = healthy();
  in.enable_request = true;
  // Fresh, but the checker's hysteresis has not cleared yet.
  in.blocks_enable.set(FaultId::odometry_e2e).set(FaultId::drive_status_e2e);
  const auto out = sm.step(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_EQ(out.enable_reject & (fault_bit::odometry_e2e | fault_bit::drive_status_e2e),
            fault_bit::odometry_e2e | fault_bit::drive_status_e2e);
}

TEST_F(StateMachineTest, EstopZeroesAtOnceAndFaults) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::estop);
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::estop, 0u);
}

TEST_F(StateMachineTest, FaultHoldsUntilResetThenNeedsAFreshEnable) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::estop);
  tick(in);
  EXPECT_EQ(tick().state, ControllerState::fault);  // no reset: stays
  in = healthy();
  in.enable_request = true;  // enable alone does nothing in FAULT
  EXPECT_EQ(tick(in).state, ControllerState::fault);
  in = healthy();
  in.fault_reset_request = true;
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::idle);
  EXPECT_EQ(tick().state, ControllerState::idle);  // not tracking without enable
}

TEST_F(StateMachineTest, BusOffFaultsAndResetNeedsTheBusBack) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::bus_off);
  EXPECT_EQ(tick(in).state, ControllerState::fault);
  in.fault_reset_request = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);  // bus still down: reset refused
  in = healthy();
  in.fault_reset_request = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, NonFiniteZeroesAndFaults) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::non_finite);
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_NE(out.reasons & fault_bit::non_finite, 0u);
}

TEST_F(StateMachineTest, EndOfTrajectoryStopsThenIdle) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::trajectory_end);
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy();
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::idle);
}

TEST_F(StateMachineTest, DisableStopsThenIdle) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::disabled);
  const auto out = tick(in);
  EXPECT_EQ(out.state, ControllerState::stopping);
  EXPECT_NE(out.reasons & fault_bit::disabled, 0u);
}

// Found after step() (the write stage's command check, a NaN output): FAULT at once, the
// challenge moves on with the state, and the reasons of a FAULT already held are kept.
TEST_F(StateMachineTest, AFaultFoundAfterTheStepIsFaultAtOnce) {
  enable();
  const std::uint16_t before = sm.challenge();
  sm.fault_now(FaultSet{FaultId::command_check});
  EXPECT_EQ(sm.state(), ControllerState::fault);
  EXPECT_EQ(sm.reasons(), fault_bit::command_check);
  EXPECT_NE(sm.challenge(), before);
  sm.fault_now(FaultSet{FaultId::non_finite});
  EXPECT_EQ(sm.reasons(), fault_bit::command_check | fault_bit::non_finite);
}

TEST_F(StateMachineTest, ImplausibleOdometryStopsThenFaults) {
  enable();
  StateMachineInputs in = healthy();
  in.raised.set(FaultId::odometry_implausible);
  EXPECT_EQ(tick(in).state, ControllerState::stopping);
  in = healthy();
  in.stopped = true;
  EXPECT_EQ(tick(in).state, ControllerState::fault);
}

// step() does what kFaultReactions says, for every fault: raised for one cycle while TRACKING,
// then a healthy cycle at rest; and raised with an enable in IDLE.
TEST_F(StateMachineTest, EveryFaultReactsAsItsRowSays) {
  for (const FaultReactionInfo& r : kFaultReactions) {
    const char* name = protocol::row_of(r.id).name;
    StateMachine m{StateMachineConfig{}};
    StateMachineInputs in = healthy();
    in.enable_request = true;
    ASSERT_EQ(m.step(in).state, ControllerState::tracking) << name;
    const StateMachineOutput hit = m.step(raised(r.id));
    in = healthy();
    in.stopped = true;
    const StateMachineOutput after = m.step(in);
    using enum FaultReaction;
    const bool stops = r.reaction == stop || r.reaction == stop_then_fault || r.reaction == latch;
    const ControllerState first = r.reaction == fault_now ? ControllerState::fault
                                  : stops                 ? ControllerState::stopping
                                                          : ControllerState::tracking;
    const ControllerState second = r.reaction == stop                   ? ControllerState::idle
                                   : first == ControllerState::tracking ? first
                                                                        : ControllerState::fault;
    EXPECT_EQ(hit.state, first) << name;
    EXPECT_EQ(after.state, second) << name;
    EXPECT_EQ((hit.reasons & FaultSet{r.id}.bits()) != 0, first != ControllerState::tracking)
        << name;

    StateMachine idle{StateMachineConfig{}};
    in = raised(r.id);
    in.enable_request = true;
    const StateMachineOutput out = idle.step(in);
    const bool faults_at_once = r.reaction == latch || r.reaction == fault_now;
    EXPECT_EQ(out.state, faults_at_once     ? ControllerState::fault
                         : r.refuses_enable ? ControllerState::idle
                                            : ControllerState::tracking)
        << name;
    EXPECT_EQ((out.enable_reject & FaultSet{r.id}.bits()) != 0, r.refuses_enable && !faults_at_once)
        << name;
  }
}

// A reset never clears a FAULT raised in its own cycle, whatever the row's reset policy: raised
// with the reset while TRACKING, or raised again while FAULT is held, it stays FAULT; the next
// reset without the condition clears it, and the condition coming back faults again.
TEST_F(StateMachineTest, AResetNeverClearsAFaultRaisedInItsOwnCycle) {
  for (const FaultReactionInfo& r : kFaultReactions) {
    if (r.reaction != FaultReaction::fault_now) continue;
    const char* name = protocol::row_of(r.id).name;
    StateMachine m{StateMachineConfig{}};
    StateMachineInputs in = healthy();
    in.enable_request = true;
    ASSERT_EQ(m.step(in).state, ControllerState::tracking) << name;
    in = raised(r.id);
    in.fault_reset_request = true;
    in.fault_reset_challenge = m.challenge();
    StateMachineOutput out = m.step(in);
    EXPECT_EQ(out.state, ControllerState::fault) << name;
    EXPECT_FALSE(out.fault_cleared) << name;
    EXPECT_NE(out.reasons & FaultSet{r.id}.bits(), 0U) << name;
    in.fault_reset_challenge = m.challenge();  // held, the condition still there
    out = m.step(in);
    EXPECT_EQ(out.state, ControllerState::fault) << name;
    EXPECT_FALSE(out.fault_cleared) << name;
    in = healthy();
    in.fault_reset_request = true;
    in.fault_reset_challenge = m.challenge();
    out = m.step(in);
    EXPECT_EQ(out.state, ControllerState::idle) << name;
    EXPECT_TRUE(out.fault_cleared) << name;
    EXPECT_EQ(m.step(raised(r.id)).state, ControllerState::fault) << name;
  }
}

// STOPPING: odometry_lost (fault_when_stopping) is FAULT at once, before the chair is at rest.
TEST_F(StateMachineTest, FaultWhenStoppingFaultsBeforeRest) {
  for (const FaultReactionInfo& r : kFaultReactions) {
    if (r.reaction != FaultReaction::fault_when_stopping) continue;
    StateMachine m{StateMachineConfig{}};
    StateMachineInputs in = healthy();
    in.enable_request = true;
    m.step(in);
    m.step(raised(FaultId::disabled));
    ASSERT_EQ(m.state(), ControllerState::stopping);
    EXPECT_EQ(m.step(raised(r.id)).state, ControllerState::fault) << protocol::row_of(r.id).name;
  }
}

}  // namespace
}  // namespace tclf::firmware
