#include "tclf/robot_sim/sim_config.hpp"

#include <toml++/toml.h>

#include <charconv>
#include <cmath>
#include <cstdio>
#include <string>

#include "tclf/firmware/config.hpp"

namespace tclf::robot_sim {

const char* to_string(FaultKind kind) {
  switch (kind) {
    case FaultKind::stop_sending:
      return "stop_sending";
    case FaultKind::freeze_odometry:
      return "freeze_odometry";
    case FaultKind::corrupt_crc:
      return "corrupt_crc";
    case FaultKind::repeat_counter:
      return "repeat_counter";
    case FaultKind::drive_fault:
      return "drive_fault";
    case FaultKind::slip_burst:
      return "slip_burst";
    case FaultKind::heartbeat_stop:
      return "heartbeat_stop";
    case FaultKind::emcy_overcurrent:
      return "emcy_overcurrent";
    case FaultKind::statusword_fault:
      return "statusword_fault";
    case FaultKind::sdo_abort_6060:
      return "sdo_abort_6060";
    case FaultKind::sdo_no_answer:
      return "sdo_no_answer";
    case FaultKind::node_reboot:
      return "node_reboot";
    case FaultKind::odrive_watchdog:
      return "odrive_watchdog";
    case FaultKind::odrive_axis_error:
      return "odrive_axis_error";
    case FaultKind::drive_status_stop:
      return "drive_status_stop";
    case FaultKind::cia402_unsupported_1016:
      return "cia402_unsupported_1016";
    case FaultKind::cia402_unsupported_1400_05:
      return "cia402_unsupported_1400_05";
    case FaultKind::cia402_unsupported_6080:
      return "cia402_unsupported_6080";
  }
  return "unknown";
}

bool fault_applies(FaultKind kind, firmware::DriveProfileType profile) {
  using firmware::DriveProfileType;
  switch (kind) {
    case FaultKind::stop_sending:
    case FaultKind::freeze_odometry:
    case FaultKind::drive_fault:
    case FaultKind::slip_burst:
      return true;
    case FaultKind::corrupt_crc:  // the CRC and alive counter of the native message set
    case FaultKind::repeat_counter:
    case FaultKind::drive_status_stop:
      return profile == DriveProfileType::tclf;
    case FaultKind::heartbeat_stop:
      return profile != DriveProfileType::tclf;
    case FaultKind::emcy_overcurrent:
    case FaultKind::statusword_fault:
    case FaultKind::sdo_abort_6060:
    case FaultKind::sdo_no_answer:
    case FaultKind::node_reboot:
    case FaultKind::cia402_unsupported_1016:
    case FaultKind::cia402_unsupported_1400_05:
    case FaultKind::cia402_unsupported_6080:
      return profile == DriveProfileType::cia402;
    case FaultKind::odrive_watchdog:
    case FaultKind::odrive_axis_error:
      return profile == DriveProfileType::odrive;
  }
  return false;
}

namespace {

constexpr std::array<FaultKind, 18> kAllFaults{FaultKind::stop_sending,
                                               FaultKind::freeze_odometry,
                                               FaultKind::corrupt_crc,
                                               FaultKind::repeat_counter,
                                               FaultKind::drive_fault,
                                               FaultKind::slip_burst,
                                               FaultKind::heartbeat_stop,
                                               FaultKind::emcy_overcurrent,
                                               FaultKind::statusword_fault,
                                               FaultKind::sdo_abort_6060,
                                               FaultKind::sdo_no_answer,
                                               FaultKind::node_reboot,
                                               FaultKind::odrive_watchdog,
                                               FaultKind::odrive_axis_error,
                                               FaultKind::drive_status_stop,
                                               FaultKind::cia402_unsupported_1016,
                                               FaultKind::cia402_unsupported_1400_05,
                                               FaultKind::cia402_unsupported_6080};

std::expected<FaultKind, Error> fault_kind_from(std::string_view name) {
  for (FaultKind kind : kAllFaults) {
    if (name == to_string(kind)) return kind;
  }
  return std::unexpected(
      Error::make(ErrorCode::invalid_argument,
                  "unknown fault kind '%.*s': use stop_sending, freeze_odometry, corrupt_crc, "
                  "repeat_counter, drive_fault, slip_burst, heartbeat_stop, emcy_overcurrent, "
                  "statusword_fault, sdo_abort_6060, sdo_no_answer, node_reboot, odrive_watchdog, "
                  "odrive_axis_error, drive_status_stop, cia402_unsupported_1016, "
                  "cia402_unsupported_1400_05, cia402_unsupported_6080",
                  static_cast<int>(name.size()), name.data()));
}

// Reads an optional number into `out`, checking [lo, hi].
std::expected<void, Error> read_number(const toml::table& table, const char* section,
                                       const char* key, double lo, double hi, double& out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return {};
  const std::optional<double> value = node->value<double>();
  if (!value) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "%s.%s must be a number in [%g, %g]", section, key, lo, hi));
  }
  if (!std::isfinite(*value) || *value < lo || *value > hi) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "%s.%s = %g is outside [%g, %g]", section, key, *value, lo,
                                       hi));
  }
  out = *value;
  return {};
}

