#include "tclf/firmware/config.hpp"

#include <toml++/toml.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <optional>
#include <string>

#include "tclf/core/trajectories/validate.hpp"
#include "tclf/firmware/build.hpp"

namespace tclf::firmware {

const char* to_string(ConstraintModel model) {
  switch (model) {
    case ConstraintModel::ball:
      return "ball";
    case ConstraintModel::ellipse:
      return "ellipse";
    case ConstraintModel::asymmetric:
      return "asymmetric";
    case ConstraintModel::wheel_speed:
      return "wheel_speed";
    case ConstraintModel::wheelchair:
      return "wheelchair";
  }
  return "unknown";
}

const char* to_string(ControllerType type) {
  switch (type) {
    case ControllerType::proposed:
      return "proposed";
    case ControllerType::norm_constrained:
      return "norm_constrained";
    case ControllerType::scaled_sontag:
      return "scaled_sontag";
  }
  return "unknown";
}

const char* to_string(TrajectoryType type) {
  switch (type) {
    case TrajectoryType::circle:
      return "circle";
    case TrajectoryType::lemniscate:
      return "lemniscate";
    case TrajectoryType::line:
      return "line";
    case TrajectoryType::waypoints:
      return "waypoints";
  }
  return "unknown";
}

namespace {

constexpr double kPi = std::numbers::pi;

using Unexpected = std::unexpected<tclf::Error>;

Unexpected out_of_range(const char* section, const char* key, double value, double lo, double hi) {
  return Unexpected(Error::make(ErrorCode::invalid_argument, "%s.%s = %g is outside [%g, %g]",
                                section, key, value, lo, hi));
}

// Reads the keys of one table, remembering the first error. finish() rejects keys nobody read.
class Section {
 public:
  Section(const toml::table* table, const char* name) : table_(table), name_(name) {}

  [[nodiscard]] const toml::node* get(const char* key) {
    known_[known_count_++ % known_.size()] = key;
    return table_ != nullptr ? table_->get(key) : nullptr;
  }

  void number(const char* key, double& out, double lo, double hi) {
    const toml::node* node = get(key);
    if (node == nullptr || error_) return;
    const std::optional<double> value = node->is_number() ? node->value<double>() : std::nullopt;
    if (!value) {
      fail(Error::make(ErrorCode::parse, "%s.%s must be a number (got a %s)", name_, key,
                       type_name(*node)));
      return;
    }
    if (!std::isfinite(*value) || *value < lo || *value > hi) {
      fail(out_of_range(name_, key, *value, lo, hi).error());
      return;
    }
    out = *value;
  }

  void integer(const char* key, std::int32_t& out, std::int64_t lo, std::int64_t hi) {
    const toml::node* node = get(key);
    if (node == nullptr || error_) return;
    if (!node->is_integer()) {
      fail(Error::make(ErrorCode::parse, "%s.%s must be an integer (got a %s)", name_, key,
                       type_name(*node)));
      return;
    }
    const std::int64_t value = node->as_integer()->get();
    if (value < lo || value > hi) {
      fail(Error::make(ErrorCode::invalid_argument, "%s.%s = %lld is outside [%lld, %lld]", name_,
                       key, static_cast<long long>(value), static_cast<long long>(lo),
                       static_cast<long long>(hi)));
      return;
    }
    out = static_cast<std::int32_t>(value);
  }

  // A string from a fixed list; returns the index or leaves out unchanged.
  template <class Enum, std::size_t K>
  void choice(const char* key, Enum& out, const std::array<Enum, K>& options) {
    const toml::node* node = get(key);
    if (node == nullptr || error_) return;
    const std::optional<std::string_view> text =
        node->is_string() ? node->value<std::string_view>() : std::nullopt;
    std::string allowed;
    for (const Enum option : options) {
      if (text && *text == to_string(option)) {
        out = option;
        return;
      }
      allowed += allowed.empty() ? "" : ", ";
      allowed += '"';
      allowed += to_string(option);
      allowed += '"';
    }
    const std::string shown = text ? std::string(*text) : std::string("a ") + type_name(*node);
    fail(Error::make(ErrorCode::invalid_argument, "%s.%s = \"%s\" is not one of %s", name_, key,
                     shown.c_str(), allowed.c_str()));
  }

