// Fresh enable and reset: a recorded SupervisorCommand enable / fault_reset
// frame sent again verbatim never re-enables the chair or clears a FAULT, whatever its alive
// counter and however long after; an enable / reset works only with the challenge of the latest
// ControllerStatus. The loop runs on the virtual bus; the supervisor side reads ControllerStatus
// from the bus as tclf-supervisor does.
#include <gtest/gtest.h>

#include <bitset>
#include <memory>

#include "loop_harness.hpp"

namespace tclf::firmware {
namespace {

using testing::LoopHarness;
using testing::state_is;
using Action = protocol::SupervisorAction;

// Power up with healthy drive traffic until an enable would be accepted.
void warm_up(LoopHarness& h) {
  for (int i = 0; i < 30; ++i) h.tick();
}

// Ticks n cycles; false if any of them was in `state`.
bool never_in(LoopHarness& h, ControllerState state, int n) {
  bool never = true;
  for (int i = 0; i < n; ++i) never = never && h.tick().state != state;
  return never;
}

// TRACKING -> disable -> IDLE with the wheels at rest (ready for a new enable).
void disable_and_rest(LoopHarness& h) {
  h.supervisor(Action::disable);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 400));
  for (int i = 0; i < 30; ++i) h.tick();
}

TEST(FreshnessChallenge, NoValueRepeatsWithinOneRunThenTheSequenceIsUsedUp) {
  for (const std::uint16_t seed :
       {std::uint16_t{0}, std::uint16_t{0x1234}, std::uint16_t{0xFFFF}}) {
    FreshnessChallenge challenge(seed);
    auto seen = std::make_unique<std::bitset<FreshnessChallenge::kValues>>();
    for (std::uint32_t k = 0; k < FreshnessChallenge::kValues; ++k) {
      ASSERT_FALSE(seen->test(challenge.value())) << "value " << k << " repeats, seed " << seed;
      seen->set(challenge.value());
      ASSERT_TRUE(challenge.accepts(challenge.value()));
      challenge.advance();
    }
    // All 2^16 values were used once: from now on nothing is accepted (a wrap would repeat).
    EXPECT_TRUE(challenge.used_up());
    EXPECT_FALSE(challenge.accepts(challenge.value()));
  }
  // Neighbouring values do not look like a counter.
  FreshnessChallenge c(0);
  const std::uint16_t first = c.value();
  c.advance();
  EXPECT_NE(static_cast<std::uint16_t>(first + 1U), c.value());
}

TEST(LoopChallenge, EveryStateChangeAndEveryAttemptPublishesANewChallengeAtOnce) {
  LoopHarness h;
  warm_up(h);
  std::uint16_t before = h.last_status().challenge;
  std::uint64_t statuses = h.status_count();
  // A refused attempt (wrong challenge): a new challenge, in a ControllerStatus the same cycle.
  h.supervisor_with_challenge(Action::enable, static_cast<std::uint16_t>(before ^ 0x5A5AU));
  EXPECT_EQ(h.tick().state, ControllerState::idle);
  EXPECT_EQ(h.status_count(), statuses + 1);
  EXPECT_NE(h.last_status().challenge, before);
  // An accepted enable (state change): new again.
  before = h.last_status().challenge;
  statuses = h.status_count();
  h.supervisor(Action::enable);
  EXPECT_EQ(h.tick().state, ControllerState::tracking);
  EXPECT_EQ(h.status_count(), statuses + 1);
  EXPECT_NE(h.last_status().challenge, before);
  EXPECT_EQ(h.last_status().state, protocol::ControllerState::tracking);
  // TRACKING -> STOPPING -> IDLE: each change publishes a new value.
  before = h.last_status().challenge;
  h.supervisor(Action::disable);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 3));
  const std::uint16_t stopping = h.last_status().challenge;
  EXPECT_NE(stopping, before);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 400));
  EXPECT_NE(h.last_status().challenge, stopping);
}

