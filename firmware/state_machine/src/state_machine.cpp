#include "tclf/firmware/state_machine.hpp"

#include "tclf/firmware/fault_reactions.hpp"

namespace tclf::firmware {

const char* to_string(ControllerState state) {
  switch (state) {
    case ControllerState::idle:
      return "IDLE";
    case ControllerState::tracking:
      return "TRACKING";
    case ControllerState::stopping:
      return "STOPPING";
    case ControllerState::fault:
      return "FAULT";
  }
  return "UNKNOWN";
}

std::uint16_t FreshnessChallenge::value() const {
  // A bijection of 16-bit values (xor-shift and multiply by an odd constant are each invertible
  // mod 2^16), so consecutive challenges do not look like a counter.
  auto x = static_cast<std::uint16_t>(seed_ + index_);
  x = static_cast<std::uint16_t>(x ^ (x >> 8U));
  x = static_cast<std::uint16_t>(x * 0x6F4BU);
  x = static_cast<std::uint16_t>(x ^ (x >> 7U));
  x = static_cast<std::uint16_t>(x * 0x9E35U);
  return static_cast<std::uint16_t>(x ^ (x >> 9U));
}

namespace {
// What each fault does, from kFaultReactions (tclf/firmware/fault_reactions.hpp).
// FAULT at once from any state.
constexpr FaultSet kFaultNow = faults_with({FaultReaction::fault_now});
// Latch: FAULT at once from IDLE, and kept in FAULT.
constexpr FaultSet kLatch = faults_with({FaultReaction::latch});
// TRACKING -> STOPPING.
constexpr FaultSet kStop =
    faults_with({FaultReaction::stop, FaultReaction::stop_then_fault, FaultReaction::latch});
// Seen while STOPPING, and the chair at rest then goes to FAULT, not IDLE: the drive cannot be
// trusted, the controller converged to the reverse-tracking equilibrium and must not report
// "tracked", or a latching reason.
constexpr FaultSet kFaultAfterStop =
    faults_with({FaultReaction::stop_then_fault, FaultReaction::latch});
// STOPPING -> FAULT at once.
constexpr FaultSet kFaultWhenStopping = faults_with({FaultReaction::fault_when_stopping});
// What refuses an enable, and what keeps FAULT through a reset while its cause holds.
constexpr FaultSet kRefusesEnable = faults_refusing_enable();
constexpr FaultSet kBlocksReset = faults_with(ResetPolicy::fault_reset_when_gone);
}  // namespace

StateMachineOutput StateMachine::step(const StateMachineInputs& in) {
  StateMachineOutput out;
  const ControllerState entry_state = state_;

  FaultSet present = in.raised;
  if (in.enable_request && !fresh(in.enable_request, in.enable_challenge)) {
    present.set(FaultId::stale_challenge);
  }
  // A reset clears only what was latched before this cycle: never a FAULT entered in this cycle
  // nor a FAULT-at-once fault raised in it (its condition holds: it stays, and latches again).
  const bool reset = entry_state == ControllerState::fault &&
                     fresh(in.fault_reset_request, in.fault_reset_challenge) &&
                     (present & (kBlocksReset | kFaultNow)).none();
  const FaultSet immediate = present & kFaultNow;
  if (immediate.any()) {
    if (state_ != ControllerState::fault) {
      reasons_ = FaultSet{};
    }
    state_ = ControllerState::fault;
    reasons_ |= immediate;
  }

  switch (state_) {
    case ControllerState::idle:
      step_idle(in, present, out);
      break;
    case ControllerState::tracking:
      step_tracking(present);
      break;
    case ControllerState::stopping:
      step_stopping(in, present);
      break;
    case ControllerState::fault:
      step_fault(present, reset, out);
      break;
  }

  if (state_ != entry_state || in.enable_request || in.fault_reset_request || in.challenge_used) {
    challenge_.advance();
  }

  out.state = state_;
  out.reasons = reasons_.bits();
  out.enable_reject = enable_reject_.bits();
  return out;
}

// Nothing moves in IDLE: a latching fault is FAULT at once, and an enable in the same cycle is
// refused. An enable starts TRACKING unless a fault that refuses enables holds: the streams
// fresh and healthy, the drive without fault and at rest, the request carrying the challenge.
void StateMachine::step_idle(const StateMachineInputs& in, FaultSet present,
                             StateMachineOutput& out) {
  const FaultSet latching = present & kLatch;
  if (latching.any()) {
    state_ = ControllerState::fault;
    reasons_ = latching;
    return;
  }
  if (!in.enable_request) {
    return;
  }
  enable_reject_ = (present | in.blocks_enable) & kRefusesEnable;
  if (enable_reject_.none()) {
    state_ = ControllerState::tracking;
    reasons_ = FaultSet{};
    out.entered_tracking = true;
  }
}

void StateMachine::step_tracking(FaultSet present) {
  const FaultSet stop = present & kStop;
  if (stop.any()) {
    state_ = ControllerState::stopping;
    reasons_ = stop;
  }
}

void StateMachine::step_stopping(const StateMachineInputs& in, FaultSet present) {
  // Drive trouble and latching reasons seen while stopping also end in FAULT.
  reasons_ |= present & kFaultAfterStop;
  const FaultSet now = present & kFaultWhenStopping;
  if (now.any()) {
    state_ = ControllerState::fault;
    reasons_ |= now;
  } else if (in.stopped && !present.test(FaultId::odometry_timeout)) {
    state_ = (reasons_ & kFaultAfterStop).any() ? ControllerState::fault : ControllerState::idle;
  }
}

// Only a valid reset leaves FAULT (step: the current challenge, and none of the causes that must
// be gone, e.g. the bus is back, nor a FAULT raised in the reset's own cycle); a fresh enable
// follows. A latched cause that still holds after the reset latches FAULT again from IDLE.
void StateMachine::step_fault(FaultSet present, bool reset, StateMachineOutput& out) {
  reasons_ |= present & kLatch;
  if (reset) {
    state_ = ControllerState::idle;
    reasons_ = FaultSet{};
    out.fault_cleared = true;
  }
}

}  // namespace tclf::firmware
