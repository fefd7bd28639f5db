#pragma once
// The ODrive CANSimple drive profile (ODrive v3.x on firmware 0.5, ODrive Pro/S1 on 0.6): one
// ODrive axis per wheel, each its own CANSimple node. The firmware is the CAN host. Its lifecycle
// (drive_profile.hpp):
// - configure: wait for both axes' heartbeats (drive.boot_timeout_ms); on 0.6 Get_Version of
//   each axis, logged; an axis whose firmware or hardware is not the one [drive]
//   odrive_endpoints_*_version names is a fault (the endpoint IDs would name other values);
// - activate: Clear_Errors, Set_Controller_Mode (VELOCITY_CONTROL, passthrough or vel-ramp),
//   Set_Limits (vel_limit from [limits] wheel_speed_radps, the configured current); on 0.6 the
//   next cycle reads back enable_watchdog, watchdog_timeout, enable_vel_limit and vel_limit
//   (RxSdo / TxSdo) and refuses an axis whose watchdog is off or outside the timeout derived from
//   the loop period, or that did not take the limit; then Set_Axis_State CLOSED_LOOP_CONTROL and
//   wait for both heartbeats to report it (drive.enable_operation_timeout_ms): active;
// - run: Set_Input_Vel [motor turn/s] to both axes every cycle (0 when not running), which also
//   feeds each axis's watchdog; wheel angles from the axes' cyclic Get_Encoder_Estimates;
// - deactivate: Set_Axis_State IDLE, obeyed at once (no deactivating state);
// - error: the loop's quick stop is IDLE, its e-stop also Estop (once per e-stop); fault reset:
//   Clear_Errors to both axes. Faults latched: heartbeat consumer per axis, axis error, the axis
//   state leaving CLOSED_LOOP_CONTROL, no heartbeat at all after start-up. One exception: a
//   watchdog expiry an axis reports in IDLE before this profile first put it in closed loop (it was
//   powered before the controller, or the controller restarted) is cleared once with Clear_Errors
//   and logged (notes()), not latched.
// The codec and the numbers derived from the config are in odrive_cansimple.hpp. No heap;
// on_frame/poll/write do constant work and no formatting (print_notes is for start-up and exit).
#include <array>
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <span>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/drive/odrive_cansimple.hpp"
#include "tclf/firmware/drive_profile.hpp"
#include "tclf/hal/can_bus.hpp"

namespace tclf::firmware::drive {

// What the profile saw that the log should tell, kept as values and static sentences (the loop
// prints them at exit through print_notes, never in the cycle).
struct OdriveNotes {
  // Watchdog expiries in IDLE before the first enable, cleared instead of latched.
  std::uint32_t startup_watchdog_clears = 0;
  std::uint8_t startup_watchdog_node = 0;  // the last axis it happened to
  const char* startup_watchdog_reason = nullptr;
  // Get_Version replies (0.6).
  std::array<bool, kWheelCount> version_seen{};
  std::array<odrive::Version, kWheelCount> version{};
  // Why the profile refused an axis (the last refusal), with what it read.
  const char* refusal = nullptr;
  std::uint8_t refusal_node = 0;
  std::uint16_t refusal_endpoint = 0;
  std::uint32_t refusal_value_bits = 0;
};

// What the ODrive profile reads from the config, taken once at start-up (params_from).
struct OdriveParams {
  // [drive] odrive_firmware: the CANSimple layouts and whether endpoints can be read (0.6).
  OdriveFirmware firmware = OdriveFirmware::v0_6;
  OdriveInputMode input_mode = OdriveInputMode::passthrough;  // [drive] odrive_input_mode
  std::array<std::int32_t, kWheelCount> node_ids{};           // [drive] left_node_id, right_node_id
  std::array<std::int32_t, kWheelCount> signs{};              // [drive] left_sign, right_sign
  double gear_ratio = 1.0;                                    // [drive] motor turns per wheel turn
  // [drive] odrive_endpoint_*: the endpoint IDs read back (0.6), in odrive::Check order.
  std::array<std::int32_t, odrive::kCheckCount> endpoint_ids{};
  // [drive] odrive_endpoints_fw_version / _hw_version as Get_Version reports them (0.6).
  std::array<std::uint8_t, 3> endpoints_fw{};
  std::array<std::uint8_t, 3> endpoints_hw{};
  std::int32_t heartbeat_timeout_ms = 0;         // [drive]: per axis
  std::int32_t enable_operation_timeout_ms = 0;  // [drive]: enable sequence to closed loop
  std::int32_t boot_timeout_ms = 0;              // [drive]: first heartbeat of both axes
  float current_limit_a = 0.0F;                  // Set_Limits (odrive::current_limit_a)
  // The 0.6 enable check (odrive::check_limits); its vel_limit is also Set_Limits' velocity.
  odrive::CheckLimits check_limits;
  std::int32_t encoder_rate_ms = 0;  // odrive::encoder_rate_ms of [loop] and [timeouts]
  DriveStreamHealth streams;         // encoder estimates within timeouts.odometry_ms, heartbeats
};

class OdriveProfile {
 public:
  // Where the profile is in bringing both axes up.
  enum class Phase : std::uint8_t {
    boot,      // waiting for the first heartbeat of each axis
    idle,      // both seen, not running (Set_Input_Vel 0)
    enabling,  // enable sequence sent, waiting for both heartbeats to report CLOSED_LOOP_CONTROL
    enabled,   // both in closed loop: setpoints are sent
  };

