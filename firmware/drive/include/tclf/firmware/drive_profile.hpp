#pragma once
// The drive-profile seam: a profile owns everything between the CAN bus and the loop's typed
// drive inputs and outputs (the ros2_control hardware-interface idea). The loop's read stage hands
// it every received frame and takes a DriveInputs snapshot once per cycle; its write stage hands
// it one DriveSetpoint per cycle and sends the frames the profile produces. The state machine,
// the controller and the limiter never see a profile's frames.
//
// Every profile (tclf, cia402, odrive) is a class that models the DriveProfile concept below,
// chosen at start-up into a std::variant (no heap, no RTTI). Conventions for all of them:
// - wheel quantities are at the wheel, in the chair's frame: sign and gear ratio are the
//   profile's business ([drive] left_sign, right_sign, gear_ratio);
// - wheel angles are absolute and unwrapped by the profile (a wrapping encoder counter is
//   unwrapped where it is decoded), so odometry takes differences of doubles;
// - a profile reports ready only while every drive follows the setpoints; a drive that leaves
//   that state by itself while enabled is a fault (DriveFault::left_operation).
#include <array>
#include <concepts>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <span>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/hal/can_bus.hpp"

namespace tclf::firmware::drive {

inline constexpr std::size_t kLeft = 0;
inline constexpr std::size_t kRight = 1;
inline constexpr std::size_t kWheelCount = 2;

// One position sample of both wheels.
struct WheelAngles {
  std::array<double, kWheelCount> position_rad{};  // absolute, unwrapped
  hal::TimeNs stamp_ns = 0;                        // receive time of the (last) frame
  // Receive time of the sample's first frame, when its wheels came in separate frames (ODrive:
  // one estimate per axis); 0: the same as stamp_ns.
  hal::TimeNs first_stamp_ns = 0;
};

// Freshness and integrity of one received stream (the semantics of
// protocol::StreamHealthSnapshot: fresh = a good frame within the stream's timeout; healthy =
// not tripping; tripped = the stream's bad-frame rule latched).
struct StreamState {
  bool fresh = false;
  bool healthy = true;
  bool tripped = false;
  hal::TimeNs age_ns = 0;  // since the last good frame (or since start-up)
};

// Why a profile reports fault, for the log and ControllerStatus (DriveFault is a fault code, not
// a bit set: the first cause wins and stays until reset).
enum class DriveFault : std::uint8_t {
  none,
  drive_reported,     // tclf DriveStatus fault, CiA 402 statusword fault bit, ODrive axis error
  emergency,          // CiA 301 EMCY received (code in fault_code)
  heartbeat_timeout,  // CiA 402 / ODrive heartbeat consumer expired
  boot_timeout,       // a node never booted or answered
  rebooted,           // a node sent boot-up again while running (power cycle)
  sdo_abort,          // an SDO of the configuration was refused (abort code in fault_code)
  sdo_timeout,        // an SDO got no answer within its retries
  state_timeout,      // a power-state transition did not finish within its timeout
  left_operation,     // the drive left operation enabled / closed loop by itself
  watchdog,           // the drive's own command watchdog expired (ODrive)
};
const char* to_string(DriveFault fault);

// What the read stage takes from the drives once per cycle.
struct DriveInputs {
  // Position samples received since the last poll, oldest first (a slow loop cycle may see two).
  static constexpr std::size_t kMaxSamples = 4;
  std::array<WheelAngles, kMaxSamples> samples{};
  std::size_t sample_count = 0;
  StreamState position;  // the stream that carries the wheel positions
  StreamState status;    // the stream that carries the drives' state (or their heartbeat)
  bool ready = false;    // every node follows velocity setpoints now (enabled, closed loop)
  bool moving = false;   // a node reports the wheels turning
  DriveFault fault = DriveFault::none;  // any node in fault: the loop latches FAULT
  std::uint32_t fault_code = 0;         // EMCY error code, SDO abort code, ODrive axis error
  std::uint8_t fault_node = 0;          // node ID of the first fault (0 for tclf)
};

// What the write stage gives the drives once per cycle.
struct DriveSetpoint {
  std::array<double, kWheelCount> wheel_radps{};  // at the wheel; 0 unless enable
  // TRACKING and STOPPING: power the drives and follow wheel_radps (drive_lifecycle: activate
  // once inactive; without enable: deactivate). A profile whose drives need a sequence first
  // (CiA 402 controlword walk, ODrive closed loop) reports ready once active; until then the
  // loop holds the trajectory clock at 0 and commands 0.
  bool enable = false;
  bool quick_stop = false;   // FAULT: error, the drive's own quick stop (ODrive: IDLE)
  bool estop = false;        // the FAULT is an e-stop: also the drive's e-stop (ODrive Estop)
  bool fault_reset = false;  // a fault reset was accepted this cycle: on_fault_reset
};

// Where a profile is in its lifecycle (ros2_control's hardware-interface lifecycle, whose
// primary states are unconfigured, inactive, active and finalized, and whose transition states
// are configuring, activating, deactivating and error processing). A transition state here lasts
// as many cycles as the drives take, each cycle a bounded, non-blocking step of write_cycle():
//   unconfigured  constructed; nothing sent
//   configuring   bringing the drives up: boot-up, SDO / parameter configuration, NMT start
//   inactive      configured, not following setpoints (drives powered down or idle)
//   activating    enable sequence: CiA 402 controlword walk, ODrive closed loop
//   active        every drive follows the setpoints (DriveInputs::ready)
//   deactivating  disabling: the drives were asked to power down and some still report enabled
//   error         a fault the profile latched, or the loop's quick stop / e-stop
// The loop drives it through drive_lifecycle() below, from the cycle's DriveSetpoint.
enum class LifecycleState : std::uint8_t {
  unconfigured,
  configuring,
  inactive,
  activating,
  active,
  deactivating,
  error,
};
inline constexpr std::size_t kLifecycleStateCount = 7;
const char* to_string(LifecycleState state);

// The transitions a profile's state() may take from one observation to the next (the edges of
// the lifecycle above; a transition the drives finish within one write_cycle() may skip its
// transition state, e.g. ODrive's deactivating: Set_Axis_State IDLE is obeyed at once).
[[nodiscard]] bool lifecycle_edge_allowed(LifecycleState from, LifecycleState to);

// Received-frame counts of a profile, cumulative and saturating only by width (for LoopStats and
// ControllerStatus.e2e_error_count). Profiles without E2E leave those counts at 0.
struct RxCounters {
  std::uint64_t frames = 0;          // frames the profile took
  std::uint64_t decode_errors = 0;   // malformed: wrong DLC, CRC, range, unknown SDO reply...
  std::uint64_t wrong_crc = 0;       // (of decode_errors)
  std::uint64_t repeated = 0;        // E2E: alive counter repeated
  std::uint64_t wrong_sequence = 0;  // E2E: counter jumped too far
  std::uint64_t lost = 0;            // E2E: some frames lost in between (still usable)
};
inline constexpr RxCounters kNoRxCounters{};  // what a profile without E2E reports

// Where a profile's frames go (the loop's bus; tests use a recorder).
class FrameSink {
 public:
  // True when the bus took the frame.
  virtual bool send(const hal::CanFrame& frame) = 0;
  // The same, told apart: done (taken), would_block (not taken now, or held by the bus to retry:
  // it may still reach the wire) or error (refused outright, e.g. the interface is down).
  virtual hal::IoStatus try_send(const hal::CanFrame& frame) {
    return send(frame) ? hal::IoStatus::done : hal::IoStatus::error;
  }
  // The clock read now, before a frame whose answers are told apart by their receive stamps
  // (CiA 301 SYNC): the cycle's start can be long before the send. A sink without a clock gives
  // cycle_ns.
  virtual hal::TimeNs send_time_ns(hal::TimeNs cycle_ns) const { return cycle_ns; }