  void string(const char* key, std::array<char, 16>& out) {
    const toml::node* node = get(key);
    if (node == nullptr || error_) return;
    if (!node->is_string()) {
      fail(Error::make(ErrorCode::parse, "%s.%s must be a string", name_, key));
      return;
    }
    const std::string_view text = *node->value<std::string_view>();
    if (text.empty() || text.size() >= out.size()) {
      fail(Error::make(ErrorCode::invalid_argument,
                       "%s.%s = \"%.*s\" must be 1 to %zu characters (IFNAMSIZ)", name_, key,
                       static_cast<int>(text.size()), text.data(), out.size() - 1));
      return;
    }
    out.fill('\0');
    std::memcpy(out.data(), text.data(), text.size());
  }

  // A fixed-length array of numbers, each in [lo, hi].
  template <std::size_t K>
  bool numbers(const toml::node& node, const char* what, std::array<double, K>& out, double lo,
               double hi) {
    const toml::array* array = node.as_array();
    if (array == nullptr || array->size() != K) {
      fail(Error::make(ErrorCode::parse, "%s.%s must be an array of %zu numbers", name_, what, K));
      return false;
    }
    for (std::size_t i = 0; i < K; ++i) {
      const toml::node* item = array->get(i);
      const std::optional<double> value =
          (item != nullptr && item->is_number()) ? item->value<double>() : std::nullopt;
      if (!value) {
        fail(Error::make(ErrorCode::parse, "%s.%s[%zu] must be a number", name_, what, i));
        return false;
      }
      if (!std::isfinite(*value) || *value < lo || *value > hi) {
        fail(Error::make(ErrorCode::invalid_argument, "%s.%s[%zu] = %g is outside [%g, %g]", name_,
                         what, i, *value, lo, hi));
        return false;
      }
      out[i] = *value;
    }
    return true;
  }

  // After all reads: any key that was not read is unknown.
  void finish() {
    if (table_ == nullptr || error_) return;
    for (const auto& [key, node] : *table_) {
      bool known = false;
      for (std::size_t i = 0; i < known_count_ && i < known_.size(); ++i) {
        known = known || key.str() == known_[i];
      }
      if (!known) {
        std::string list;
        for (std::size_t i = 0; i < known_count_ && i < known_.size(); ++i) {
          list += (i == 0 ? "" : ", ");
          list += known_[i];
        }
        fail(Error::make(ErrorCode::parse, "unknown key %s.%.*s (line %u); known keys: %s", name_,
                         static_cast<int>(key.str().size()), key.str().data(),
                         node.source().begin.line, list.c_str()));
        return;
      }
    }
  }

  void fail(const Error& error) {
    if (!error_) error_ = error;
  }
  [[nodiscard]] const std::optional<Error>& error() const { return error_; }
  [[nodiscard]] const char* name() const { return name_; }

  static const char* type_name(const toml::node& node) {
    switch (node.type()) {
      case toml::node_type::table:
        return "table";
      case toml::node_type::array:
        return "array";
      case toml::node_type::string:
        return "string";
      case toml::node_type::integer:
        return "integer";
      case toml::node_type::floating_point:
        return "floating-point number";
      case toml::node_type::boolean:
        return "boolean";
      default:
        return "date/time";
    }
  }

