#include "tclf/firmware/state_machine.hpp"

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
// Stop reasons that end in FAULT once the chair is at rest: the drive cannot be trusted, the
// controller converged to the reverse-tracking equilibrium and must not report "tracked", or a
// latching reason (a stream's bad-frame rule, an unknown trajectory).
constexpr std::uint32_t kFaultAfterStop = fault_bit::drive_status_timeout | fault_bit::drive_fault |
                                          fault_bit::reverse_tracking |
                                          fault_bit::odometry_implausible | fault_bit::kLatching;

std::uint32_t latching_faults(const StateMachineInputs& in) {
  std::uint32_t bits = fault_bit::none;
  if (in.odometry_e2e_tripped) bits |= fault_bit::odometry_e2e;
  if (in.drive_status_e2e_tripped) bits |= fault_bit::drive_status_e2e;
  if (in.supervisor_e2e_tripped) bits |= fault_bit::supervisor_e2e;
  if (in.trajectory_invalid) bits |= fault_bit::trajectory;
  return bits;
}
}  // namespace

std::uint32_t StateMachine::immediate_faults(const StateMachineInputs& in) const {
  std::uint32_t bits = fault_bit::none;
  if (in.estop_request) bits |= fault_bit::estop;
  if (!in.bus_ok) bits |= fault_bit::bus_off;
  if (in.non_finite) bits |= fault_bit::non_finite;
  if (config_.overruns_to_fault > 0 && in.overruns_in_row >= config_.overruns_to_fault) {
    bits |= fault_bit::overruns;
  }
  return bits;
}

StateMachineOutput StateMachine::step(const StateMachineInputs& in) {
  StateMachineOutput out;
  const ControllerState entry_state = state_;

  const std::uint32_t immediate = immediate_faults(in);
  if (immediate != fault_bit::none) {
    if (state_ != ControllerState::fault) {
      reasons_ = fault_bit::none;
    }
    state_ = ControllerState::fault;
    reasons_ |= immediate;
  }

  const std::uint32_t latching = latching_faults(in);
  switch (state_) {
    case ControllerState::idle: {
      if (latching != fault_bit::none) {
        // Nothing moves in IDLE: FAULT at once, and an enable in the same cycle is refused.
        state_ = ControllerState::fault;
        reasons_ = latching;
        break;
      }
      if (in.enable_request) {
        std::uint32_t reject = fault_bit::none;
        if (!in.odometry_fresh) reject |= fault_bit::odometry_timeout;
        if (in.odometry_fresh && !in.odometry_healthy) reject |= fault_bit::odometry_e2e;
        if (!in.drive_status_fresh) reject |= fault_bit::drive_status_timeout;
        if (in.drive_status_fresh && !in.drive_status_healthy) {
          reject |= fault_bit::drive_status_e2e;
        }
        if (in.drive_fault) reject |= fault_bit::drive_fault;
        if (!in.drive_neutral) reject |= fault_bit::drive_not_neutral;
        if (!challenge_.accepts(in.enable_challenge)) reject |= fault_bit::stale_challenge;
        enable_reject_ = reject;
        if (reject == fault_bit::none) {
          state_ = ControllerState::tracking;
          reasons_ = fault_bit::none;
          reverse_active_ = false;
          out.entered_tracking = true;
        }
      }
      break;
    }
    case ControllerState::tracking: {
      std::uint32_t stop = latching;
      if (in.disable_request) stop |= fault_bit::disabled;
      if (!in.odometry_fresh) stop |= fault_bit::odometry_timeout;
      if (in.odometry_implausible) stop |= fault_bit::odometry_implausible;
      if (!in.drive_status_fresh) stop |= fault_bit::drive_status_timeout;
      if (in.drive_fault) stop |= fault_bit::drive_fault;
      if (in.trajectory_finished) stop |= fault_bit::trajectory_end;
      if (in.reverse_heading) {
        if (!reverse_active_) {
          reverse_active_ = true;
          reverse_since_ns_ = in.now_ns;
        } else if (in.now_ns - reverse_since_ns_ >= config_.reverse_hold_ns) {
          stop |= fault_bit::reverse_tracking;
        }
      } else {
        reverse_active_ = false;
      }
      if (stop != fault_bit::none) {
        state_ = ControllerState::stopping;
        reasons_ = stop;
      }
      break;
    }
    case ControllerState::stopping: {
      // Drive trouble and latching reasons seen while stopping also end in FAULT.
      reasons_ |= latching;
      if (!in.drive_status_fresh) reasons_ |= fault_bit::drive_status_timeout;
      if (in.drive_fault) reasons_ |= fault_bit::drive_fault;
      if (in.odometry_implausible) reasons_ |= fault_bit::odometry_implausible;
      if (in.odometry_lost) {
        state_ = ControllerState::fault;
        reasons_ |= fault_bit::odometry_lost;
      } else if (in.stopped && in.odometry_fresh) {
        state_ = (reasons_ & kFaultAfterStop) != 0 ? ControllerState::fault : ControllerState::idle;
      }
      break;
    }
    case ControllerState::fault: {
      // Only a valid reset leaves FAULT, and only once the bus is back; a fresh enable follows.
      // A stream that trips in the reset's own cycle keeps FAULT.
      reasons_ |= latching;
      if (immediate == fault_bit::none && latching == fault_bit::none && in.fault_reset_request &&
          in.bus_ok && challenge_.accepts(in.fault_reset_challenge)) {
        state_ = ControllerState::idle;
        reasons_ = fault_bit::none;
        out.fault_cleared = true;
      }
      break;
    }
  }

  if (state_ != entry_state || in.enable_request || in.fault_reset_request || in.challenge_used) {
    challenge_.advance();
  }

  out.state = state_;
  out.reasons = reasons_;
  out.enable_reject = enable_reject_;
  out.zero_now = state_ == ControllerState::fault || state_ == ControllerState::idle;
  out.ramp_to_zero = state_ == ControllerState::stopping;
  return out;
}

}  // namespace tclf::firmware