std::expected<void, Error> read_bool(const toml::table& table, const char* section, const char* key,
                                     bool& out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return {};
  const toml::value<bool>* value = node->as_boolean();  // strict: 1 is not a boolean
  if (value == nullptr) {
    return std::unexpected(
        Error::make(ErrorCode::invalid_argument, "%s.%s must be true or false", section, key));
  }
  out = value->get();
  return {};
}

std::expected<void, Error> read_pose(const toml::table& table, const char* section, const char* key,
                                     Pose2& out) {
  const toml::node* node = table.get(key);
  if (node == nullptr) return {};
  const toml::array* array = node->as_array();
  std::array<double, 3> values{};
  bool ok = array != nullptr && array->size() == 3;
  for (std::size_t i = 0; ok && i < 3; ++i) {
    const std::optional<double> v = (*array)[i].value<double>();
    ok = v.has_value() && std::isfinite(*v);
    if (ok) values[i] = *v;
  }
  if (!ok) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "[%s] %s must be [x_m, y_m, theta_rad]", section, key));
  }
  out = {values[0], values[1], values[2]};
  return {};
}

std::expected<void, Error> read_fault_table(const toml::table& table, SimConfig& config) {
  FaultEvent fault;
  for (auto&& [key, node] : table) {
    const std::string_view k = key.str();
    if (k != "at_s" && k != "kind" && k != "duration_s" && k != "value") {
      return std::unexpected(
          Error::make(ErrorCode::invalid_argument,
                      "[sim].faults: unknown key '%.*s' (allowed: at_s, kind, duration_s, value)",
                      static_cast<int>(k.size()), k.data()));
    }
  }
  const std::optional<std::string_view> kind = table["kind"].value<std::string_view>();
  if (!kind) {
    return std::unexpected(
        Error::make(ErrorCode::invalid_argument, "[sim].faults: every fault needs kind = \"...\""));
  }
  auto parsed = fault_kind_from(*kind);
  if (!parsed) return std::unexpected(parsed.error());
  fault.kind = *parsed;
  if (auto r = read_number(table, "sim.faults", "at_s", 0.0, 1e6, fault.at_s); !r) return r;
  if (auto r = read_number(table, "sim.faults", "duration_s", -1.0, 1e6, fault.duration_s); !r) {
    return r;
  }
  if (auto r = read_number(table, "sim.faults", "value", 0.0, 0.95, fault.value); !r) return r;
  return add_fault(config, fault);
}

std::expected<double, Error> parse_double(std::string_view text, std::string_view spec) {
  double value = 0.0;
  const auto [ptr, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  if (ec != std::errc{} || ptr != text.data() + text.size() || !std::isfinite(value)) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "fault '%.*s': '%.*s' is not a number (use "
                                       "kind@at_s[:duration_s[:value]])",
                                       static_cast<int>(spec.size()), spec.data(),
                                       static_cast<int>(text.size()), text.data()));
  }
  return value;
}

}  // namespace