 private:
  const toml::table* table_;
  const char* name_;
  std::array<const char*, 24> known_{};
  std::size_t known_count_ = 0;
  std::optional<Error> error_;
};

std::optional<Error> read_trajectory(Section& s, TrajectoryConfig& t) {
  s.choice("type", t.type,
           std::array{TrajectoryType::circle, TrajectoryType::lemniscate, TrajectoryType::line,
                      TrajectoryType::waypoints});
  s.number("radius_m", t.radius_m, 0.2, 50.0);
  s.number("angular_rate_radps", t.angular_rate_radps, 0.01, 3.0);
  s.number("size_m", t.size_m, 0.2, 50.0);
  s.number("speed_mps", t.speed_mps, 0.05, 10.0);
  s.number("heading_rad", t.heading_rad, -kPi, kPi);
  s.number("duration_s", t.duration_s, 0.1, 3600.0);
  if (const toml::node* pose = s.get("initial_pose"); pose != nullptr && !s.error()) {
    std::array<double, 3> values{};
    if (s.numbers(*pose, "initial_pose", values, -1000.0, 1000.0)) {
      t.initial_pose = values;
    }
  }
  if (const toml::node* points = s.get("waypoints"); points != nullptr && !s.error()) {
    const toml::array* array = points->as_array();
    if (array == nullptr || array->size() < 2 || array->size() > kMaxWaypoints) {
      s.fail(Error::make(ErrorCode::parse,
                         "trajectory.waypoints must be an array of 2 to %zu [t_s, x_m, y_m] "
                         "arrays",
                         kMaxWaypoints));
    } else {
      t.waypoint_count = array->size();
      for (std::size_t i = 0; i < array->size() && !s.error(); ++i) {
        std::array<double, 3> point{};
        char what[32];
        std::snprintf(what, sizeof what, "waypoints[%zu]", i);
        const toml::node* item = array->get(i);
        if (item != nullptr && s.numbers(*item, what, point, -1000.0, 3600.0)) {
          t.waypoints[i] = point;
        }
      }
    }
  }
  if (!s.error() && t.type == TrajectoryType::waypoints && t.waypoint_count < 2) {
    s.fail(Error::make(ErrorCode::invalid_argument,
                       "trajectory.type = \"waypoints\" needs trajectory.waypoints = "
                       "[[t_s, x_m, y_m], ...] with at least 2 points"));
  }
  return s.error();
}

}  // namespace

std::expected<void, tclf::Error> set_can_interface(CanConfig& can, std::string_view name) {
  if (name.empty() || name.size() >= can.interface.size()) {
    return Unexpected(Error::make(
        ErrorCode::invalid_argument, "CAN interface name \"%.*s\" must be 1 to %zu characters",
        static_cast<int>(name.size()), name.data(), can.interface.size() - 1));
  }
  can.interface.fill('\0');
  std::memcpy(can.interface.data(), name.data(), name.size());
  return {};
}

std::expected<FirmwareConfig, tclf::Error> parse_config(std::string_view toml_text) {
  toml::parse_result parsed = toml::parse(toml_text);
  if (!parsed) {
    const toml::parse_error& err = parsed.error();
    return Unexpected(Error::make(ErrorCode::parse, "TOML syntax error at line %u, column %u: %.*s",
                                  err.source().begin.line, err.source().begin.column,
                                  static_cast<int>(err.description().size()),
                                  err.description().data()));
  }
  const toml::table& root = parsed.table();
  static constexpr std::array<const char*, 10> kSections = {
      "chair", "limits", "constraint", "controller", "trajectory",
      "loop",  "can",    "timeouts",   "safety",     "sim"};
  for (const auto& [key, node] : root) {
    bool known = false;
    for (const char* name : kSections) known = known || key.str() == name;
    if (!known) {
      return Unexpected(Error::make(
          ErrorCode::parse,
          "unknown top-level key or table [%.*s] (line %u); known: chair, limits, constraint, "
          "controller, trajectory, loop, can, timeouts, safety, sim",
          static_cast<int>(key.str().size()), key.str().data(), node.source().begin.line));
    }
    if (!node.is_table()) {
      return Unexpected(Error::make(ErrorCode::parse, "[%.*s] must be a table",
                                    static_cast<int>(key.str().size()), key.str().data()));
    }
  }
  auto table = [&root](const char* name) { return root.get_as<toml::table>(name); };

  FirmwareConfig config;
  {
    Section s(table("chair"), "chair");
    s.number("wheel_radius_m", config.chair.wheel_radius_m, 0.05, 0.5);
    s.number("track_m", config.chair.track_m, 0.2, 1.5);
    s.integer("encoder_ticks_per_rev", config.chair.encoder_ticks_per_rev, 16, 1 << 20);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    LimitsConfig& l = config.limits;
    Section s(table("limits"), "limits");
    s.number("forward_speed_mps", l.forward_speed_mps, 0.1, 3.0);
    s.number("reverse_speed_mps", l.reverse_speed_mps, 0.05, 3.0);
    s.number("wheel_speed_radps", l.wheel_speed_radps, 1.0, 32.0);
    s.number("yaw_rate_radps", l.yaw_rate_radps, 0.1, 6.0);
    s.number("accel_mps2", l.accel_mps2, 0.05, 50.0);
    s.number("yaw_accel_radps2", l.yaw_accel_radps2, 0.05, 100.0);
    s.number("jerk_mps3", l.jerk_mps3, 0.0, 1000.0);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    ConstraintConfig& c = config.constraint;
    Section s(table("constraint"), "constraint");
    s.choice(
        "model", c.model,
        std::array{ConstraintModel::ball, ConstraintModel::ellipse, ConstraintModel::asymmetric,
                   ConstraintModel::wheel_speed, ConstraintModel::wheelchair});
    s.number("ball_radius", c.ball_radius, 0.05, 10.0);
    s.number("ellipse_speed_mps", c.ellipse_speed_mps, 0.05, 10.0);
    s.number("ellipse_yaw_rate_radps", c.ellipse_yaw_rate_radps, 0.05, 10.0);
    s.number("p_norm", c.p_norm, 2.0, 64.0);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    ControllerConfig& c = config.controller;
    Section s(table("controller"), "controller");
    s.choice("type", c.type,
             std::array{ControllerType::proposed, ControllerType::norm_constrained,
                        ControllerType::scaled_sontag});
    s.number("c_gain", c.c_gain, 1e-6, 1000.0);
    s.number("q_pos", c.q_pos, 1e-6, 100.0);
    s.number("q_head", c.q_head, 1e-6, 100.0);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    Section s(table("trajectory"), "trajectory");
    read_trajectory(s, config.trajectory);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    LoopConfig& l = config.loop;
    Section s(table("loop"), "loop");
    s.integer("period_ms", l.period_ms, 1, 100);
    s.integer("rt_priority", l.rt_priority, 1, 99);
    s.integer("cpu", l.cpu, -1, 1023);
    s.integer("status_period_ms", l.status_period_ms, 1, 10000);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    Section s(table("can"), "can");
    s.string("interface", config.can.interface);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    TimeoutConfig& t = config.timeouts;
    Section s(table("timeouts"), "timeouts");
    s.integer("odometry_ms", t.odometry_ms, 1, 1000);
    s.integer("odometry_fault_ms", t.odometry_fault_ms, 1, 10000);
    s.integer("drive_status_ms", t.drive_status_ms, 1, 10000);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  {
    SafetyConfig& f = config.safety;
    Section s(table("safety"), "safety");
    s.integer("e2e_max_bad_in_row", f.e2e_max_bad_in_row, 1, 14);
    s.integer("overruns_to_fault", f.overruns_to_fault, 1, 100000);
    s.number("max_error_norm", f.max_error_norm, 0.01, 100.0);
    s.number("alpha_max", f.alpha_max, 0.0, 1e6);
    s.number("reverse_heading_rad", f.reverse_heading_rad, 1.6, 3.1);
    s.integer("reverse_hold_ms", f.reverse_hold_ms, 0, 60000);
    s.finish();
    if (s.error()) return Unexpected(*s.error());
  }
  // [sim] belongs to the simulator: not read here.

  if (auto valid = validate_config(config); !valid) {
    return Unexpected(valid.error());
  }
  return config;
}

std::expected<void, tclf::Error> validate_config(const FirmwareConfig& config) {
  const LoopConfig& loop = config.loop;
  const TimeoutConfig& t = config.timeouts;
  // Cross-key rules, each naming both keys.
  if (loop.status_period_ms < loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "loop.status_period_ms = %d is shorter than loop.period_ms = %d",
                                  loop.status_period_ms, loop.period_ms));
  }
  if (t.odometry_ms < 2 * loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.odometry_ms = %d must be at least 2 loop periods "
                                  "(loop.period_ms = %d)",
                                  t.odometry_ms, loop.period_ms));
  }
  if (t.odometry_fault_ms <= t.odometry_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.odometry_fault_ms = %d must be longer than "
                                  "timeouts.odometry_ms = %d",
                                  t.odometry_fault_ms, t.odometry_ms));
  }
  if (t.drive_status_ms < 2 * loop.period_ms) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "timeouts.drive_status_ms = %d must be at least 2 loop periods "
                                  "(loop.period_ms = %d)",
                                  t.drive_status_ms, loop.period_ms));
  }
  const double wheel_top_mps = config.limits.wheel_speed_radps * config.chair.wheel_radius_m;
  if (config.limits.forward_speed_mps > wheel_top_mps * 1.0001) {
    return Unexpected(
        Error::make(ErrorCode::invalid_argument,
                    "limits.forward_speed_mps = %g exceeds what limits.wheel_speed_radps = %g on "
                    "chair.wheel_radius_m = %g allows (%g m/s)",
                    config.limits.forward_speed_mps, config.limits.wheel_speed_radps,
                    config.chair.wheel_radius_m, wheel_top_mps));
  }
  if (config.trajectory.type == TrajectoryType::waypoints && config.trajectory.waypoint_count < 2) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "trajectory.type = \"waypoints\" needs at least 2 waypoints"));
  }

  if (config.controller.type == ControllerType::norm_constrained &&
      config.constraint.model != ConstraintModel::ball) {
    return Unexpected(Error::make(ErrorCode::invalid_argument,
                                  "controller.type = \"norm_constrained\" (102)-(103) is defined "
                                  "for the ball only; constraint.model = \"%s\" needs \"proposed\" "
                                  "or \"scaled_sontag\"",
                                  to_string(config.constraint.model)));
  }
  auto trajectory = make_trajectory(config.trajectory);
  if (!trajectory) {
    return Unexpected(
        Error::make(trajectory.error().code, "trajectory: %s", trajectory.error().text.data()));
  }
  auto constraint = make_constraint(config);
  if (!constraint) {
    return Unexpected(
        Error::make(constraint.error().code, "constraint: %s", constraint.error().text.data()));
  }
  // Assumption 2: u_r(t) inside U (with a margin) along the whole trajectory, u1r > 0.
  std::expected<void, Error> assumption2 = std::visit(
      [](const auto& traj, const auto& u) {
        return validate_reference(traj, u, /*gamma_mps=*/1e-3, /*margin=*/0.01, /*dt_s=*/0.01);
      },
      *trajectory, *constraint);
  if (!assumption2) {
    return Unexpected(Error::make(ErrorCode::assumption_violated,
                                  "trajectory (type \"%s\") against constraint.model = \"%s\" "
                                  "(Assumption 2): %s",
                                  to_string(config.trajectory.type),
                                  to_string(config.constraint.model),
                                  assumption2.error().text.data()));
  }
  // The TCLF is local in the heading error: a start facing backwards converges to reverse
  // tracking (NOTES.md). Refuse it at load time.
  const Reference<3, 2> start = reference_at(*trajectory, 0.0);
  const double e3 = std::remainder(config.trajectory.initial_pose[2] - start.x_d(2), 2.0 * kPi);
  if (std::abs(e3) >= config.safety.reverse_heading_rad) {
    return Unexpected(Error::make(
        ErrorCode::assumption_violated,
        "trajectory.initial_pose heading error |e3| = %.3f rad is at or above "
        "safety.reverse_heading_rad = %.3f: the chair would track the path in reverse; turn it "
        "around first",
        std::abs(e3), config.safety.reverse_heading_rad));
  }
  return {};
}

std::expected<FirmwareConfig, tclf::Error> load_config(const char* path) {
  std::FILE* file = std::fopen(path, "rb");
  if (file == nullptr) {
    return Unexpected(
        Error::make(ErrorCode::io, "cannot open config file %s: %s", path, std::strerror(errno)));
  }
  std::string text;
  char buffer[4096];
  std::size_t n = 0;
  while ((n = std::fread(buffer, 1, sizeof buffer, file)) > 0) {
    text.append(buffer, n);
    if (text.size() > (1u << 20)) {
      std::fclose(file);
      return Unexpected(Error::make(ErrorCode::parse, "config file %s is larger than 1 MiB", path));
    }
  }
  std::fclose(file);
  auto config = parse_config(text);
  if (!config) {
    return Unexpected(Error::make(config.error().code, "%s: %s", path, config.error().text.data()));
  }
  return config;
}

}  // namespace tclf::firmware
