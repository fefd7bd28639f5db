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
#include <string_view>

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

const char* to_string(ConstraintModel model);
const char* to_string(ControllerType type);
const char* to_string(TrajectoryType type);
const char* to_string(RegionMode mode);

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
};

// Parse and validate, including Assumption 2 (the reference input stays inside U along the whole
// trajectory). Start-up only: allocates.
std::expected<FirmwareConfig, tclf::Error> parse_config(std::string_view toml_text);
std::expected<FirmwareConfig, tclf::Error> load_config(const char* path);

// Every key against its schema row (the same ranges and messages as the parser), then the
// cross-key rules; parse_config calls it, and so must anything that builds a config in code
// (ControlLoop::create does). Also builds the trajectory and constraint and checks Assumption 2.
std::expected<void, tclf::Error> validate_config(const FirmwareConfig& config);

// Set the CAN interface name (e.g. from --can); rejects names that do not fit IFNAMSIZ.
std::expected<void, tclf::Error> set_can_interface(CanConfig& can, std::string_view name);

}  // namespace tclf::firmware