std::expected<void, Error> add_fault(SimConfig& config, const FaultEvent& fault) {
  if (!fault_applies(fault.kind, config.drive.profile)) {
    return std::unexpected(Error::make(
        ErrorCode::invalid_argument,
        "fault '%s' does not exist with [drive] profile = \"%s\": see FaultKind in "
        "tools/robot_sim/include/tclf/robot_sim/sim_config.hpp for the faults of each profile",
        to_string(fault.kind), firmware::to_string(config.drive.profile)));
  }
  if (config.fault_count >= kMaxFaults) {
    return std::unexpected(
        Error::make(ErrorCode::invalid_argument, "too many faults: at most %zu", kMaxFaults));
  }
  config.faults[config.fault_count++] = fault;
  return {};
}

std::expected<FaultEvent, Error> parse_fault(std::string_view spec) {
  const std::size_t at = spec.find('@');
  if (at == std::string_view::npos) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "fault '%.*s': use kind@at_s[:duration_s[:value]]",
                                       static_cast<int>(spec.size()), spec.data()));
  }
  FaultEvent fault;
  auto kind = fault_kind_from(spec.substr(0, at));
  if (!kind) return std::unexpected(kind.error());
  fault.kind = *kind;
  std::string_view rest = spec.substr(at + 1);
  std::array<double*, 3> fields{&fault.at_s, &fault.duration_s, &fault.value};
  for (double* field : fields) {
    if (rest.empty()) break;
    const std::size_t colon = rest.find(':');
    auto value = parse_double(rest.substr(0, colon), spec);
    if (!value) return std::unexpected(value.error());
    *field = *value;
    rest = colon == std::string_view::npos ? std::string_view{} : rest.substr(colon + 1);
  }
  if (fault.at_s < 0.0 || fault.value < 0.0 || fault.value > 0.95) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "fault '%.*s': at_s must be >= 0 and value in [0, 0.95]",
                                       static_cast<int>(spec.size()), spec.data()));
  }
  return fault;
}

std::expected<SimConfig, Error> parse_sim_config(std::string_view toml_text) {
  // The tables shared with the controller go through the firmware's schema: the same ranges, the
  // same messages, and a config the controller would refuse is refused here too.
  auto shared = firmware::parse_config(toml_text);
  if (!shared) return std::unexpected(shared.error());
  return sim_config_of(*shared, toml_text);
}

