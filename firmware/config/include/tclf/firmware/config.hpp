#pragma once
// Firmware configuration: one TOML file serves the controller, the simulator, the SIL, the region
// estimate and the benchmarks. Every key is a row of the schema table (config_schema.hpp: type,
// unit, range, doc); the parser and validate_config both check against it (name, value and
// allowed range in the message); unknown keys are rejected; only the [sim] table is left to the
// simulator. Defaults are the member initializers below. Parsing happens at start-up only (it
// allocates).
#include <array>
#include <cstdint>
#include <expected>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/core/error.hpp"

namespace tclf::firmware {

struct ChairConfig {
  double wheel_radius_m = 0.1325;
  double track_m = 0.496;  // distance between the wheel contact points
  std::int32_t encoder_ticks_per_rev = 4096;
};

struct LimitsConfig {
  double forward_speed_mps = 1.667;
  double reverse_speed_mps = 0.556;  // magnitude of the largest reverse speed
  double wheel_speed_radps = 12.6;
  double yaw_rate_radps = 1.5;
  double accel_mps2 = 1.0;
  double yaw_accel_radps2 = 3.0;
  double jerk_mps3 = 0.0;  // 0 = jerk limiting off
};

enum class ConstraintModel : std::uint8_t { ball, ellipse, asymmetric, wheel_speed, wheelchair };
enum class ControllerType : std::uint8_t { proposed, norm_constrained, scaled_sontag };
enum class TrajectoryType : std::uint8_t { circle, lemniscate, line, waypoints };
// certified: start only with a certificate of W (tools/estimate-region) that matches the config;
// uncertified: run with W reported as unknown (alpha_max must be 0).
enum class RegionMode : std::uint8_t { certified, uncertified };

// The names of the enumerators, in enumerator order (the schema's allowed values).
inline constexpr std::array<const char*, 5> kConstraintModelNames{"ball", "ellipse", "asymmetric",
                                                                  "wheel_speed", "wheelchair"};
inline constexpr std::array<const char*, 3> kControllerTypeNames{"proposed", "norm_constrained",
                                                                 "scaled_sontag"};
inline constexpr std::array<const char*, 4> kTrajectoryTypeNames{"circle", "lemniscate", "line",
                                                                 "waypoints"};
inline constexpr std::array<const char*, 2> kRegionModeNames{"certified", "uncertified"};

// [drive]: which servo drives the loop talks to (the drive profile) and how they are set up.
//   tclf:   the native message set (DriveCommand / WheelOdometry / DriveStatus, tclf.dbc)
//   cia402: CANopen CiA 301 + CiA 402 drives; the firmware is the NMT master and SDO client
//   odrive: ODrive CANSimple (firmware 0.5 and 0.6)
enum class DriveProfileType : std::uint8_t { tclf, cia402, odrive };
// CiA 402 modes of operation (0x6060): 3 = profile velocity, 9 = cyclic synchronous velocity.
enum class Cia402Mode : std::uint8_t { profile_velocity, cyclic_sync_velocity };
// Whether each CiA 402 drive must watch the firmware (0x1016 consumer of its heartbeat, 0x6007
// quick stop when it stops) before it is enabled: required, or allow_unmonitored (a drive that
// refuses it is enabled anyway and keeps its last setpoint if the firmware dies).
enum class Cia402Monitoring : std::uint8_t { required, allow_unmonitored };
// Unit of 0x60FF target velocity and 0x606C velocity actual: rpm of the motor shaft, or encoder
// increments per second (what 0x608F / 0x6091 give on most drives).
enum class DriveVelocityUnit : std::uint8_t { rpm, increments_per_s };
enum class OdriveFirmware : std::uint8_t { v0_5, v0_6 };
// ODrive input mode with control mode VELOCITY_CONTROL (2): PASSTHROUGH (1) or VEL_RAMP (2).
enum class OdriveInputMode : std::uint8_t { passthrough, vel_ramp };
inline constexpr std::array<const char*, 3> kDriveProfileNames{"tclf", "cia402", "odrive"};
inline constexpr std::array<const char*, 2> kCia402ModeNames{"profile_velocity",
                                                             "cyclic_sync_velocity"};
inline constexpr std::array<const char*, 2> kCia402MonitoringNames{"required", "allow_unmonitored"};
inline constexpr std::array<const char*, 2> kDriveVelocityUnitNames{"rpm", "increments_per_s"};
inline constexpr std::array<const char*, 2> kOdriveFirmwareNames{"0.5", "0.6"};
inline constexpr std::array<const char*, 2> kOdriveInputModeNames{"passthrough", "vel_ramp"};

const char* to_string(ConstraintModel model);
const char* to_string(ControllerType type);
const char* to_string(TrajectoryType type);
const char* to_string(RegionMode mode);
const char* to_string(DriveProfileType profile);

struct ConstraintConfig {
  ConstraintModel model = ConstraintModel::wheelchair;
  double ball_radius = 6.0;             // β of (85): ‖u‖ ≤ β, u = (v [m/s], ω [rad/s])
  double ellipse_speed_mps = 1.667;     // ellipse semi-axis along v
  double ellipse_yaw_rate_radps = 1.5;  // ellipse semi-axis along ω
  double p_norm = 16.0;                 // wheel-speed p-norm smoothing (p → ∞ is the box)
};

struct ControllerConfig {
  ControllerType type = ControllerType::proposed;
  double c_gain = 1.0;  // C(L_g̃V) = c_gain ‖L_g̃V‖² in (62)
  double q_pos = 0.25;  // Q(e) = q_pos (e1² + e2²) + q_head sin² e3
  double q_head = 0.0625;
  std::int32_t solver_max_iterations = 30;  // Newton iterations of the minimizing-input solver
  // Drive lag compensation (core controllers/lag_predictor.hpp): time constant of the drive's
  // first-order speed response; the controller acts on the state predicted this far ahead.
  // 0 = off.
  double motor_lag_s = 0.0;
};

inline constexpr std::size_t kMaxWaypoints = 32;

struct TrajectoryConfig {
  TrajectoryType type = TrajectoryType::circle;
  // circle (99): x_d = (r sin ωt, −r cos ωt, ωt)
  double radius_m = 2.0;
  double angular_rate_radps = 0.25;  // rad/s (the paper's circle uses π/4)
  // lemniscate of Gerono/Bernoulli scale and period (core's Lemniscate)
  double size_m = 2.0;
  double period_s = 40.0;
  // line
  double speed_mps = 0.5;
  double heading_rad = 0.0;
  // waypoints: [t_s, x_m, y_m]
  std::array<std::array<double, 3>, kMaxWaypoints> waypoints{};
  std::size_t waypoint_count = 0;
  double duration_s = 20.0;
  // The chair's pose in the trajectory frame at enable: the odometry starts there.
  std::array<double, 3> initial_pose{0.0, 0.0, 0.0};
};

struct LoopConfig {
  std::int32_t period_ms = 10;
  std::int32_t rt_priority = 80;  // SCHED_FIFO priority, 1..99
  std::int32_t cpu = -1;          // CPU affinity, -1 = any
  std::int32_t status_period_ms = 100;
};

struct CanConfig {
  std::array<char, 16> interface { 'v', 'c', 'a', 'n', '0' };  // IFNAMSIZ = 16 with the NUL
  [[nodiscard]] const char* interface_name() const { return interface.data(); }
};

struct TimeoutConfig {
  std::int32_t odometry_ms = 30;         // no valid odometry this long -> STOPPING
  std::int32_t odometry_fault_ms = 200;  // ... this long -> FAULT
  std::int32_t drive_status_ms = 200;    // no drive status this long -> STOPPING then FAULT
};

struct DriveConfig {
  DriveProfileType profile = DriveProfileType::tclf;
  // Per wheel: CANopen node ID (1..127) or ODrive node ID (0..63); the tclf profile has none.
  std::int32_t left_node_id = 1;
  std::int32_t right_node_id = 2;
  // +1: a positive drive velocity turns the wheel forward; -1: mirrored (the usual right motor).
  std::int32_t left_sign = 1;
  std::int32_t right_sign = -1;
  double gear_ratio = 1.0;  // motor turns per wheel turn
  // cia402: position actual (0x6064) increments per motor turn; also the increments of
  // increments_per_s. odrive: unused (it reports turns).
  std::int32_t encoder_increments_per_rev = 4096;
  DriveVelocityUnit velocity_unit = DriveVelocityUnit::rpm;
  Cia402Mode cia402_mode = Cia402Mode::profile_velocity;
  std::int32_t rpdo_cob_id_base = 0x200;     // RPDO1 = base + node ID (controlword + 0x60FF)
  std::int32_t tpdo_cob_id_base = 0x180;     // TPDO1 = base + node ID (statusword + 0x6064)
  std::int32_t sync_period_ms = 0;           // SYNC producer period; 0 = the loop period
  std::int32_t heartbeat_producer_ms = 100;  // written to each node's 0x1017 (cia402)
  std::int32_t heartbeat_timeout_ms = 300;   // no heartbeat this long: STOPPING, then FAULT
  std::int32_t boot_timeout_ms = 10000;      // no boot-up / heartbeat from a node this long: FAULT
  std::int32_t sdo_timeout_ms = 100;         // per SDO request
  std::int32_t sdo_retries = 2;              // then FAULT
  // CiA 402 controlword walk, one timeout per transition (real drives take seconds).
  std::int32_t shutdown_timeout_ms = 1000;          // 0x06: -> ready to switch on
  std::int32_t switch_on_timeout_ms = 1000;         // 0x07: -> switched on
  std::int32_t enable_operation_timeout_ms = 2000;  // 0x0F: -> operation enabled / closed loop
  // cia402: the firmware's own node ID as a heartbeat producer (0x700 + this, boot-up then 05
  // every few loop periods, cia402_monitoring.hpp); each drive consumes it (0x1016) and
  // quick-stops (0x6007 = 3) when the firmware dies. 127, the top of the range: drives are
  // numbered from 1 (and ship at low IDs), so it stays clear of them; a collision is refused.
  // 0 = no heartbeat, allowed only with cia402_monitoring = allow_unmonitored.
  std::int32_t master_node_id = 127;
  // How late the controller may be before the drives stop on their own (CiA 402 consumer
  // heartbeat and RPDO deadline, the longest ODrive watchdog accepted); 0 = max(2 T, 20 ms)
  // (tclf/firmware/drive/jitter_margin.hpp).
  std::int32_t jitter_margin_ms = 0;
  Cia402Monitoring cia402_monitoring = Cia402Monitoring::required;
  OdriveFirmware odrive_firmware = OdriveFirmware::v0_6;
  OdriveInputMode odrive_input_mode = OdriveInputMode::passthrough;
  // odrive: the current limit sent with Set_Limits (0x0F) before closed loop [A] (0.5:
  // motor.config.current_lim, 0.6: config.motor.current_soft_max); ODrive 0.5.6's default.
  double odrive_current_limit_a = 10.0;
  // odrive 0.6: endpoint IDs read back over RxSdo (0x04) before closed loop, and the firmware and
  // hardware version whose flat_endpoints.json they come from (Get_Version must report it).
  // Defaults: flat_endpoints.json of firmware 0.6.10 for hardware 6.2.0.
  std::int32_t odrive_endpoint_enable_watchdog = 201;   // axis0.config.enable_watchdog
  std::int32_t odrive_endpoint_watchdog_timeout = 200;  // axis0.config.watchdog_timeout
  std::int32_t odrive_endpoint_enable_vel_limit = 377;  // axis0.controller.config.enable_vel_limit
  std::int32_t odrive_endpoint_vel_limit = 388;         // axis0.controller.config.vel_limit
  std::array<char, 16> odrive_endpoints_fw_version{'0', '.', '6', '.', '1', '0'};
  std::array<char, 16> odrive_endpoints_hw_version{'6', '.', '2', '.', '0'};
};

// [ros2]: the ROS 2 peer over DDS (firmware/ros2, docs/ros2.md). Names are ROS 2 names: topics
// relative to namespace unless absolute ("/tf"), frames as tf2 writes them (no leading '/').
enum class Ros2Mode : std::uint8_t { off, on };
// Where the map → odom correction comes from: the transform map_frame → odom_frame on tf_topic
// (AMCL, slam_toolbox), or the chair's pose in the map on pose_topic (AMCL's amcl_pose).
enum class Ros2CorrectionSource : std::uint8_t { tf, pose, none };
enum class Ros2Switch : std::uint8_t { off, on };
inline constexpr std::array<const char*, 2> kRos2ModeNames{"off", "on"};
inline constexpr std::array<const char*, 3> kRos2CorrectionSourceNames{"tf", "pose", "none"};
inline constexpr std::array<const char*, 2> kRos2SwitchNames{"off", "on"};

// A ROS 2 name (topic, namespace, node or frame id): up to 63 characters and the NUL.
inline constexpr std::size_t kRos2NameCapacity = 64;
using Ros2Name = std::array<char, kRos2NameCapacity>;
consteval Ros2Name ros2_name(std::string_view text) {
  Ros2Name name{};
  for (std::size_t i = 0; i < text.size() && i + 1 < name.size(); ++i) name[i] = text[i];
  return name;
}

struct Ros2Config {
  Ros2Mode mode = Ros2Mode::off;
  std::int32_t domain_id = 0;  // ROS_DOMAIN_ID
  Ros2Name node_namespace{};   // "" = the root namespace
  Ros2Name node_name = ros2_name("tclf");
  Ros2Name timed_path_topic = ros2_name("tclf/timed_path");
  Ros2Name untimed_path_topic = ros2_name("tclf/path");
  Ros2Name timed_path_append_topic = ros2_name("tclf/timed_path_append");
  Ros2Name untimed_path_append_topic = ros2_name("tclf/path_append");
  Ros2CorrectionSource correction_source = Ros2CorrectionSource::tf;
  Ros2Name tf_topic = ros2_name("/tf");
  Ros2Name pose_topic = ros2_name("amcl_pose");
  Ros2Name map_frame = ros2_name("map");
  Ros2Name odom_frame = ros2_name("odom");
  Ros2Name base_frame = ros2_name("base_link");
  Ros2Name odom_topic = ros2_name("odom");
  Ros2Switch publish_odom_tf = Ros2Switch::on;  // odom → base_link on tf_topic
  std::int32_t odom_period_ms = 20;
  // The odometry's covariance diagonal: pose x, y [m²], yaw [rad²]; twist vx, vy [(m/s)²],
  // wz [(rad/s)²] (diff_drive_controller's usual starting values; tune them to the chair).
  std::array<double, 3> odom_pose_variance{0.001, 0.001, 0.03};
  std::array<double, 3> odom_twist_variance{0.001, 0.001, 0.03};
  Ros2Name diagnostics_topic = ros2_name("/diagnostics");
  std::int32_t diagnostics_period_ms = 1000;
  Ros2Name results_topic = ros2_name("tclf/request_results");
  double cruise_speed_mps = 0.5;            // speed along an untimed path
  std::int32_t max_requests_per_s = 5;      // per path topic; more are dropped and counted
  std::int32_t max_sample_size_kib = 1024;  // Cyclone DDS Internal/MaxSampleSize
};

// "a.b.c", each part 0..255 (an ODrive fw_version / hw_version as flat_endpoints.json and
// Get_Version give it); nullopt for anything else.
std::optional<std::array<std::uint8_t, 3>> parse_dotted_version(std::string_view text);

// The sections whose values W depends on, each with its own fingerprint (certificate.hpp).
inline constexpr std::array<const char*, 6> kCertifiedSections{
    "chair", "limits", "constraint", "controller", "trajectory", "safety"};

// What tools/estimate-region wrote into [safety] certificate: a 64-bit FNV-1a fingerprint of the
// canonical text of each certified section, and the options it ran with (for the re-certify
// command).
struct RegionCertificate {
  bool present = false;
  std::array<std::uint64_t, kCertifiedSections.size()> fingerprint{};
  std::array<char, 96> options{};
  // FNV-1a of the fingerprints and options as written (certificate_seal): a certificate edited
  // by hand no longer matches its own seal.
  std::uint64_t seal = 0;
  bool sealed = false;
};

struct SafetyConfig {
  std::int32_t e2e_max_bad_in_row = 5;
  std::int32_t e2e_window_bad = 5;      // N bad frames ...
  std::int32_t e2e_window_frames = 20;  // ... out of the last M received frames of a stream
  std::int32_t overruns_to_fault = 20;
  double max_error_norm = 1.5;       // ‖e‖ beyond this: outside the certified region (reported)
  double alpha_max = 0.0;            // V > alpha_max: outside W (Definition 4); 0 = off
  double reverse_heading_rad = 2.6;  // |e3| above this for reverse_hold_ms: reverse tracking
  std::int32_t reverse_hold_ms = 1000;
  RegionMode region = RegionMode::certified;
  RegionCertificate certificate;
};

// [envelope]: the reference envelope E of run-time references (core trajectories/envelope.hpp)
// and its certificate of W. off: no run-time references; certified: run-time references inside
// E, with alpha_max(E) and a matching certificate (tools/estimate-region --envelope --certify);
// uncertified: run-time references inside E with W unknown (alpha_max must be 0).
enum class EnvelopeMode : std::uint8_t { off, certified, uncertified };
inline constexpr std::array<const char*, 3> kEnvelopeModeNames{"off", "certified", "uncertified"};
const char* to_string(EnvelopeMode mode);

// The sections alpha_max(E) depends on: the envelope's certificate binds [envelope] in place of
// [trajectory] (and of [safety], whose alpha_max is the configured trajectory's).
inline constexpr std::array<const char*, 5> kEnvelopeCertifiedSections{
    "chair", "limits", "constraint", "controller", "envelope"};

struct EnvelopeCertificate {
  bool present = false;
  std::array<std::uint64_t, kEnvelopeCertifiedSections.size()> fingerprint{};
  std::array<char, 96> options{};
  // FNV-1a of the fingerprints and options as written (certificate_seal): a certificate edited
  // by hand no longer matches its own seal.
  std::uint64_t seal = 0;
  bool sealed = false;
};

struct EnvelopeConfig {
  EnvelopeMode mode = EnvelopeMode::off;
  double v_min_mps = 0.1;  // > 0: a reference never stops (u1r ≥ γ > 0, Sec. 6.1)
  double v_max_mps = 1.0;
  double yaw_rate_max_radps = 0.8;
  double accel_max_mps2 = 0.5;  // bounds u̇1r, which the condition of Definition 4 depends on
  double decel_max_mps2 = 0.5;
  double alpha_max = 0.0;  // alpha_max(E), written by tools/estimate-region --envelope --certify
  // Start-mode checks of run-time references (firmware/reference): not inputs of W.
  double replace_distance_m = 0.3;   // replace while not IDLE: the chair this close to p_d(0)
  double replace_heading_rad = 0.5;  // ... and its heading this close to x3d(0)
  double join_position_m = 0.02;     // append: core JoinTolerances
  double join_heading_rad = 0.02;
  double join_speed_mps = 0.02;
  double join_yaw_rate_radps = 0.05;
  double timed_heading_tolerance_rad = 0.2;  // core TimedOptions::heading_tolerance_rad
  std::int32_t handover_lead_ms = 100;       // cancel: starts this long after the loop's last t
  EnvelopeCertificate certificate;
};

// [localization]: map-frame pose corrections from a localizer (firmware/localization). off: the
// pose is wheel odometry alone; report: corrections are applied, and refusals_in_row refused in
// a row set the status localization_degraded; stop: the same, and it also stops the chair
// (fault_bit localization_refused, STOPPING).
enum class LocalizationMode : std::uint8_t { off, report, stop };
inline constexpr std::array<const char*, 3> kLocalizationModeNames{"off", "report", "stop"};
const char* to_string(LocalizationMode mode);
// Control cycles of odometry history the loop keeps (tclf::firmware::OdometryHistory::kCapacity):
// max_age_ms must fit in it at loop.period_ms.
inline constexpr std::int32_t kLocalizationHistoryCycles = 2048;

struct LocalizationConfig {
  LocalizationMode mode = LocalizationMode::off;
  std::int32_t max_age_ms = 1000;    // older corrections are refused (latency + margin)
  double max_position_std_m = 0.25;  // gate on the covariance's xy block (largest eigenvalue)
  double max_heading_std_rad = 0.2;  // ... and on its θθ entry
  double max_jump_m = 0.5;           // gate on how far one correction moves the pose
  double max_jump_rad = 0.35;
  std::int32_t blend_ms = 500;       // an accepted correction is blended in over this
  std::int32_t refusals_in_row = 5;  // this many refused in a row: localization_degraded
};

// The telemetry files of `tclf-controller --log DIR` (telemetry_files.hpp): each start and each
// max_file_mib begins a new file, and the newest keep_files stay. Defaults for a chair's SD card:
// at most 16 × 64 MiB = 1 GiB.
struct TelemetryConfig {
  std::int32_t max_file_mib = 64;
  std::int32_t keep_files = 16;
};

struct FirmwareConfig {
  ChairConfig chair;
  LimitsConfig limits;
  ConstraintConfig constraint;
  ControllerConfig controller;
  TrajectoryConfig trajectory;
  LoopConfig loop;
  CanConfig can;
  TimeoutConfig timeouts;
  SafetyConfig safety;
  DriveConfig drive;
  EnvelopeConfig envelope;
  LocalizationConfig localization;
  Ros2Config ros2;
  TelemetryConfig telemetry;
};

// Parse and validate (validate_config), including Assumption 2 (the reference input stays inside U
// along the whole trajectory); not the drive profile's rules, which only validate() checks.
// Start-up only: allocates. The error is the first of check_config_text's (with how many more
// there are).
std::expected<FirmwareConfig, tclf::Error> parse_config(std::string_view toml_text);
std::expected<FirmwareConfig, tclf::Error> load_config(const char* path);

// What a config is for: a library caller may leave any key at its default; the chair's file must
// state the keys no default can know (deployment: can.interface, [chair], [limits], [drive]).
enum class ConfigUse : std::uint8_t { library, deployment };

// Every problem of a config at once. errors: "SOURCE:LINE:COLUMN: message" (the position of the
// key or table at fault; SOURCE alone for a missing one); config is set only when there are none.
// defaulted: "SOURCE: section.key = value" for each key left out of the file that the schema
// does not mark as usually defaulted (config_schema.hpp usually_defaulted).
struct ConfigCheck {
  std::optional<FirmwareConfig> config;
  std::vector<std::string> errors;
  std::vector<std::string> defaulted;
};
ConfigCheck check_config_text(std::string_view toml_text, std::string_view source, ConfigUse use);
ConfigCheck check_config_file(const char* path, ConfigUse use);
// The keys alone (the same errors, positions and defaulted keys, without the cross-key rules):
// what bootstrap() reads before validate() checks the rest, once (bootstrap.hpp).
ConfigCheck read_config_text(std::string_view toml_text, std::string_view source, ConfigUse use);
// The text of a config file (at most 1 MiB), or why it cannot be read.
std::expected<std::string, tclf::Error> read_config_file_text(const char* path);

// base with every key of overlay's tables set over it, as TOML text (comments dropped): how a
// deployer's [drive] table replaces the shipped file's. Start-up and tools only.
std::expected<std::string, tclf::Error> overlay_config_text(std::string_view base,
                                                            std::string_view overlay);

// Every key against its schema row (the same ranges and messages as the parser), then the
// cross-key rules; also builds the trajectory and constraint and checks Assumption 2
// (check_config_rules of build.hpp, which keeps what it built). parse_config calls it, for tools
// that read a file. The [drive] rules between keys are the drive profile's (drive_profile.hpp):
// start-up validates through validate() (validated_config.hpp), which adds them and the drives'
// ID plan and gives the ValidatedConfig the loop is built from.
std::expected<void, tclf::Error> validate_config(const FirmwareConfig& config);

// Set the CAN interface name (e.g. from --can); rejects names that do not fit IFNAMSIZ.
std::expected<void, tclf::Error> set_can_interface(CanConfig& can, std::string_view name);
// Set [drive] profile by name (e.g. from --drive-profile): "tclf", "cia402" or "odrive". The
// rest of [drive] (node IDs, units, timeouts) stays as configured.
std::expected<void, tclf::Error> set_drive_profile(DriveConfig& drive, std::string_view name);

}  // namespace tclf::firmware
