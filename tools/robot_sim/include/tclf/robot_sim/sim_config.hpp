#pragma once
// The simulator's settings: the [chair] table (shared with the controller, read through the
// firmware's config schema), the chair's true start pose, and the simulator-only [sim] table,
// which the controller ignores. Faults come from
// [sim].faults or from the command line (--fault kind@at_s[:duration_s[:value]]).
// The [drive] table (also shared, firmware::DriveConfig) picks which drives the simulator
// emulates: the native tclf message set, two CiA 402 slaves, or two ODrive axes.
#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <string_view>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/robot_sim/sim_localizer.hpp"
#include "tclf/robot_sim/wheelchair_model.hpp"

namespace tclf::robot_sim {

enum class FaultKind : std::uint8_t {
  stop_sending,     // send nothing at all (a dead drive or a cut cable)
  freeze_odometry,  // keep sending odometry, but with the tick counters stuck
  corrupt_crc,      // every frame sent carries a wrong CRC
  repeat_counter,   // every frame sent repeats the previous alive counter
  drive_fault,      // DriveStatus reports a drive fault; the drive stops
  slip_burst,       // extra slip on the left wheel (value = slip fraction, default 0.5)
  // Drive-profile faults, injected into the left drive ([drive] left_node_id):
  heartbeat_stop,     // cia402, odrive: the drive's heartbeat stops (the rest goes on)
  emcy_overcurrent,   // cia402: EMCY 0x2310 (continuous over-current), fault reaction, FAULT
  statusword_fault,   // cia402: the statusword fault bit (bit 3) comes on
  sdo_abort_6060,     // cia402: an SDO write of 0x6060 (modes of operation) is aborted
  sdo_no_answer,      // cia402: SDO requests get no answer at all
  node_reboot,        // cia402: the node reboots (boot-up message, pre-operational, defaults)
  odrive_watchdog,    // odrive: the axis watchdog expires (WATCHDOG_TIMER_EXPIRED, IDLE)
  odrive_axis_error,  // odrive: an axis error (motor / driver failure), axis to IDLE
  drive_status_stop,  // tclf: DriveStatus stops, odometry and the rest go on
  // cia402: the left drive lacks an object, as a simpler drive does (SDO abort 0x06020000, or
  // 0x06090011 for the sub-index); use at_s = 0 and duration_s <= 0 for a drive without it.
  cia402_unsupported_1016,     // consumer heartbeat time
  cia402_unsupported_1400_05,  // RPDO1 event timer (deadline)
  cia402_unsupported_6080,     // max motor speed
};

const char* to_string(FaultKind kind);

struct FaultEvent {
  double at_s = 0.0;  // seconds since the simulator started
  FaultKind kind = FaultKind::stop_sending;
  double duration_s = 1.0;  // <= 0: until the simulator stops
  double value = 0.5;       // slip_burst: slip fraction
};

inline constexpr std::size_t kMaxFaults = 16;

struct SimConfig {
  WheelchairParams model;
  // [drive], as the controller reads it: profile, node IDs, signs, gear ratio, units, ...
  firmware::DriveConfig drive;
  Pose2 initial_pose_true;  // default: [trajectory].initial_pose
  double latency_ms = 0.0;  // extra delay of every frame this node sends (0 = none)
  double odometry_rate_hz = 100.0;
  double drive_status_rate_hz = 50.0;
  double ground_truth_rate_hz = 100.0;
  // No valid DriveCommand (ODrive: Set_Input_Vel) this long -> the drive stops. 70 ms is what a
  // deployment sets for a 10 ms loop (5 loop periods + 20 ms, tclf-odrive-setup).
  double watchdog_ms = 70.0;
  // [drive] profile = "odrive": the axes' saved config has enable_watchdog (timeout
  // watchdog_ms), so the watchdog runs from power-up in every state; false: it is off until
  // the master enables it (RxSdo on 0.6).
  bool odrive_watchdog_at_power_up = true;
  // The drives' own velocity limits at power-on, as commissioned: ODrive vel_limit in motor
  // turn/s, CiA 402 0x6080 max motor speed in the [drive] velocity unit. 0: the motor speed of
  // drive_wheel_speed_radps (the model's clamp) through [drive] gear_ratio.
  double odrive_vel_limit_turns_per_s = 0.0;
  double cia402_max_motor_speed = 0.0;
  double settle_s = 0.5;  // SIL: time from start to the first enable
  // SIL: the simulated localizer (localizer_* keys); rate 0 = none.
  SimLocalizerParams localizer;
  std::array<FaultEvent, kMaxFaults> faults{};
  std::size_t fault_count = 0;
};

// The simulator's settings of a config the firmware has read: [chair], [limits]
// wheel_speed_radps, [trajectory] initial_pose and [drive] from shared (what bootstrap()
// validated, tclf/firmware/bootstrap.hpp), then [sim] from the file's text; unknown keys inside
// [sim] are rejected.
std::expected<SimConfig, tclf::Error> sim_config_of(const firmware::FirmwareConfig& shared,
                                                    std::string_view toml_text);
// The same from the text alone, read as the controller reads it (firmware::parse_config: every
// shared table, its ranges and rules, not the drive profile's rules of validate()): for tests
// and tools that have no file.
std::expected<SimConfig, tclf::Error> parse_sim_config(std::string_view toml_text);

// "kind@at_s[:duration_s[:value]]", e.g. "freeze_odometry@5:1".
std::expected<FaultEvent, tclf::Error> parse_fault(std::string_view spec);
// Adds a fault to the schedule; refuses one that the configured [drive] profile cannot have
// (e.g. emcy_overcurrent with profile "odrive", corrupt_crc with anything but "tclf").
std::expected<void, tclf::Error> add_fault(SimConfig& config, const FaultEvent& fault);
// Whether a fault kind exists in a drive profile.
bool fault_applies(FaultKind kind, firmware::DriveProfileType profile);

}  // namespace tclf::robot_sim