std::expected<SimConfig, Error> sim_config_of(const firmware::FirmwareConfig& shared,
                                              std::string_view toml_text) {
  toml::parse_result parsed = toml::parse(toml_text);
  if (!parsed) {
    return std::unexpected(Error::make(ErrorCode::parse, "config: %.*s",
                                       static_cast<int>(parsed.error().description().size()),
                                       parsed.error().description().data()));
  }
  const toml::table& root = parsed.table();
  SimConfig config;
  config.drive = shared.drive;  // before [sim].faults: which faults exist depends on it
  WheelchairParams& m = config.model;
  m.wheel_radius_m = shared.chair.wheel_radius_m;
  m.track_m = shared.chair.track_m;
  m.encoder_ticks_per_rev = static_cast<std::uint32_t>(shared.chair.encoder_ticks_per_rev);
  // The drive's own clamp defaults to the configured per-wheel limit.
  m.max_wheel_speed_radps = shared.limits.wheel_speed_radps;
  const std::array<double, 3>& pose = shared.trajectory.initial_pose;
  config.initial_pose_true = {pose[0], pose[1], pose[2]};

  const toml::table* sim = root["sim"].as_table();
  if (sim == nullptr) return config;
  static constexpr std::array<std::string_view, 22> kKnown{"motor_time_constant_s",
                                                           "odom_noise",
                                                           "slip",
                                                           "latency_ms",
                                                           "odometry_rate_hz",
                                                           "drive_status_rate_hz",
                                                           "ground_truth_rate_hz",
                                                           "watchdog_ms",
                                                           "initial_pose_true",
                                                           "faults",
                                                           "seed",
                                                           "drive_wheel_speed_radps",
                                                           "settle_s",
                                                           "odrive_watchdog_at_power_up",
                                                           "odrive_vel_limit_turns_per_s",
                                                           "cia402_max_motor_speed",
                                                           "odom_scale_error_left",
                                                           "odom_scale_error_right",
                                                           "localizer_rate_hz",
                                                           "localizer_latency_ms",
                                                           "localizer_position_std_m",
                                                           "localizer_heading_std_rad"};
  for (auto&& [key, node] : *sim) {
    const std::string_view k = key.str();
    bool known = false;
    for (std::string_view name : kKnown) known = known || name == k;
    if (!known) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "[sim] unknown key '%.*s' (allowed: motor_time_constant_s, odom_noise, slip, "
          "latency_ms, odometry_rate_hz, drive_status_rate_hz, ground_truth_rate_hz, "
          "watchdog_ms, initial_pose_true, faults, seed, drive_wheel_speed_radps, settle_s, "
          "odrive_watchdog_at_power_up, odrive_vel_limit_turns_per_s, cia402_max_motor_speed, "
          "odom_scale_error_left, odom_scale_error_right, localizer_rate_hz, "
          "localizer_latency_ms, localizer_position_std_m, localizer_heading_std_rad)",
          static_cast<int>(k.size()), k.data()));
    }
  }
  struct NumberKey {
    const char* key;
    double lo;
    double hi;
    double* out;
  };
  double seed = static_cast<double>(m.seed);
  SimLocalizerParams& loc = config.localizer;
  const std::array<NumberKey, 18> numbers{{
      {"motor_time_constant_s", 0.0, 5.0, &m.motor_time_constant_s},
      {"odom_noise", 0.0, 0.5, &m.odom_noise},
      {"slip", 0.0, 0.9, &m.slip},
      {"latency_ms", 0.0, 1000.0, &config.latency_ms},
      {"odometry_rate_hz", 1.0, 1000.0, &config.odometry_rate_hz},
      {"drive_status_rate_hz", 1.0, 1000.0, &config.drive_status_rate_hz},
      {"ground_truth_rate_hz", 1.0, 1000.0, &config.ground_truth_rate_hz},
      {"watchdog_ms", 1.0, 10000.0, &config.watchdog_ms},
      {"drive_wheel_speed_radps", 0.1, 100.0, &m.max_wheel_speed_radps},
      {"settle_s", 0.0, 60.0, &config.settle_s},
      {"odrive_vel_limit_turns_per_s", 0.0, 1000.0, &config.odrive_vel_limit_turns_per_s},
      {"cia402_max_motor_speed", 0.0, 4294967295.0, &config.cia402_max_motor_speed},
      {"odom_scale_error_left", -0.2, 0.2, &m.odom_scale_error_left},
      {"odom_scale_error_right", -0.2, 0.2, &m.odom_scale_error_right},
      {"localizer_rate_hz", 0.0, 50.0, &loc.rate_hz},
      {"localizer_latency_ms", 0.0, 1000.0, &loc.latency_ms},
      {"localizer_position_std_m", 0.0, 1.0, &loc.position_std_m},
      {"localizer_heading_std_rad", 0.0, 1.0, &loc.heading_std_rad},
  }};
  for (const NumberKey& n : numbers) {
    if (auto r = read_number(*sim, "sim", n.key, n.lo, n.hi, *n.out); !r) {
      return std::unexpected(r.error());
    }
  }
  if (auto r = read_number(*sim, "sim", "seed", 0.0, 9.0e15, seed); !r) {
    return std::unexpected(r.error());
  }
  m.seed = static_cast<std::uint64_t>(seed);
  loc.seed = m.seed + 1;  // its own stream, from the same [sim] seed
  if (auto r =
          read_bool(*sim, "sim", "odrive_watchdog_at_power_up", config.odrive_watchdog_at_power_up);
      !r) {
    return std::unexpected(r.error());
  }
  if (auto r = read_pose(*sim, "sim", "initial_pose_true", config.initial_pose_true); !r) {
    return std::unexpected(r.error());
  }
  if (const toml::node* faults = sim->get("faults")) {
    const toml::array* array = faults->as_array();
    if (array == nullptr) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "[sim] faults must be an array of tables: [{ at_s = 5.0, kind = \"...\" }, ...]"));
    }
    for (const toml::node& element : *array) {
      const toml::table* table = element.as_table();
      if (table == nullptr) {
        return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                           "[sim] faults: every element must be a table"));
      }
      if (auto r = read_fault_table(*table, config); !r) return std::unexpected(r.error());
    }
  }
  return config;
}

}  // namespace tclf::robot_sim