 protected:
  ~FrameSink() = default;
};

// Sends the E2E frame encode(counter value) and uses that value up unless the bus refused the
// frame: a frame refused while the interface is down never reaches the wire, so the next one
// carries the same value, and across a link loss every stream goes on +1 from its last frame the
// bus took (never a counter repeated with new content, never a jump the loss alone caused).
// A frame held for a retry (would_block) may still go out: its value stays used.
template <class Counter, class Encode>
bool send_with_alive_counter(FrameSink& out, Counter& counter, Encode&& encode) {
  const hal::IoStatus status = out.try_send(encode(counter.peek()));
  if (status != hal::IoStatus::error) (void)counter.next();
  return status == hal::IoStatus::done;
}

// How a profile judges one of its streams (DriveInputs::position, ::status).
struct StreamHealthRules {
  hal::TimeNs timeout_ns = 0;      // fresh: a good frame within this
  std::uint8_t bad_in_row = 0;     // this many bad frames in a row trip it (0: never)
  std::uint8_t window_frames = 0;  // ... or window_bad of the last window_frames (0: no window)
  std::uint8_t window_bad = 0;
  bool e2e = false;  // CRC and alive counter checked (the tclf E2E profile)
};
struct DriveStreamHealth {
  StreamHealthRules position;
  StreamHealthRules status;
};

// The E2E receive rules of [safety] for a stream with this timeout (the native drive streams and
// SupervisorCommand).
[[nodiscard]] StreamHealthRules e2e_stream_rules(const SafetyConfig& safety,
                                                 hal::TimeNs timeout_ns);

// The seam: what the loop calls on a profile, through std::visit. A profile owns its
// parameters and their rules: P::validate refuses a config whose [drive] the profile cannot run
// (part of validate(), validated_config.hpp; the profile's rules only, the schema's ranges and
// the other sections are validate_config's), P::Params holds what it reads from the config,
// P::params_from takes them once at start-up (make_drive_profile) from a config that passed
// P::validate, and the profile is made from them alone.
template <class P>
concept DriveProfile = std::constructible_from<P, const typename P::Params&> &&
    requires(const FirmwareConfig& config) {
  { P::validate(config) } -> std::same_as<std::expected<void, tclf::Error>>;
  { P::params_from(config) } -> std::same_as<typename P::Params>;
} && requires(P& p, const P& cp, const hal::CanFrame& frame, hal::TimeNs now_ns,
              const std::array<double, kWheelCount>& radps, FrameSink& out,
              std::span<std::uint32_t> ids, std::FILE* file, bool estop) {
  // Lifecycle: the state, and the transitions drive_lifecycle() requests. A transition only
  // records the request and its time; its frames go out with the following write_cycle() calls
  // (bounded work each, no allocation), so the order of frames on the bus is write_cycle()'s.
  { cp.state() } -> std::same_as<LifecycleState>;
  // unconfigured -> configuring: start bringing the drives up (CiA 402 boot-up, NMT reset
  // communication, the SDO configuration; ODrive: wait for the heartbeats, Get_Version).
  { p.on_configure(now_ns) } -> std::same_as<void>;
  // inactive -> activating: the enable sequence (CiA 402 controlword 0x06/0x07/0x0F walk; ODrive
  // Clear_Errors, Set_Controller_Mode, Set_Limits, read-back, CLOSED_LOOP_CONTROL).
  { p.on_activate(now_ns) } -> std::same_as<void>;
  // activating / active / error -> deactivating: power down (CiA 402 shutdown 0x06, ODrive
  // IDLE), target velocity 0. From error: the loop's quick stop is released.
  { p.on_deactivate(now_ns) } -> std::same_as<void>;
  // any configured state -> error: the loop's quick stop (CiA 402 controlword 0x02, ODrive IDLE),
  // with estop also the drive's own e-stop (ODrive Estop, once per e-stop). Asked every cycle
  // the loop is in FAULT (idempotent).
  { p.on_error(now_ns, estop) } -> std::same_as<void>;
  // A fault reset the loop accepted: clear the latched fault; drives that were lost are
  // configured again (error -> configuring), the others reset their fault (CiA 402 0x80,
  // ODrive Clear_Errors).
  { p.on_fault_reset(now_ns) } -> std::same_as<void>;
  // Read: a frame from the bus. False if it is not one of the profile's frames.
  { p.on_frame(frame, now_ns) } -> std::same_as<bool>;
  // Read: the snapshot for this cycle; clears the samples taken.
  { p.poll(now_ns) } -> std::same_as<DriveInputs>;
  // Write: the wheel speeds a drive applies for radps, after encoding them in the drive's
  // units and decoding that again (the write stage checks G on these).
  { cp.as_applied(radps) } -> std::same_as<std::array<double, kWheelCount>>;
  // Write: this cycle's frames for the lifecycle state (setpoints, and any NMT/SDO/SYNC/
  // controlword traffic due); radps is followed only while active.
  { p.write_cycle(radps, now_ns, out) } -> std::same_as<void>;
  // The IDs the profile receives, for the bus filter; how many it wrote into ids.
  { cp.receive_ids(ids) } -> std::same_as<std::size_t>;
  // Received-frame counts (all 0 for a profile without E2E).
  { cp.rx_counters() } -> std::same_as<const RxCounters&>;
  // What the log should tell that is no fault, one line each (start-up and exit only).
  { cp.print_notes(file) } -> std::same_as<void>;
  // The period at which the drives sample the wheel angles [ns] (the odometry's jitter
  // allowance and shortest speed interval).
  { cp.position_sample_period_ns() } -> std::same_as<hal::TimeNs>;
  // The finest wheel-angle step of the position stream [rad] (the odometry's slack).
  { cp.position_resolution_rad() } -> std::same_as<double>;
  // The rules behind DriveInputs::position and ::status.
  { cp.stream_health() } -> std::same_as<const DriveStreamHealth&>;
};

// The read stage, before the cycle's first frame: a profile not configured yet starts its
// configuration (its boot and configuration timeouts run from here). The one place that asks
// for on_configure.
template <class P>
void configure_if_unconfigured(P& profile, hal::TimeNs now_ns) {
  if (profile.state() == LifecycleState::unconfigured) profile.on_configure(now_ns);
}

// The write stage, before write_cycle(): the lifecycle transitions this cycle's setpoint asks
// for. The setpoint is a level, not an edge: quick_stop / estop hold the profile in error, enable
// asks for active and activates once the profile is inactive (configured), no enable asks for
// inactive. Each transition is asked only from the state it leaves, so no state is skipped; a
// profile not configured yet (configure_if_unconfigured) takes none.
template <class P>
void drive_lifecycle(P& profile, const DriveSetpoint& setpoint, hal::TimeNs now_ns) {
  if (profile.state() == LifecycleState::unconfigured) return;
  if (setpoint.fault_reset) profile.on_fault_reset(now_ns);
  if (setpoint.quick_stop || setpoint.estop) {
    profile.on_error(now_ns, setpoint.estop);
    return;
  }
  LifecycleState state = profile.state();
  if (setpoint.enable) {
    if (state == LifecycleState::error) {
      profile.on_deactivate(now_ns);  // the quick stop released: through inactive again
      state = profile.state();
    }
    if (state == LifecycleState::inactive) profile.on_activate(now_ns);
  } else if (state == LifecycleState::activating || state == LifecycleState::active ||
             state == LifecycleState::error) {
    profile.on_deactivate(now_ns);
  }
}

}  // namespace tclf::firmware::drive
