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

namespace {
// Stop reasons that end in FAULT once the chair is at rest: the drive cannot be trusted, or the
// controller converged to the reverse-tracking equilibrium and must not report "tracked".
constexpr std::uint32_t kFaultAfterStop = fault_bit::drive_status_timeout | fault_bit::drive_fault |
                                          fault_bit::reverse_tracking |
                                          fault_bit::odometry_implausible;
}  // namespace

bool StateMachine::odometry_fresh(const StateMachineInputs& in) const {
  return in.odometry_ever_valid &&
         in.now_ns - in.last_valid_odometry_ns <= config_.odometry_timeout_ns;
}

bool StateMachine::odometry_lost(const StateMachineInputs& in) const {
  return !in.odometry_ever_valid ||
         in.now_ns - in.last_valid_odometry_ns > config_.odometry_fault_ns;
}

bool StateMachine::drive_fresh(const StateMachineInputs& in) const {
  return in.drive_status_ever_valid &&
         in.now_ns - in.last_drive_status_ns <= config_.drive_status_timeout_ns;
}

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

  const std::uint32_t immediate = immediate_faults(in);
  if (immediate != fault_bit::none) {
    if (state_ != ControllerState::fault) {
      reasons_ = fault_bit::none;
    }
    state_ = ControllerState::fault;
    reasons_ |= immediate;
  }

  switch (state_) {
    case ControllerState::idle: {
      if (in.enable_request) {
        std::uint32_t reject = fault_bit::none;
        if (!odometry_fresh(in)) reject |= fault_bit::odometry_timeout;
        if (in.odometry_e2e_bad) reject |= fault_bit::odometry_e2e;
        if (!drive_fresh(in)) reject |= fault_bit::drive_status_timeout;
        if (in.drive_fault) reject |= fault_bit::drive_fault;
        if (!in.drive_neutral) reject |= fault_bit::drive_not_neutral;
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
      std::uint32_t stop = fault_bit::none;
      if (in.disable_request) stop |= fault_bit::disabled;
      if (!odometry_fresh(in)) stop |= fault_bit::odometry_timeout;
      if (in.odometry_e2e_bad) stop |= fault_bit::odometry_e2e;
      if (in.odometry_implausible) stop |= fault_bit::odometry_implausible;
      if (!drive_fresh(in)) stop |= fault_bit::drive_status_timeout;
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
      // Drive trouble seen while stopping also ends in FAULT.
      if (!drive_fresh(in)) reasons_ |= fault_bit::drive_status_timeout;
      if (in.drive_fault) reasons_ |= fault_bit::drive_fault;
      if (in.odometry_implausible) reasons_ |= fault_bit::odometry_implausible;
      if (odometry_lost(in)) {
        state_ = ControllerState::fault;
        reasons_ |= fault_bit::odometry_lost;
      } else if (in.stopped && odometry_fresh(in)) {
        state_ = (reasons_ & kFaultAfterStop) != 0 ? ControllerState::fault : ControllerState::idle;
      }
      break;
    }
    case ControllerState::fault: {
      // Only a valid reset leaves FAULT, and only once the bus is back; a fresh enable follows.
      if (immediate == fault_bit::none && in.fault_reset_request && in.bus_ok) {
        state_ = ControllerState::idle;
        reasons_ = fault_bit::none;
      }
      break;
    }
  }

  out.state = state_;
  out.reasons = reasons_;
  out.enable_reject = enable_reject_;
  out.zero_now = state_ == ControllerState::fault || state_ == ControllerState::idle;
  out.ramp_to_zero = state_ == ControllerState::stopping;
  return out;
}

}  // namespace tclf::firmware