  using Params = OdriveParams;
  // [drive] for two ODrive axes: wheel signs +1 or -1; node IDs 0..63 (CANSimple's 6 bits) and
  // different; the heartbeat and SYNC periods against the loop; four different endpoint IDs read
  // back, and their versions a.b.c.
  [[nodiscard]] static std::expected<void, tclf::Error> validate(const FirmwareConfig& config);
  [[nodiscard]] static Params params_from(const FirmwareConfig& config);
  // params from a config that passed validate (node IDs 0..63 and distinct, signs +-1).
  // Params that did not are caught here too: the profile then sends nothing and is never ready.
  explicit OdriveProfile(const Params& params);

  // The seam (drive_profile.hpp).
  [[nodiscard]] LifecycleState state() const;
  void on_configure(hal::TimeNs now_ns);
  void on_activate(hal::TimeNs now_ns);
  void on_deactivate(hal::TimeNs now_ns);
  void on_error(hal::TimeNs now_ns, bool estop);
  void on_fault_reset(hal::TimeNs now_ns);
  bool on_frame(const hal::CanFrame& frame, hal::TimeNs now_ns);
  DriveInputs poll(hal::TimeNs now_ns);
  [[nodiscard]] std::array<double, kWheelCount> as_applied(
      const std::array<double, kWheelCount>& radps) const;
  void write_cycle(const std::array<double, kWheelCount>& radps, hal::TimeNs now_ns,
                   FrameSink& out);
  std::size_t receive_ids(std::span<std::uint32_t> out) const;
  [[nodiscard]] const RxCounters& rx_counters() const { return kNoRxCounters; }  // no E2E
  // The cyclic Get_Encoder_Estimates period the axes are set up with (odrive::encoder_rate_ms,
  // what tclf-odrive-setup prints).
  [[nodiscard]] hal::TimeNs position_sample_period_ns() const { return encoder_period_ns_; }
  // pos_estimate is a float32 in motor turns: at most ~1e-4 turn of rounding within 2^10 turns.
  [[nodiscard]] double position_resolution_rad() const;
  // Encoder estimates within timeouts.odometry_ms, heartbeats within drive.heartbeat_timeout_ms;
  // [safety] e2e_max_bad_in_row undecodable frames in a row trip a stream.
  [[nodiscard]] const DriveStreamHealth& stream_health() const { return streams_; }

  // The Set_Input_Vel value for a wheel speed: motor turn/s = sign * wheel rad/s * gear / 2 pi,
  // rounded to float32; 0 for a non-finite result.
  [[nodiscard]] float motor_turns_per_s(std::size_t wheel, double wheel_radps) const;
  [[nodiscard]] Phase phase() const { return phase_; }
  [[nodiscard]] std::uint32_t node_id(std::size_t wheel) const { return axes_[wheel].node_id; }
  [[nodiscard]] const OdriveNotes& notes() const { return notes_; }
  // The notes in words, one line each ("  odrive ..."); nothing if there is nothing to tell.
  // Formats: start-up and exit only.
  void print_notes(std::FILE* out) const;

 private:
  // Where one axis is in the enable sequence.
  enum class Step : std::uint8_t {
    off,          // not enabling
    limits_sent,  // Clear_Errors, Set_Controller_Mode, Set_Limits sent (0.6: read-back next)
    reading,      // RxSdo reads sent, waiting for the TxSdo replies (0.6)
    closing,      // Set_Axis_State CLOSED_LOOP_CONTROL sent
  };
  struct Axis {
    std::uint32_t node_id = 0;
    double sign = 1.0;
    // Heartbeat consumer.
    bool heartbeat_seen = false;
    hal::TimeNs heartbeat_ns = 0;
    odrive::Heartbeat heartbeat;
    // Clear_Errors sent and not yet confirmed by a heartbeat without error: errors reported
    // until clear_deadline_ns may predate it and do not count.
    bool clear_pending = false;
    hal::TimeNs clear_deadline_ns = 0;
    bool estop_sent = false;  // our own Estop: ESTOP_REQUESTED is expected until Clear_Errors
    // Start-up watchdog expiry: seen (Clear_Errors due in the next write), and the one allowed.
    bool startup_clear_due = false;
    bool startup_clear_used = false;
    bool driven = false;  // reported CLOSED_LOOP_CONTROL to this profile's enable at least once
    // Enable sequence.
    Step step = Step::off;
    hal::TimeNs step_ns = 0;  // when the step's frames were (last) sent
    std::array<bool, odrive::kCheckCount> answered{};
    std::array<odrive::SdoReply, odrive::kCheckCount> reply{};
    bool checks_passed = false;
    // Get_Version (0.6).
    bool version_requested = false;
    bool version_seen = false;
    bool version_matches = false;
    // Encoder estimates.
    bool estimate_seen = false;
    bool estimate_new = false;  // since the last WheelAngles sample
    hal::TimeNs estimate_ns = 0;
    odrive::EncoderEstimates estimate;
    float commanded_turns_per_s = 0.0F;
  };
  struct BadFrames {
    std::int32_t in_row = 0;
    bool tripped = false;
  };

