#include "tclf/firmware/config_schema.hpp"

#include <cstdio>
#include <numbers>
#include <type_traits>

namespace tclf::firmware {

const char* to_string(KeyType type) {
  switch (type) {
    case KeyType::number:
      return "number";
    case KeyType::integer:
      return "integer";
    case KeyType::choice:
      return "string";
    case KeyType::text:
      return "string";
    case KeyType::triple:
      return "[3 numbers]";
    case KeyType::waypoints:
      return "[[t, x, y], ...]";
    case KeyType::certificate:
      return "table";
    case KeyType::name:
      return "string";
  }
  return "unknown";
}

namespace {

constexpr double kPi = std::numbers::pi;
constexpr bool kW = true;  // W's certificate covers the key
constexpr bool kNoW = false;

// Row builders: S is the FirmwareConfig member (a section), M the member of that section; the
// static_asserts keep a row's type and its field's type together.
template <auto S, auto M>
constexpr ConfigKey number(const char* section, const char* key, const char* unit, double lo,
                           double hi, bool w, const char* doc) {
  ConfigKey row{section, key, KeyType::number, unit, lo, hi, w, doc};
  row.number_at = [](FirmwareConfig& c) {
    static_assert(std::is_same_v<decltype(&(c.*S.*M)), double*>);
    return &(c.*S.*M);
  };
  return row;
}

template <auto S, auto M>
constexpr ConfigKey integer(const char* section, const char* key, const char* unit, double lo,
                            double hi, bool w, const char* doc) {
  ConfigKey row{section, key, KeyType::integer, unit, lo, hi, w, doc};
  row.integer_at = [](FirmwareConfig& c) {
    static_assert(std::is_same_v<decltype(&(c.*S.*M)), std::int32_t*>);
    return &(c.*S.*M);
  };
  return row;
}

template <auto S, auto M, std::size_t K>
constexpr ConfigKey choice(const char* section, const char* key,
                           const std::array<const char*, K>& names, bool w, const char* doc) {
  ConfigKey row{section, key, KeyType::choice, "", 0.0, static_cast<double>(K - 1), w, doc};
  row.choices = names;
  row.choice_at = [](FirmwareConfig& c) {
    static_assert(sizeof(c.*S.*M) == 1 &&
                  std::is_enum_v<std::remove_reference_t<decltype(c.*S.*M)>>);
    return reinterpret_cast<std::uint8_t*>(&(c.*S.*M));  // an enum : std::uint8_t
  };
  return row;
}

template <auto S, auto M>
constexpr ConfigKey text(const char* section, const char* key, bool w, const char* doc) {
  ConfigKey row{section, key, KeyType::text, "", 1.0, 15.0, w, doc};
  row.text_at = [](FirmwareConfig& c) {
    static_assert(std::is_same_v<decltype(&(c.*S.*M)), std::array<char, 16>*>);
    return &(c.*S.*M);
  };
  return row;
}

// A ROS 2 name of min_length .. 63 characters.
template <auto S, auto M>
constexpr ConfigKey ros2_name_row(const char* section, const char* key, double min_length,
                                  const char* doc) {
  ConfigKey row{section, key, KeyType::name, "", min_length, kRos2NameCapacity - 1.0, kNoW, doc};
  row.name_at = [](FirmwareConfig& c) {
    static_assert(std::is_same_v<decltype(&(c.*S.*M)), Ros2Name*>);
    return &(c.*S.*M);
  };
  return row;
}

using C = FirmwareConfig;

// Ranges: what the hardware and the maths allow, not what a given chair uses. Cross-key rules
// (timeouts against the period, speed against wheel speed, Assumption 2, ...) are in
// validate_config; those between [drive] keys are the drive profile's validate().
constexpr std::array kSchema{
    // [chair]
    number<&C::chair, &ChairConfig::wheel_radius_m>("chair", "wheel_radius_m", "m", 0.05, 0.5, kW,
                                                    "Drive wheel radius"),
    number<&C::chair, &ChairConfig::track_m>("chair", "track_m", "m", 0.2, 1.5, kW,
                                             "Distance between the two wheel contact points"),
    integer<&C::chair, &ChairConfig::encoder_ticks_per_rev>(
        "chair", "encoder_ticks_per_rev", "ticks", 16, 1 << 20, kNoW,
        "Encoder ticks per wheel revolution (the 16-bit bus counter wraps)"),
    // [limits]
    number<&C::limits, &LimitsConfig::forward_speed_mps>("limits", "forward_speed_mps", "m/s", 0.1,
                                                         3.0, kW, "Largest forward speed v"),
    number<&C::limits, &LimitsConfig::reverse_speed_mps>("limits", "reverse_speed_mps", "m/s", 0.05,
                                                         3.0, kW,
                                                         "Magnitude of the largest reverse speed"),
    number<&C::limits, &LimitsConfig::wheel_speed_radps>(
        "limits", "wheel_speed_radps", "rad/s", 1.0, 32.0, kW, "Largest speed of either wheel"),
    number<&C::limits, &LimitsConfig::yaw_rate_radps>("limits", "yaw_rate_radps", "rad/s", 0.1, 6.0,
                                                      kW, "Largest yaw rate ω"),
    number<&C::limits, &LimitsConfig::accel_mps2>(
        "limits", "accel_mps2", "m/s²", 0.05, 50.0, kNoW,
        "Largest change of v per second (command ramp, STOPPING)"),
    number<&C::limits, &LimitsConfig::yaw_accel_radps2>("limits", "yaw_accel_radps2", "rad/s²",
                                                        0.05, 100.0, kNoW,
                                                        "Largest change of ω per second"),
    number<&C::limits, &LimitsConfig::jerk_mps3>("limits", "jerk_mps3", "m/s³", 0.0, 1000.0, kNoW,
                                                 "Jerk limit of the command ramp; 0 = off"),
    // [constraint]
    choice<&C::constraint, &ConstraintConfig::model>(
        "constraint", "model", kConstraintModelNames, kW,
        "Input constraint U: wheelchair = asymmetric ∩ wheel_speed"),
    number<&C::constraint, &ConstraintConfig::ball_radius>(
        "constraint", "ball_radius", "", 0.05, 10.0, kW, "β of the ball ‖(v, ω)‖ ≤ β (85)"),
    number<&C::constraint, &ConstraintConfig::ellipse_speed_mps>(
        "constraint", "ellipse_speed_mps", "m/s", 0.05, 10.0, kW, "Ellipse semi-axis along v"),
    number<&C::constraint, &ConstraintConfig::ellipse_yaw_rate_radps>(
        "constraint", "ellipse_yaw_rate_radps", "rad/s", 0.05, 10.0, kW,
        "Ellipse semi-axis along ω"),
    number<&C::constraint, &ConstraintConfig::p_norm>(
        "constraint", "p_norm", "", 2.0, 64.0, kW,
        "p of the smoothed per-wheel box (p → ∞ is the box)"),
    // [controller]
    choice<&C::controller, &ControllerConfig::type>("controller", "type", kControllerTypeNames, kW,
                                                    "Control law: proposed = (62)"),
    number<&C::controller, &ControllerConfig::c_gain>("controller", "c_gain", "", 1e-6, 1000.0, kW,
                                                      "C(L_g̃V) = c_gain ‖L_g̃V‖² in (62)"),
    number<&C::controller, &ControllerConfig::q_pos>("controller", "q_pos", "", 1e-6, 100.0, kW,
                                                     "Q(e) = q_pos (e1² + e2²) + q_head sin² e3"),
    number<&C::controller, &ControllerConfig::q_head>("controller", "q_head", "", 1e-6, 100.0, kW,
                                                      "Heading weight of Q(e)"),
    integer<&C::controller, &ControllerConfig::solver_max_iterations>(
        "controller", "solver_max_iterations", "", 1, 200, kW,
        "Newton iterations of the minimizing-input solver per cycle; bounds the cycle's WCET"),
    number<&C::controller, &ControllerConfig::motor_lag_s>(
        "controller", "motor_lag_s", "s", 0.0, 0.5, kW,
        "Drive lag τ: act on the state predicted τ ahead (lag_predictor.hpp); 0 = off"),
    // [trajectory]
    choice<&C::trajectory, &TrajectoryConfig::type>("trajectory", "type", kTrajectoryTypeNames, kW,
                                                    "Reference trajectory"),
    number<&C::trajectory, &TrajectoryConfig::radius_m>("trajectory", "radius_m", "m", 0.2, 50.0,
                                                        kW, "circle: radius r (99)"),
    number<&C::trajectory, &TrajectoryConfig::angular_rate_radps>(
        "trajectory", "angular_rate_radps", "rad/s", 0.01, 3.0, kW,
        "circle, lemniscate: angular rate (one lap = 2π / rate)"),
    number<&C::trajectory, &TrajectoryConfig::size_m>("trajectory", "size_m", "m", 0.2, 50.0, kW,
                                                      "lemniscate: amplitude"),
    number<&C::trajectory, &TrajectoryConfig::speed_mps>("trajectory", "speed_mps", "m/s", 0.05,
                                                         10.0, kW, "line: speed"),
    number<&C::trajectory, &TrajectoryConfig::heading_rad>(
        "trajectory", "heading_rad", "rad", -kPi, kPi, kW, "line: heading; lemniscate: rotation"),
    number<&C::trajectory, &TrajectoryConfig::duration_s>(
        "trajectory", "duration_s", "s", 0.1, 3600.0, kNoW, "Time until the reference ends"),
    ConfigKey{"trajectory",
              "initial_pose",
              KeyType::triple,
              "m, m, rad",
              -1000.0,
              1000.0,
              kNoW,
              "Chair pose [x, y, θ] at start-up and at an enable on this trajectory (odometry "
              "restarts there)",
              {},
              nullptr,
              nullptr,
              nullptr,
              nullptr,
              [](FirmwareConfig& c) { return &c.trajectory.initial_pose; }},
    ConfigKey{"trajectory", "waypoints", KeyType::waypoints, "s, m, m", -1000.0, 3600.0, kNoW,
              "waypoints: 2 to 32 timed points joined by a C⁴ quintic spline"},
    // [loop]
    integer<&C::loop, &LoopConfig::period_ms>("loop", "period_ms", "ms", 1, 100, kNoW,
                                              "Control period"),
    integer<&C::loop, &LoopConfig::rt_priority>("loop", "rt_priority", "", 1, 99, kNoW,
                                                "SCHED_FIFO priority"),
    integer<&C::loop, &LoopConfig::cpu>("loop", "cpu", "", -1, 1023, kNoW,
                                        "CPU the loop is pinned to; -1 = any"),
    integer<&C::loop, &LoopConfig::status_period_ms>("loop", "status_period_ms", "ms", 1, 10000,
                                                     kNoW,
                                                     "ControllerStatus and ReferenceStatus period"),
    // [can]
    ConfigKey{"can",
              "interface",
              KeyType::text,
              "",
              1.0,
              15.0,
              kNoW,
              "SocketCAN interface (--can overrides it)",
              {},
              nullptr,
              nullptr,
              nullptr,
              [](FirmwareConfig& c) { return &c.can.interface; }},
    // [timeouts]
    integer<&C::timeouts, &TimeoutConfig::odometry_ms>(
        "timeouts", "odometry_ms", "ms", 1, 1000, kNoW, "No valid odometry this long: STOPPING"),
    integer<&C::timeouts, &TimeoutConfig::odometry_fault_ms>(
        "timeouts", "odometry_fault_ms", "ms", 1, 10000, kNoW, "... this long: FAULT"),
    integer<&C::timeouts, &TimeoutConfig::drive_status_ms>(
        "timeouts", "drive_status_ms", "ms", 1, 10000, kNoW,
        "No drive status this long: STOPPING, then FAULT"),
    // [safety]
    integer<&C::safety, &SafetyConfig::e2e_max_bad_in_row>(
        "safety", "e2e_max_bad_in_row", "frames", 1, 14, kNoW,
        "E2E errors in a row on one stream: fault"),
    integer<&C::safety, &SafetyConfig::e2e_window_bad>(
        "safety", "e2e_window_bad", "frames", 1, 16, kNoW,
        "E2E window rule: this many bad frames ... (≤ e2e_window_frames)"),
    integer<&C::safety, &SafetyConfig::e2e_window_frames>(
        "safety", "e2e_window_frames", "frames", 2, 64, kNoW,
        "... among the last this many frames of one stream: fault"),
    integer<&C::safety, &SafetyConfig::overruns_to_fault>(
        "safety", "overruns_to_fault", "", 1, 100000, kNoW, "Loop overruns in a row: fault"),
    number<&C::safety, &SafetyConfig::max_error_norm>(
        "safety", "max_error_norm", "", 0.01, 100.0, kNoW,
        "‖e‖ above this: outside the certified region (reported)"),
    choice<&C::safety, &SafetyConfig::region>(
        "safety", "region", kRegionModeNames,
        kNoW, "certified: start only with a matching certificate; uncertified: W unknown"),
    number<&C::safety, &SafetyConfig::alpha_max>(
        "safety", "alpha_max", "", 0.0, 1e6, kW,
        "V > alpha_max: outside W (Definition 4, reported); written by tools/estimate-region"),
    ConfigKey{"safety", "certificate", KeyType::certificate, "", 0.0, 0.0, kNoW,
              "Fingerprints of the inputs of alpha_max; written by tools/estimate-region"},
    number<&C::safety, &SafetyConfig::reverse_heading_rad>(
        "safety", "reverse_heading_rad", "rad", 1.6, 3.1, kNoW,
        "|e3| above this for reverse_hold_ms: reverse tracking (fault)"),
    integer<&C::safety, &SafetyConfig::reverse_hold_ms>("safety", "reverse_hold_ms", "ms", 0, 60000,
                                                        kNoW, "How long |e3| must stay above it"),
    // [drive]
    choice<&C::drive, &DriveConfig::profile>(
        "drive", "profile", kDriveProfileNames, kNoW,
        "Drive profile: tclf (native), cia402 (CANopen CiA 402), odrive (CANSimple)"),
    integer<&C::drive, &DriveConfig::left_node_id>(
        "drive", "left_node_id", "", 0, 127, kNoW,
        "Left drive's node ID (cia402 1..127, odrive 0..63)"),
    integer<&C::drive, &DriveConfig::right_node_id>("drive", "right_node_id", "", 0, 127, kNoW,
                                                    "Right drive's node ID"),
    integer<&C::drive, &DriveConfig::left_sign>(
        "drive", "left_sign", "", -1, 1, kNoW,
        "+1: positive drive velocity = wheel forward; -1: mirrored"),
    integer<&C::drive, &DriveConfig::right_sign>("drive", "right_sign", "", -1, 1, kNoW,
                                                 "The same for the right drive"),
    number<&C::drive, &DriveConfig::gear_ratio>("drive", "gear_ratio", "", 0.01, 1000.0, kNoW,
                                                "Motor turns per wheel turn"),
    integer<&C::drive, &DriveConfig::encoder_increments_per_rev>(
        "drive", "encoder_increments_per_rev", "increments", 4, 1 << 24, kNoW,
        "cia402: 0x6064 increments per motor turn"),
    choice<&C::drive, &DriveConfig::velocity_unit>(
        "drive", "velocity_unit", kDriveVelocityUnitNames, kNoW,
        "cia402: unit of 0x60FF / 0x606C (motor rpm, or increments/s)"),
    choice<&C::drive, &DriveConfig::cia402_mode>(
        "drive", "cia402_mode", kCia402ModeNames, kNoW,
        "cia402: 0x6060 modes of operation (3 = profile velocity, 9 = cyclic sync velocity)"),
    integer<&C::drive, &DriveConfig::rpdo_cob_id_base>(
        "drive", "rpdo_cob_id_base", "", 0x180, 0x57E, kNoW,
        "cia402: RPDO1 COB-ID = this + node ID (controlword 0x6040, target velocity 0x60FF)"),
    integer<&C::drive, &DriveConfig::tpdo_cob_id_base>(
        "drive", "tpdo_cob_id_base", "", 0x180, 0x57E, kNoW,
        "cia402: TPDO1 COB-ID = this + node ID (statusword 0x6041, position actual 0x6064)"),
    integer<&C::drive, &DriveConfig::sync_period_ms>("drive", "sync_period_ms", "ms", 0, 1000, kNoW,
                                                     "cia402: SYNC period; 0 = loop.period_ms"),
    integer<&C::drive, &DriveConfig::heartbeat_producer_ms>(
        "drive", "heartbeat_producer_ms", "ms", 1, 10000, kNoW,
        "cia402: written to each node's 0x1017 heartbeat producer time"),
    integer<&C::drive, &DriveConfig::heartbeat_timeout_ms>(
        "drive", "heartbeat_timeout_ms", "ms", 2, 60000, kNoW,
        "cia402, odrive: no heartbeat this long: STOPPING, then FAULT"),
    integer<&C::drive, &DriveConfig::boot_timeout_ms>(
        "drive", "boot_timeout_ms", "ms", 1, 600000, kNoW,
        "No boot-up or heartbeat from a node this long after start: FAULT"),
    integer<&C::drive, &DriveConfig::sdo_timeout_ms>("drive", "sdo_timeout_ms", "ms", 1, 10000,
                                                     kNoW, "cia402: timeout of each SDO request"),
    integer<&C::drive, &DriveConfig::sdo_retries>("drive", "sdo_retries", "", 0, 10, kNoW,
                                                  "cia402: retries of a timed-out SDO, then FAULT"),
    integer<&C::drive, &DriveConfig::shutdown_timeout_ms>(
        "drive", "shutdown_timeout_ms", "ms", 1, 60000, kNoW,
        "cia402: shutdown (0x06) to ready to switch on"),
    integer<&C::drive, &DriveConfig::switch_on_timeout_ms>(
        "drive", "switch_on_timeout_ms", "ms", 1, 60000, kNoW,
        "cia402: switch on (0x07) to switched on"),
    integer<&C::drive, &DriveConfig::enable_operation_timeout_ms>(
        "drive", "enable_operation_timeout_ms", "ms", 1, 60000, kNoW,
        "cia402: enable operation (0x0F); odrive: CLOSED_LOOP_CONTROL reported"),
    integer<&C::drive, &DriveConfig::master_node_id>(
        "drive", "master_node_id", "", 0, 127, kNoW,
        "cia402: the firmware's heartbeat node ID (0x700 + ID), watched by the drives (0x1016, "
        "0x6007); not a drive's ID; 0 = none (only with allow_unmonitored)"),
    choice<&C::drive, &DriveConfig::cia402_monitoring>(
        "drive", "cia402_monitoring", kCia402MonitoringNames, kNoW,
        "cia402: required = a drive that cannot watch the firmware's heartbeat is not enabled; "
        "allow_unmonitored = enable it anyway (it keeps its last setpoint if the firmware dies)"),
    integer<&C::drive, &DriveConfig::jitter_margin_ms>(
        "drive", "jitter_margin_ms", "ms", 0, 5000, kNoW,
        "How late the controller may be before the drives stop on their own (CiA 402 0x1016 and "
        "0x1400:05, the ODrive watchdog); 0 = max(2 loop periods, 20 ms)"),
    choice<&C::drive, &DriveConfig::odrive_firmware>("drive", "odrive_firmware",
                                                     kOdriveFirmwareNames, kNoW,
                                                     "odrive: CANSimple version of the firmware"),
    choice<&C::drive, &DriveConfig::odrive_input_mode>(
        "drive", "odrive_input_mode", kOdriveInputModeNames, kNoW,
        "odrive: input mode of VELOCITY_CONTROL (passthrough 1, vel_ramp 2)"),
    number<&C::drive, &DriveConfig::odrive_current_limit_a>(
        "drive", "odrive_current_limit_a", "A", 1.0, 120.0, kNoW,
        "odrive: Set_Limits current limit (at most the motor's rated current)"),
    integer<&C::drive, &DriveConfig::odrive_endpoint_enable_watchdog>(
        "drive", "odrive_endpoint_enable_watchdog", "", 1, 65535, kNoW,
        "odrive 0.6: endpoint ID of axis0.config.enable_watchdog (flat_endpoints.json)"),
    integer<&C::drive, &DriveConfig::odrive_endpoint_watchdog_timeout>(
        "drive", "odrive_endpoint_watchdog_timeout", "", 1, 65535, kNoW,
        "odrive 0.6: endpoint ID of axis0.config.watchdog_timeout"),
    integer<&C::drive, &DriveConfig::odrive_endpoint_enable_vel_limit>(
        "drive", "odrive_endpoint_enable_vel_limit", "", 1, 65535, kNoW,
        "odrive 0.6: endpoint ID of axis0.controller.config.enable_vel_limit"),
    integer<&C::drive, &DriveConfig::odrive_endpoint_vel_limit>(
        "drive", "odrive_endpoint_vel_limit", "", 1, 65535, kNoW,
        "odrive 0.6: endpoint ID of axis0.controller.config.vel_limit"),
    text<&C::drive, &DriveConfig::odrive_endpoints_fw_version>(
        "drive", "odrive_endpoints_fw_version", kNoW,
        "odrive 0.6: fw_version of the flat_endpoints.json the IDs are from"),
    text<&C::drive, &DriveConfig::odrive_endpoints_hw_version>(
        "drive", "odrive_endpoints_hw_version", kNoW,
        "odrive 0.6: hw_version of that flat_endpoints.json"),
    // [envelope]
    choice<&C::envelope, &EnvelopeConfig::mode>(
        "envelope", "mode", kEnvelopeModeNames,
        kNoW, "Run-time references: off, certified (alpha_max(E) + certificate), uncertified"),
    number<&C::envelope, &EnvelopeConfig::v_min_mps>(
        "envelope", "v_min_mps", "m/s", 0.01, 3.0, kW,
        "E: smallest reference speed u1r (> 0: a reference never stops)"),
    number<&C::envelope, &EnvelopeConfig::v_max_mps>("envelope", "v_max_mps", "m/s", 0.02, 3.0, kW,
                                                     "E: largest reference speed u1r"),
    number<&C::envelope, &EnvelopeConfig::yaw_rate_max_radps>(
        "envelope", "yaw_rate_max_radps", "rad/s", 0.01, 6.0, kW,
        "E: largest reference yaw rate |u2r|"),
    number<&C::envelope, &EnvelopeConfig::accel_max_mps2>("envelope", "accel_max_mps2", "m/s²",
                                                          0.01, 10.0, kW,
                                                          "E: largest reference acceleration u̇1r"),
    number<&C::envelope, &EnvelopeConfig::decel_max_mps2>(
        "envelope", "decel_max_mps2", "m/s²", 0.01, 10.0, kW,
        "E: largest reference deceleration −u̇1r (a cancel slows at it)"),
    number<&C::envelope, &EnvelopeConfig::alpha_max>(
        "envelope", "alpha_max", "", 0.0, 1e6, kW,
        "alpha_max(E): W for every reference in E; written by tools/estimate-region --envelope"),
    number<&C::envelope, &EnvelopeConfig::replace_distance_m>(
        "envelope", "replace_distance_m", "m", 0.0, 10.0, kNoW,
        "replace while not IDLE: the new reference starts at most this far from the chair"),
    number<&C::envelope, &EnvelopeConfig::replace_heading_rad>(
        "envelope", "replace_heading_rad", "rad", 0.0, kPi, kNoW,
        "replace while not IDLE: its start heading at most this far from the chair's"),
    number<&C::envelope, &EnvelopeConfig::join_position_m>(
        "envelope", "join_position_m", "m", 0.001, 1.0, kNoW,
        "append: the next reference starts at most this far from the current one's end"),
    number<&C::envelope, &EnvelopeConfig::join_heading_rad>(
        "envelope", "join_heading_rad", "rad", 0.001, 1.0, kNoW,
        "append: ... heading at most this far from the current one's end heading"),
    number<&C::envelope, &EnvelopeConfig::join_speed_mps>(
        "envelope", "join_speed_mps", "m/s", 0.001, 1.0, kNoW,
        "append: |Δu1r| across the join at most this"),
    number<&C::envelope, &EnvelopeConfig::join_yaw_rate_radps>(
        "envelope", "join_yaw_rate_radps", "rad/s", 0.001, 2.0, kNoW,
        "append: |Δu2r| across the join at most this"),
    number<&C::envelope, &EnvelopeConfig::timed_heading_tolerance_rad>(
        "envelope", "timed_heading_tolerance_rad", "rad", 0.01, kPi, kNoW,
        "timed: a given waypoint heading at most this far from the direction of travel (2)"),
    integer<&C::envelope, &EnvelopeConfig::handover_lead_ms>(
        "envelope", "handover_lead_ms", "ms", 10, 5000, kNoW,
        "cancel: the deceleration starts this long after the loop's last reported time"),
    ConfigKey{"envelope", "certificate", KeyType::certificate, "", 0.0, 0.0, kNoW,
              "Fingerprints of the inputs of alpha_max(E); written by tools/estimate-region "
              "--envelope"},
    // [localization]
    choice<&C::localization, &LocalizationConfig::mode>(
        "localization", "mode", kLocalizationModeNames, kNoW,
        "Map-frame pose corrections: off (odometry alone), report, stop (also STOPPING after "
        "refusals_in_row refused)"),
    integer<&C::localization, &LocalizationConfig::max_age_ms>(
        "localization", "max_age_ms", "ms", 10, 20000, kNoW,
        "A correction stamped longer ago is refused (at most the odometry history: 2048 cycles)"),
    number<&C::localization, &LocalizationConfig::max_position_std_m>(
        "localization", "max_position_std_m", "m", 0.001, 10.0, kNoW,
        "Refuse a correction whose position std (worst direction) is above this"),
    number<&C::localization, &LocalizationConfig::max_heading_std_rad>(
        "localization", "max_heading_std_rad", "rad", 0.001, kPi, kNoW,
        "Refuse a correction whose heading std is above this"),
    number<&C::localization, &LocalizationConfig::max_jump_m>(
        "localization", "max_jump_m", "m", 0.001, 100.0, kNoW,
        "Refuse a correction that moves the pose farther than this"),
    number<&C::localization, &LocalizationConfig::max_jump_rad>(
        "localization", "max_jump_rad", "rad", 0.001, kPi, kNoW,
        "Refuse a correction that turns the pose more than this"),
    integer<&C::localization, &LocalizationConfig::blend_ms>(
        "localization", "blend_ms", "ms", 0, 10000, kNoW,
        "An accepted correction is blended in over this (e moves smoothly); 0 = at once"),
    integer<&C::localization, &LocalizationConfig::refusals_in_row>(
        "localization", "refusals_in_row", "", 1, 1000, kNoW,
        "This many refused in a row: status localization_degraded (mode stop: STOPPING)"),
    // [ros2]
    choice<&C::ros2, &Ros2Config::mode>(
        "ros2", "mode", kRos2ModeNames,
        kNoW,
        "on: the ROS 2 DDS transport joins the graph (firmware/ros2, docs/ros2.md); needs a build "
        "with TCLF_WITH_DDS"),
    integer<&C::ros2, &Ros2Config::domain_id>("ros2", "domain_id", "", 0, 232, kNoW,
                                              "DDS domain (ROS_DOMAIN_ID of the other nodes)"),
    ros2_name_row<&C::ros2, &Ros2Config::node_namespace>(
        "ros2", "namespace", 0, "Namespace of relative topic names: \"\" or \"/robot1\""),
    ros2_name_row<&C::ros2, &Ros2Config::node_name>("ros2", "node_name", 1,
                                                    "Node name: diagnostics names and ~/topics"),
    ros2_name_row<&C::ros2, &Ros2Config::timed_path_topic>(
        "ros2", "timed_path_topic", 1,
        "nav_msgs/msg/Path in: timed waypoints (each pose's header.stamp is its time)"),
    ros2_name_row<&C::ros2, &Ros2Config::untimed_path_topic>(
        "ros2", "untimed_path_topic", 1,
        "nav_msgs/msg/Path in: an untimed path, followed at cruise_speed_mps (Nav2: \"plan\")"),
    ros2_name_row<&C::ros2, &Ros2Config::timed_path_append_topic>(
        "ros2", "timed_path_append_topic", 1,
        "nav_msgs/msg/Path in: timed waypoints that continue the running reference (append)"),
    ros2_name_row<&C::ros2, &Ros2Config::untimed_path_append_topic>(
        "ros2", "untimed_path_append_topic", 1,
        "nav_msgs/msg/Path in: an untimed path that continues the running reference (append)"),
    choice<&C::ros2, &Ros2Config::correction_source>(
        "ros2", "correction_source", kRos2CorrectionSourceNames, kNoW,
        "map → odom correction: tf = map_frame → odom_frame on tf_topic; pose = the chair's "
        "pose on pose_topic"),
    ros2_name_row<&C::ros2, &Ros2Config::tf_topic>("ros2", "tf_topic", 1,
                                                   "tf2_msgs/msg/TFMessage in and out"),
    ros2_name_row<&C::ros2, &Ros2Config::pose_topic>(
        "ros2", "pose_topic", 1,
        "geometry_msgs/msg/PoseWithCovarianceStamped in (correction_source = pose)"),
    ros2_name_row<&C::ros2, &Ros2Config::map_frame>("ros2", "map_frame", 1,
                                                    "Frame of paths and corrections"),
    ros2_name_row<&C::ros2, &Ros2Config::odom_frame>("ros2", "odom_frame", 1,
                                                     "Frame of the odometry"),
    ros2_name_row<&C::ros2, &Ros2Config::base_frame>("ros2", "base_frame", 1,
                                                     "The chair's frame (odometry child frame)"),
    ros2_name_row<&C::ros2, &Ros2Config::odom_topic>("ros2", "odom_topic", 1,
                                                     "nav_msgs/msg/Odometry out"),
    choice<&C::ros2, &Ros2Config::publish_odom_tf>(
        "ros2", "publish_odom_tf", kRos2SwitchNames, kNoW,
        "on: odom_frame → base_frame on tf_topic (off when another node publishes it)"),
    integer<&C::ros2, &Ros2Config::odom_period_ms>("ros2", "odom_period_ms", "ms", 1, 1000, kNoW,
                                                   "Odometry and odom → base_frame period"),
    ConfigKey{"ros2",
              "odom_pose_variance",
              KeyType::triple,
              "m², m², rad²",
              1e-9,
              1e6,
              kNoW,
              "Odometry pose covariance diagonal [x, y, yaw] (z, roll, pitch: 1e6, not measured)",
              {},
              nullptr,
              nullptr,
              nullptr,
              nullptr,
              [](FirmwareConfig& c) { return &c.ros2.odom_pose_variance; }},
    ConfigKey{"ros2",
              "odom_twist_variance",
              KeyType::triple,
              "m²/s², m²/s², rad²/s²",
              1e-9,
              1e6,
              kNoW,
              "Odometry twist covariance diagonal [vx, vy, wz] (vz, wx, wy: 1e6, not measured)",
              {},
              nullptr,
              nullptr,
              nullptr,
              nullptr,
              [](FirmwareConfig& c) { return &c.ros2.odom_twist_variance; }},
    ros2_name_row<&C::ros2, &Ros2Config::diagnostics_topic>(
        "ros2", "diagnostics_topic", 1, "diagnostic_msgs/msg/DiagnosticArray out"),
    integer<&C::ros2, &Ros2Config::diagnostics_period_ms>("ros2", "diagnostics_period_ms", "ms",
                                                          100, 60000, kNoW, "Diagnostics period"),
    ros2_name_row<&C::ros2, &Ros2Config::results_topic>(
        "ros2", "results_topic", 1, "tclf_msgs/msg/TrajectoryRequestResult out"),
    number<&C::ros2, &Ros2Config::cruise_speed_mps>(
        "ros2", "cruise_speed_mps", "m/s", 0.05, 3.0, kNoW,
        "Speed along an untimed path (nav_msgs/msg/Path carries none)"),
    integer<&C::ros2, &Ros2Config::max_requests_per_s>(
        "ros2", "max_requests_per_s", "1/s", 1, 100, kNoW,
        "Paths taken per second on each path topic; more are dropped and counted"),
    integer<&C::ros2, &Ros2Config::max_sample_size_kib>(
        "ros2", "max_sample_size_kib", "KiB", 128, 65536, kNoW,
        "Larger DDS samples are dropped before reassembly (Cyclone DDS Internal/MaxSampleSize)"),
    // [telemetry]
    integer<&C::telemetry, &TelemetryConfig::max_file_mib>(
        "telemetry", "max_file_mib", "MiB", 1, 4096, kNoW,
        "--log DIR: a telemetry file this large is closed and the next one begun"),
    integer<&C::telemetry, &TelemetryConfig::keep_files>(
        "telemetry", "keep_files", "files", 1, 10000, kNoW,
        "--log DIR: the newest this many telemetry files are kept (the current one among them), "
        "older ones deleted"),
};

constexpr std::array<const char*, 16> kSections{
    "chair",  "limits", "constraint", "controller",   "trajectory", "loop",      "can", "timeouts",
    "safety", "drive",  "envelope",   "localization", "ros2",       "telemetry", "sim", "sil"};

constexpr bool rows_are_sane() {
  for (const ConfigKey& row : kSchema) {
    if (!(row.min <= row.max)) return false;
    bool known = false;
    for (const char* s : kSections) known = known || std::string_view(s) == row.section;
    if (!known) return false;
  }
  return true;
}
static_assert(rows_are_sane(), "every row needs min <= max and a known section");

}  // namespace

std::span<const ConfigKey> config_schema() { return kSchema; }
std::span<const char* const> config_sections() { return kSections; }

bool usually_defaulted(const ConfigKey& row, const FirmwareConfig& config) {
  const std::string_view section = row.section;
  const std::string_view key = row.key;
  // The native profile's DriveCommand is in wheel rad/s: node IDs, signs and gear are unused.
  if (section == "drive" && key != "profile" && config.drive.profile == DriveProfileType::tclf) {
    return true;
  }
  if (section == "chair") return false;
  if (section == "limits") return key == "jerk_mps3";  // 0 = off is the usual choice
  if (section == "can") return key != "interface";
  if (section == "trajectory") return key != "type";
  if (section == "drive") {
    for (const char* stated :
         {"profile", "left_node_id", "right_node_id", "left_sign", "right_sign", "gear_ratio"}) {
      if (key == stated) return false;
    }
  }
  return true;
}

const ConfigKey* find_config_key(std::string_view section, std::string_view key) {
  for (const ConfigKey& row : kSchema) {
    if (section == row.section && key == row.key) return &row;
  }
  return nullptr;
}

std::size_t format_value(const ConfigKey& row, const FirmwareConfig& c, char* out,
                         std::size_t size) {
  int n = 0;
  switch (row.type) {
    case KeyType::number:
      n = std::snprintf(out, size, "%.17g", row.number_in(c));
      break;
    case KeyType::integer:
      n = std::snprintf(out, size, "%d", static_cast<int>(row.integer_in(c)));
      break;
    case KeyType::choice: {
      const std::uint8_t index = row.choice_in(c);
      n = std::snprintf(out, size, "%s", index < row.choices.size() ? row.choices[index] : "?");
      break;
    }
    case KeyType::text:
      n = std::snprintf(out, size, "%s", row.text_at(const_cast<FirmwareConfig&>(c))->data());
      break;
    case KeyType::triple: {
      const auto& v = *row.triple_at(const_cast<FirmwareConfig&>(c));
      n = std::snprintf(out, size, "[%.17g, %.17g, %.17g]", v[0], v[1], v[2]);
      break;
    }
    case KeyType::name:
      n = std::snprintf(out, size, "%s", row.name_at(const_cast<FirmwareConfig&>(c))->data());
      break;
    case KeyType::waypoints:
    case KeyType::certificate:
      n = std::snprintf(out, size, "%s", "");
      break;
  }
  if (n < 0) return 0;
  return static_cast<std::size_t>(n) < size ? static_cast<std::size_t>(n) : size - 1;
}

}  // namespace tclf::firmware