TEST(LoopChallenge, AReplayedEnableNeverReEnablesAfterDisableNorSecondsLater) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  const hal::CanFrame recorded_enable = h.last_supervisor_frame();
  ASSERT_EQ(protocol::decode_supervisor_command(recorded_enable)->msg.action, Action::enable);
  for (int i = 0; i < 100; ++i) h.tick();
  disable_and_rest(h);

  // Right after the disable (its counter was the last one: the replay's is older).
  h.supervisor_frame(recorded_enable);
  EXPECT_TRUE(never_in(h, ControllerState::tracking, 20));
  // 1 s later, and 10 s later (SupervisorCommand has no E2E timeout, so its old counter is out
  // of sequence whatever the gap; the used-up challenge refuses it in any case).
  for (const int wait_cycles : {100, 1000}) {
    for (int i = 0; i < wait_cycles; ++i) h.tick();
    h.supervisor_frame(recorded_enable);
    EXPECT_TRUE(never_in(h, ControllerState::tracking, 20)) << "after " << wait_cycles;
  }
  // The same frame with a counter of its own (re-encoded, as a forger without the challenge
  // would): refused too.
  auto forged = protocol::decode_supervisor_command(recorded_enable)->msg;
  for (std::uint8_t counter = 0; counter < 15; ++counter) {
    h.supervisor_frame(protocol::encode(forged, counter));
    EXPECT_TRUE(never_in(h, ControllerState::tracking, 8)) << "counter " << int{counter};
  }
  // The replays and forgeries with a stale counter were bad frames of the SupervisorCommand
  // stream (4). The supervisor's own next frame is out of sequence after the forged counters (a
  // second sender on the ID): the 5th bad frame of the last 20, so the stream trips
  // (supervisor_e2e). Reset and the handshake again, in sequence now, enable.
  h.supervisor(Action::enable);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::fault), 3));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::supervisor_e2e, 0U);
  h.supervisor(Action::fault_reset);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 3));
  for (int i = 0; i < 10; ++i) h.tick();
  h.supervisor(Action::enable);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::tracking), 3));
  EXPECT_LE(h.drive().max_g, 0.0);
}

TEST(LoopChallenge, AnEnableIsAcceptedOnlyWithTheCurrentChallenge) {
  LoopHarness h;
  warm_up(h);
  const std::uint16_t current = h.last_status().challenge;
  // Stale (any other value): refused, reported as a refused enable.
  h.supervisor_with_challenge(Action::enable, static_cast<std::uint16_t>(current + 1U));
  CycleReport r = h.tick();
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_NE(r.status & status_bit::enable_rejected, 0u);
  for (int i = 0; i < 10; ++i) h.tick();
  // The value that was current before that attempt is used up by it.
  h.supervisor_with_challenge(Action::enable, current);
  EXPECT_TRUE(never_in(h, ControllerState::tracking, 10));
  // The value of the latest ControllerStatus: accepted.
  h.supervisor_with_challenge(Action::enable, h.last_status().challenge);
  r = h.tick();
  EXPECT_EQ(r.state, ControllerState::tracking);
  EXPECT_EQ(r.status & status_bit::enable_rejected, 0u);
}

TEST(LoopChallenge, AResetNeedsTheCurrentChallengeAndAReplayedResetNeverClearsAFault) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.supervisor(Action::estop);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 2));
  for (int i = 0; i < 30; ++i) h.tick();

  // Stale challenge: stays in FAULT.
  h.supervisor_with_challenge(Action::fault_reset,
                              static_cast<std::uint16_t>(h.last_status().challenge ^ 0x0101U));
  EXPECT_TRUE(never_in(h, ControllerState::idle, 10));
  // Current one: IDLE.
  h.supervisor(Action::fault_reset);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 2));
  const hal::CanFrame recorded_reset = h.last_supervisor_frame();
  ASSERT_EQ(protocol::decode_supervisor_command(recorded_reset)->msg.action, Action::fault_reset);

  // FAULT again; the recorded reset, replayed at once and after the E2E timeout, never clears it.
  h.supervisor(Action::estop);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 2));
  h.supervisor_frame(recorded_reset);
  EXPECT_TRUE(never_in(h, ControllerState::idle, 20));
  for (int i = 0; i < 200; ++i) h.tick();
  h.supervisor_frame(recorded_reset);
  EXPECT_TRUE(never_in(h, ControllerState::idle, 20));
  // The handshake clears it; then a fresh enable tracks again.
  h.supervisor(Action::fault_reset);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 2));
  for (int i = 0; i < 30; ++i) h.tick();
  h.supervisor(Action::enable);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::tracking), 3));
}

TEST(LoopChallenge, AnEnableDroppedBeforeTheStateMachineStillUsesUpItsChallenge) {
  // Sent twice with the same alive counter, the second copy is dropped by the E2E check; it
  // must not stay valid for a later replay either.
  LoopHarness h;
  warm_up(h);
  h.supervisor(Action::enable);
  const hal::CanFrame enable = h.last_supervisor_frame();
  h.supervisor_frame(enable);  // same cycle, same counter: repeated
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::tracking), 2));
  disable_and_rest(h);
  h.supervisor_frame(enable);
  EXPECT_TRUE(never_in(h, ControllerState::tracking, 20));
}

}  // namespace
}  // namespace tclf::firmware
