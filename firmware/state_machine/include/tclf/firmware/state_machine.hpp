#pragma once
// Controller state machine: IDLE -> TRACKING -> STOPPING -> IDLE, plus a latched FAULT.
// Pure logic: the loop gathers the facts of one cycle into StateMachineInputs, step() decides.
// No I/O, no clock, no allocation.
#include <cstdint>

namespace tclf::firmware {

using TimeNs = std::int64_t;

enum class ControllerState : std::uint8_t { idle = 0, tracking = 1, stopping = 2, fault = 3 };

const char* to_string(ControllerState state);

// Why the controller stopped or faulted. Bits, so status/telemetry can carry several at once.
namespace fault_bit {
inline constexpr std::uint32_t none = 0;
inline constexpr std::uint32_t odometry_timeout = 1u << 0;      // no valid odometry for odometry_ms
inline constexpr std::uint32_t odometry_lost = 1u << 1;         // ... for odometry_fault_ms
inline constexpr std::uint32_t odometry_e2e = 1u << 2;          // N bad/repeated counters in a row
inline constexpr std::uint32_t odometry_implausible = 1u << 3;  // tick jump beyond physics
inline constexpr std::uint32_t drive_status_timeout = 1u << 4;
inline constexpr std::uint32_t drive_fault = 1u << 5;  // the drive reports a fault
inline constexpr std::uint32_t estop = 1u << 6;
inline constexpr std::uint32_t bus_off = 1u << 7;             // bus-off, interface down or gone
inline constexpr std::uint32_t non_finite = 1u << 8;          // NaN/Inf in state or output
inline constexpr std::uint32_t overruns = 1u << 9;            // overruns_to_fault in a row
inline constexpr std::uint32_t reverse_tracking = 1u << 10;   // |e3| near π held (NOTES.md)
inline constexpr std::uint32_t trajectory_end = 1u << 11;     // not a fault: normal end
inline constexpr std::uint32_t disabled = 1u << 12;           // not a fault: supervisor disable
inline constexpr std::uint32_t command_check = 1u << 13;      // decoded command not in U
inline constexpr std::uint32_t drive_not_neutral = 1u << 14;  // enable refused: drive not at zero
}  // namespace fault_bit

// Status flags: reported, never a reason to stop by themselves.
namespace status_bit {
inline constexpr std::uint32_t outside_certified_region = 1u << 0;  // ‖e‖ > max or V > α_max
inline constexpr std::uint32_t enable_rejected = 1u << 1;  // last enable refused (see reject bits)
inline constexpr std::uint32_t command_shrunk = 1u << 2;   // quantisation pushed u outside U
}  // namespace status_bit

struct StateMachineConfig {
  TimeNs odometry_timeout_ns = 30'000'000;
  TimeNs odometry_fault_ns = 200'000'000;
  TimeNs drive_status_timeout_ns = 200'000'000;
  TimeNs reverse_hold_ns = 1'000'000'000;
  std::uint32_t overruns_to_fault = 20;
};

// The facts of one cycle. Times are on the loop's monotonic clock. A "valid" frame is one that
// decoded and passed its E2E check.
struct StateMachineInputs {
  TimeNs now_ns = 0;
  // Supervisor requests received valid this cycle.
  bool enable_request = false;
  bool disable_request = false;
  bool estop_request = false;
  bool fault_reset_request = false;
  // Odometry.
  bool odometry_ever_valid = false;
  TimeNs last_valid_odometry_ns = 0;
  bool odometry_e2e_bad = false;      // E2E checker reports N bad in a row
  bool odometry_implausible = false;  // the odometry rejected a tick jump this cycle
  // Drive.
  bool drive_status_ever_valid = false;
  TimeNs last_drive_status_ns = 0;
  bool drive_fault = false;
  bool drive_neutral = false;  // the drive reports a zero/neutral setpoint (no motion on enable)
  // Bus.
  bool bus_ok = true;  // not bus-off, not down
  // Loop and controller.
  bool non_finite = false;
  bool trajectory_finished = false;
  std::uint32_t overruns_in_row = 0;
  bool reverse_heading = false;  // |e3| (wrapped) > reverse_heading_rad this cycle
  bool stopped = false;          // command is zero and the chair is at rest
};

struct StateMachineOutput {
  ControllerState state = ControllerState::idle;
  bool entered_tracking = false;  // start the trajectory clock and reset odometry this cycle
  bool zero_now = false;          // command zero at once (no ramp): e-stop, NaN, FAULT
  bool ramp_to_zero = false;      // STOPPING: ramp the command to zero within the limits
  std::uint32_t reasons = fault_bit::none;        // why we are stopping / faulted (latched)
  std::uint32_t enable_reject = fault_bit::none;  // what blocked the last enable (0 = accepted)
};

class StateMachine {
 public:
  explicit StateMachine(const StateMachineConfig& config) : config_(config) {}

  StateMachineOutput step(const StateMachineInputs& in);

  // A fault found after step() in the same cycle (e.g. a NaN controller output): FAULT at once.
  void latch_fault(std::uint32_t bits) {
    if (state_ != ControllerState::fault) reasons_ = fault_bit::none;
    state_ = ControllerState::fault;
    reasons_ |= bits;
  }

  [[nodiscard]] ControllerState state() const { return state_; }
  [[nodiscard]] std::uint32_t reasons() const { return reasons_; }

 private:
  [[nodiscard]] bool odometry_fresh(const StateMachineInputs& in) const;
  [[nodiscard]] bool odometry_lost(const StateMachineInputs& in) const;
  [[nodiscard]] bool drive_fresh(const StateMachineInputs& in) const;
  [[nodiscard]] std::uint32_t immediate_faults(const StateMachineInputs& in) const;

  StateMachineConfig config_;
  ControllerState state_ = ControllerState::idle;
  std::uint32_t reasons_ = fault_bit::none;
  std::uint32_t enable_reject_ = fault_bit::none;
  bool reverse_active_ = false;
  TimeNs reverse_since_ns_ = 0;
};

}  // namespace tclf::firmware