  void update_phase();
  // Read.
  Axis* axis_of(std::uint32_t node);
  void on_heartbeat(Axis& axis, const hal::CanFrame& frame, hal::TimeNs stamp_ns);
  void on_estimates(Axis& axis, const hal::CanFrame& frame, hal::TimeNs stamp_ns);
  void on_version(Axis& axis, const hal::CanFrame& frame);
  void on_tx_sdo(Axis& axis, const hal::CanFrame& frame);
  void push_sample(hal::TimeNs first_stamp_ns, hal::TimeNs stamp_ns);
  void bad_frame(BadFrames& stream, const StreamHealthRules& rules);
  // Supervision (poll).
  void supervise(hal::TimeNs now_ns);
  void supervise_axis(Axis& axis, hal::TimeNs now_ns);
  [[nodiscard]] bool is_startup_watchdog(const Axis& axis, std::uint32_t errors) const;
  void evaluate_checks(Axis& axis);
  void supervise_enabling(hal::TimeNs now_ns);
  void latch_enable_timeout(const Axis& waiting);
  void latch(DriveFault fault, std::uint32_t code, std::uint32_t node);
  void refuse(DriveFault fault, const Axis& axis, const char* why, std::uint16_t endpoint,
              std::uint32_t value_bits);
  [[nodiscard]] std::uint32_t counted_errors(const Axis& axis) const;
  // Write.
  bool reset_faults(hal::TimeNs now_ns, FrameSink& out);
  bool apply_estop(FrameSink& out);
  void begin_enable(hal::TimeNs now_ns, FrameSink& out);
  void advance_enable(hal::TimeNs now_ns, FrameSink& out);
  void send_reads(Axis& axis, hal::TimeNs now_ns, FrameSink& out);
  void send_setpoints(bool run, const std::array<double, kWheelCount>& radps, FrameSink& out);
  void send_housekeeping(hal::TimeNs now_ns, FrameSink& out);
  void send_clear_errors(Axis& axis, hal::TimeNs now_ns, FrameSink& out);
  void send_all_idle(FrameSink& out);
  void stop_enabling();

  bool valid_ = false;
  odrive::VersionProfile version_;
  OdriveFirmware firmware_;
  std::uint32_t input_mode_;
  double gear_ratio_;
  float vel_limit_turns_per_s_;
  float current_limit_a_;
  odrive::CheckLimits check_limits_;
  std::array<std::uint16_t, odrive::kCheckCount> endpoint_ids_{};
  std::array<std::uint8_t, 3> endpoints_fw_{};
  std::array<std::uint8_t, 3> endpoints_hw_{};
  hal::TimeNs heartbeat_timeout_ns_;
  hal::TimeNs enable_timeout_ns_;
  hal::TimeNs boot_timeout_ns_;
  hal::TimeNs encoder_period_ns_;
  DriveStreamHealth streams_;
  std::array<Axis, kWheelCount> axes_{};

  // The lifecycle state the loop last asked for: unconfigured (not yet configured), inactive,
  // active or error; state() adds the axes' facts.
  LifecycleState requested_ = LifecycleState::unconfigured;
  hal::TimeNs start_ns_ = 0;  // on_configure: the boot timeout runs from here
  Phase phase_ = Phase::boot;
  hal::TimeNs enable_start_ns_ = 0;
  bool reset_due_ = false;      // on_fault_reset: Clear_Errors with the next write_cycle
  bool estop_due_ = false;      // on_error(estop): Estop and IDLE with the next write_cycle
  bool estop_latched_ = false;  // that e-stop's Estop was asked for (once per e-stop)
  DriveFault fault_ = DriveFault::none;
  std::uint32_t fault_code_ = 0;
  std::uint8_t fault_node_ = 0;
  BadFrames position_bad_;
  BadFrames status_bad_;
  std::array<WheelAngles, DriveInputs::kMaxSamples> samples_{};
  std::size_t sample_count_ = 0;
  OdriveNotes notes_;
};

static_assert(DriveProfile<OdriveProfile>);

}  // namespace tclf::firmware::drive
