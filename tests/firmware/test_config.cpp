#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <string>
#include <string_view>
#include <variant>

#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/config_schema.hpp"

namespace tclf::firmware {
namespace {

// A complete, valid file; tests replace one line to make it bad.
const std::string kValid = R"(
[chair]
wheel_radius_m = 0.1325
track_m = 0.496
encoder_ticks_per_rev = 4096
[limits]
forward_speed_mps = 1.667
reverse_speed_mps = 0.556
wheel_speed_radps = 12.6
yaw_rate_radps = 1.5
accel_mps2 = 1.0
yaw_accel_radps2 = 3.0
jerk_mps3 = 0
[constraint]
model = "asymmetric"
[controller]
type = "proposed"
c_gain = 1.0
[trajectory]
type = "circle"
radius_m = 2.0
angular_rate_radps = 0.25
duration_s = 20.0
initial_pose = [0.0, -2.0, 0.0]
[loop]
period_ms = 10
[can]
interface = "vcan0"
[timeouts]
odometry_ms = 30
[safety]
e2e_max_bad_in_row = 5
[sim]
anything = "goes here"
)";

std::string with(std::string text, std::string_view from, std::string_view to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  text.replace(pos, from.size(), to);
  return text;
}
std::string with(std::string_view from, std::string_view to) { return with(kValid, from, to); }

// The message without its position ("config:LINE:COLUMN: " or "config: ").
std::string error_of(const std::string& text) {
  auto config = parse_config(text);
  EXPECT_FALSE(config.has_value());
  if (config) return {};
  const std::string message(config.error().message());
  const std::size_t colon_space = message.find(": ");
  EXPECT_EQ(message.rfind("config:", 0), 0U) << message;
  return colon_space == std::string::npos ? message : message.substr(colon_space + 2);
}

TEST(Config, ValidFileLoadsWithItsValues) {
  auto config = parse_config(kValid);
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_DOUBLE_EQ(config->chair.wheel_radius_m, 0.1325);
  EXPECT_EQ(config->constraint.model, ConstraintModel::asymmetric);
  EXPECT_EQ(config->trajectory.type, TrajectoryType::circle);
  EXPECT_DOUBLE_EQ(config->trajectory.initial_pose[1], -2.0);
  EXPECT_STREQ(config->can.interface_name(), "vcan0");
}

TEST(Config, EmptyFileGivesTheDefaultsAndTheyAreValid) {
  auto config = parse_config("");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->loop.period_ms, 10);
}

TEST(Config, OutOfRangeNumberNamesKeyValueAndRange) {
  EXPECT_EQ(error_of(with("forward_speed_mps = 1.667", "forward_speed_mps = 9")),
            "limits.forward_speed_mps = 9 is outside [0.1, 3]");
}

TEST(Config, OutOfRangeIntegerNamesKeyValueAndRange) {
  EXPECT_EQ(error_of(with("period_ms = 10", "period_ms = 0")),
            "loop.period_ms = 0 is outside [1, 100]");
}

TEST(Config, WrongTypeIsRejected) {
  EXPECT_NE(error_of(with("track_m = 0.496", "track_m = \"wide\""))
                .find("chair.track_m must be a number"),
            std::string::npos);
  EXPECT_NE(error_of(with("period_ms = 10", "period_ms = 10.5")).find("must be an integer"),
            std::string::npos);
}

TEST(Config, NotANumberIsRejected) {
  EXPECT_NE(error_of(with("c_gain = 1.0", "c_gain = nan")).find("controller.c_gain = nan"),
            std::string::npos);
  EXPECT_NE(error_of(with("c_gain = 1.0", "c_gain = inf")).find("controller.c_gain = inf"),
            std::string::npos);
}

TEST(Config, UnknownKeyIsRejected) {
  const std::string error = error_of(with("track_m = 0.496", "track_m = 0.496\ntrack_width = 1"));
  EXPECT_NE(error.find("unknown key chair.track_width"), std::string::npos) << error;
}

TEST(Config, UnknownTableIsRejected) {
  const std::string error = error_of(kValid + "\n[motors]\ngain = 1\n");
  EXPECT_NE(error.find("[motors]"), std::string::npos) << error;
}

TEST(Config, SimTableIsIgnored) { EXPECT_TRUE(parse_config(kValid + "\n").has_value()); }

TEST(Config, UnknownChoiceListsTheAllowedValues) {
  const std::string error = error_of(with("model = \"asymmetric\"", "model = \"square\""));
  EXPECT_NE(error.find("constraint.model = \"square\" is not one of"), std::string::npos) << error;
  EXPECT_NE(error.find("\"wheelchair\""), std::string::npos) << error;
}

TEST(Config, SyntaxErrorGivesTheLineAndColumn) {
  const ConfigCheck check =
      check_config_text("[chair]\nwheel_radius_m = = 1\n", "chair.toml", ConfigUse::library);
  ASSERT_EQ(check.errors.size(), 1U);
  EXPECT_EQ(check.errors[0].rfind("chair.toml:2:18: TOML syntax error", 0), 0U) << check.errors[0];
}

// [sil] is the SIL's scripted client (tools/sil): the controller accepts the file and reads
// nothing from it, whatever it holds, as it does [sim].
TEST(Config, TheSilTableIsLeftToTheSil) {
  const ConfigCheck check = check_config_text(
      "[chair]\ntrack_m = 0.5\n[sil]\nduration_s = 9\n[[sil.request]]\nat_s = 1\nanything = 2\n",
      "chair.toml", ConfigUse::library);
  ASSERT_TRUE(check.config.has_value()) << (check.errors.empty() ? "" : check.errors[0]);
  EXPECT_DOUBLE_EQ(check.config->chair.track_m, 0.5);
}

TEST(Config, EveryKeyErrorIsReportedAtOnceWithFileLineAndColumn) {
  const ConfigCheck check = check_config_text(
      "[chair]\nwheel_radius_m = 9\ntrack_mm = 1\n[loop]\nperiod_ms = \"ten\"\n[wheels]\n",
      "chair.toml", ConfigUse::library);
  EXPECT_FALSE(check.config.has_value());
  ASSERT_EQ(check.errors.size(), 4U);
  EXPECT_EQ(check.errors[0].rfind("chair.toml:2:18: chair.wheel_radius_m = 9 is outside", 0), 0U)
      << check.errors[0];
  EXPECT_EQ(check.errors[1].rfind("chair.toml:3:12: unknown key chair.track_mm", 0), 0U)
      << check.errors[1];
  EXPECT_EQ(check.errors[2].rfind("chair.toml:5:13: loop.period_ms must be an integer", 0), 0U)
      << check.errors[2];
  EXPECT_EQ(check.errors[3].rfind("chair.toml:6:1: unknown top-level key or table [wheels]", 0), 0U)
      << check.errors[3];
  // The library entry point gives the first and the count of the others.
  auto config = parse_config(
      "[chair]\nwheel_radius_m = 9\ntrack_mm = 1\n[loop]\nperiod_ms = \"ten\"\n[wheels]\n");
  ASSERT_FALSE(config.has_value());
  EXPECT_NE(config.error().message().find("(and 3 more errors)"), std::string::npos)
      << config.error().message();
}

TEST(Config, ADeploymentConfigMustStateTheChairTheLimitsTheDrivesAndTheBus) {
  // Only [safety]: valid for a library caller (all defaults), refused for the chair.
  const std::string text = "[safety]\nregion = \"uncertified\"\n";
  EXPECT_TRUE(check_config_text(text, "c.toml", ConfigUse::library).config.has_value());
  const ConfigCheck check = check_config_text(text, "c.toml", ConfigUse::deployment);
  EXPECT_FALSE(check.config.has_value());
  ASSERT_EQ(check.errors.size(), 4U);
  EXPECT_EQ(check.errors[0].rfind("c.toml: missing required table [chair]", 0), 0U);
  EXPECT_EQ(check.errors[1].rfind("c.toml: missing required table [limits]", 0), 0U);
  EXPECT_EQ(check.errors[2].rfind("c.toml: missing required table [drive]", 0), 0U);
  EXPECT_EQ(check.errors[3].rfind("c.toml: missing required key can.interface", 0), 0U)
      << check.errors[3];
  // The shipped configs state all of them.
  for (const char* name :
       {"/wheelchair.toml", "/wheelchair_limits.toml", "/paper.toml", "/mission.toml"}) {
    const ConfigCheck shipped =
        check_config_file((std::string(TCLF_DEPLOY_DIR) + name).c_str(), ConfigUse::deployment);
    EXPECT_TRUE(shipped.config.has_value()) << (shipped.errors.empty() ? "" : shipped.errors[0]);
    EXPECT_TRUE(shipped.defaulted.empty()) << shipped.defaulted.front();
  }
}

TEST(Config, KeysTheChairShouldStateAreListedWhenLeftToTheirDefault) {
  const ConfigCheck check =
      check_config_text("[chair]\nwheel_radius_m = 0.15\n[safety]\nregion = \"uncertified\"\n",
                        "c.toml", ConfigUse::library);
  ASSERT_TRUE(check.config.has_value());
  const auto listed = [&](const std::string& key) {
    for (const std::string& d : check.defaulted) {
      if (d.rfind("c.toml: " + key + " = ", 0) == 0) return true;
    }
    return false;
  };
  EXPECT_FALSE(listed("chair.wheel_radius_m"));  // stated
  EXPECT_TRUE(listed("chair.track_m"));
  EXPECT_TRUE(listed("limits.wheel_speed_radps"));
  EXPECT_TRUE(listed("can.interface"));
  EXPECT_TRUE(listed("drive.profile"));
  EXPECT_FALSE(listed("drive.gear_ratio"));      // the native profile has no gear
  EXPECT_FALSE(listed("loop.period_ms"));        // usually defaulted
  EXPECT_FALSE(listed("controller.c_gain"));     // usually defaulted
  EXPECT_FALSE(listed("drive.sdo_timeout_ms"));  // usually defaulted
}

TEST(Config, InconsistentTimeoutsAreRejected) {
  const std::string error =
      error_of(with("odometry_ms = 30", "odometry_ms = 30\nodometry_fault_ms = 20"));
  EXPECT_NE(error.find("timeouts.odometry_fault_ms = 20"), std::string::npos) << error;
}

TEST(Config, TrajectoryOutsideTheLimitsViolatesAssumption2) {
  // 3 m radius at 0.8 rad/s = 2.4 m/s, beyond the 1.667 m/s forward limit.
  const std::string error =
      error_of(with("angular_rate_radps = 0.25", "angular_rate_radps = 0.8\nradius_m = 3.0")
                   .replace(kValid.find("radius_m = 2.0"), 14, "              "));
  EXPECT_NE(error.find("Assumption 2"), std::string::npos) << error;
}

TEST(Config, StartFacingBackwardsIsRejected) {
  const std::string error =
      error_of(with("initial_pose = [0.0, -2.0, 0.0]", "initial_pose = [0.0, -2.0, 3.0]"));
  EXPECT_NE(error.find("reverse"), std::string::npos) << error;
}

TEST(Config, BadInitialPoseShapeIsRejected) {
  const std::string error =
      error_of(with("initial_pose = [0.0, -2.0, 0.0]", "initial_pose = [0.0, -2.0]"));
  EXPECT_NE(error.find("trajectory.initial_pose must be an array of 3 numbers"), std::string::npos)
      << error;
}

TEST(Config, WaypointsNeedAtLeastTwoPoints) {
  const std::string error = error_of(with("type = \"circle\"", "type = \"waypoints\""));
  EXPECT_NE(error.find("waypoints"), std::string::npos) << error;
}

TEST(Config, WaypointTrajectoryLoads) {
  auto config = parse_config(with("type = \"circle\"",
                                  "type = \"waypoints\"\nwaypoints = [[0, 0, 0], [5, 2, 0], "
                                  "[10, 4, 1]]")
                                 .replace(kValid.find("initial_pose"), 0, ""));
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->trajectory.waypoint_count, 3u);
}

TEST(Config, NormConstrainedNeedsTheBall) {
  const std::string error = error_of(with("type = \"proposed\"", "type = \"norm_constrained\""));
  EXPECT_NE(error.find("ball only"), std::string::npos) << error;
}

TEST(Config, WheelSpeedTooLowForTheForwardLimitIsRejected) {
  const std::string error = error_of(with("wheel_speed_radps = 12.6", "wheel_speed_radps = 5"));
  EXPECT_NE(error.find("limits.forward_speed_mps = 1.667 exceeds"), std::string::npos) << error;
}

TEST(Config, TooLongInterfaceNameIsRejected) {
  const std::string error =
      error_of(with("interface = \"vcan0\"", "interface = \"averyveryverylongname\""));
  EXPECT_NE(error.find("can.interface"), std::string::npos) << error;
  CanConfig can;
  EXPECT_FALSE(set_can_interface(can, "averyveryverylongname").has_value());
  EXPECT_TRUE(set_can_interface(can, "can1").has_value());
  EXPECT_STREQ(can.interface_name(), "can1");
}

TEST(Config, MissingFileSaysWhich) {
  auto config = load_config("/nonexistent/tclf.toml");
  ASSERT_FALSE(config.has_value());
  EXPECT_NE(config.error().message().find("/nonexistent/tclf.toml"), std::string::npos);
}

TEST(Config, DeployedPaperConfigLoadsAndValidates) {
  auto config = load_config(TCLF_DEPLOY_DIR "/paper.toml");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->constraint.model, ConstraintModel::ball);
  EXPECT_DOUBLE_EQ(config->constraint.ball_radius, 6.0);
  EXPECT_EQ(config->trajectory.type, TrajectoryType::circle);
}

TEST(Config, DeployedWheelchairConfigLoadsAndValidates) {
  auto config = load_config(TCLF_DEPLOY_DIR "/wheelchair.toml");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->constraint.model, ConstraintModel::wheelchair);
  EXPECT_EQ(config->trajectory.type, TrajectoryType::lemniscate);
}

TEST(Build, WheelchairIsTheAsymmetricLimitsIntersectedWithTheWheelSpeedLimit) {
  auto config = parse_config(with("model = \"asymmetric\"", "model = \"wheelchair\""));
  ASSERT_TRUE(config.has_value()) << config.error().message();
  auto u = make_constraint(*config);
  ASSERT_TRUE(u.has_value());
  ASSERT_TRUE(std::holds_alternative<WheelchairU>(*u));
  const Vec<3> x = Vec<3>::Zero();
  // Inside the ellipse (23) but over the wheel limit: 1.55 + 0.248·0.6 = 1.70 m/s > 1.67 m/s.
  const Vec<2> fast_turn(1.55, 0.6);
  const AsymmetricU ellipse{1.667, 0.556, 1.5};
  ASSERT_LT(ellipse.G(x, fast_turn), 0.0);
  EXPECT_GT(constraint_value(*u, x, fast_turn), 0.0);
  // Inside the wheel limit but outside the ellipse (reverse beyond 0.556 m/s).
  EXPECT_GT(constraint_value(*u, x, Vec<2>(-0.7, 0.0)), 0.0);
  EXPECT_LT(constraint_value(*u, x, Vec<2>(1.0, 0.3)), 0.0);
}

TEST(Config, WheelchairTrajectoryOverTheWheelLimitFailsAssumption2) {
  // A wide circle at 1.62 m/s: inside the ellipse (23), but straight-ahead the p-norm inner set
  // of the wheel limit allows only 2^(−1/16) · 1.67 = 1.60 m/s.
  const std::string text = with("radius_m = 2.0\nangular_rate_radps = 0.25",
                                "radius_m = 20.0\nangular_rate_radps = 0.081");
  ASSERT_TRUE(parse_config(text).has_value()) << error_of(text);  // fine for "asymmetric"
  const std::string error =
      error_of(with(text, "model = \"asymmetric\"", "model = \"wheelchair\""));
  EXPECT_NE(error.find("Assumption 2"), std::string::npos) << error;
  EXPECT_NE(error.find("\"wheelchair\""), std::string::npos) << error;
}

TEST(Config, WheelchairWithNormConstrainedIsAClearError) {
  const std::string error = error_of(with(with("model = \"asymmetric\"", "model = \"wheelchair\""),
                                          "type = \"proposed\"", "type = \"norm_constrained\""));
  EXPECT_NE(error.find("ball only"), std::string::npos) << error;
  EXPECT_NE(error.find("\"wheelchair\""), std::string::npos) << error;
}

TEST(Build, WheelSpeedsRoundTrip) {
  const DifferentialDriveGeometry chair = geometry_of(FirmwareConfig{});
  const WheelSpeeds w = wheel_speeds_from(chair, Vec<2>(1.0, 0.5));
  const Vec<2> u = body_velocity_from(chair, w);
  EXPECT_NEAR(u(0), 1.0, 1e-12);
  EXPECT_NEAR(u(1), 0.5, 1e-12);
  EXPECT_GT(w.right_radps, w.left_radps);
}

// Issue 9, defect 4: a config built in code gets the parser's range checks.
std::string validation_error(const FirmwareConfig& config) {
  const auto valid = validate_config(config);
  EXPECT_FALSE(valid.has_value());
  return valid ? std::string() : std::string(valid.error().message());
}

TEST(ValidateConfig, CodeBuiltZeroPeriodIsRejected) {
  FirmwareConfig config;
  config.loop.period_ms = 0;  // run()'s catch-up loop would never end
  EXPECT_EQ(validation_error(config), "loop.period_ms = 0 is outside [1, 100]");
  config.loop.period_ms = -5;
  EXPECT_EQ(validation_error(config), "loop.period_ms = -5 is outside [1, 100]");
}

TEST(ValidateConfig, CodeBuiltZeroAccelerationLimitIsRejected) {
  FirmwareConfig config;
  config.limits.accel_mps2 = 0.0;  // infinite ramp time, cast to int64
  EXPECT_EQ(validation_error(config), "limits.accel_mps2 = 0 is outside [0.05, 50]");
  config = FirmwareConfig{};
  config.limits.yaw_accel_radps2 = 0.0;
  EXPECT_EQ(validation_error(config), "limits.yaw_accel_radps2 = 0 is outside [0.05, 100]");
}

TEST(ValidateConfig, CodeBuiltNotANumberIsRejected) {
  FirmwareConfig config;
  config.controller.c_gain = std::nan("");
  EXPECT_NE(validation_error(config).find("controller.c_gain = nan"), std::string::npos);
}

// Every number and integer row: just outside its range, in code and in a file, gives the same
// message (one set of ranges, one wording).
TEST(ValidateConfig, EveryRowRejectsTheSameValuesWithTheSameMessageAsTheParser) {
  int rows = 0;
  for (const ConfigKey& row : config_schema()) {
    if (row.type != KeyType::number && row.type != KeyType::integer) continue;
    for (const double bad : {row.min - 1.0, row.max + 1.0}) {
      FirmwareConfig config;
      char text[160];
      if (row.type == KeyType::number) {
        *row.number_at(config) = bad;
        std::snprintf(text, sizeof text, "[%s]\n%s = %.17g\n", row.section, row.key, bad);
      } else {
        *row.integer_at(config) = static_cast<std::int32_t>(bad);
        std::snprintf(text, sizeof text, "[%s]\n%s = %lld\n", row.section, row.key,
                      static_cast<long long>(bad));
      }
      const std::string in_code = validation_error(config);
      EXPECT_EQ(in_code, error_of(text)) << row.section << "." << row.key;
      EXPECT_NE(in_code.find(std::string(row.section) + "." + row.key), std::string::npos);
      EXPECT_NE(in_code.find("is outside ["), std::string::npos) << in_code;
    }
    ++rows;
  }
  EXPECT_GE(rows, 40);
}

TEST(ValidateConfig, DefaultsAreInsideEveryRange) {
  EXPECT_TRUE(validate_config(FirmwareConfig{}).has_value());
}

TEST(ValidateConfig, BadInterfaceNameAndInitialPoseInCodeAreRejected) {
  FirmwareConfig config;
  config.can.interface.fill('x');  // no NUL: too long
  EXPECT_NE(validation_error(config).find("can.interface must be 1 to 15"), std::string::npos);
  config = FirmwareConfig{};
  config.trajectory.initial_pose[2] = INFINITY;
  EXPECT_NE(validation_error(config).find("trajectory.initial_pose[2] = inf"), std::string::npos);
}

TEST(Config, E2eWindowRuleKeysAreReadAndChecked) {
  auto config = parse_config(with("e2e_max_bad_in_row = 5",
                                  "e2e_max_bad_in_row = 5\ne2e_window_bad = 4\n"
                                  "e2e_window_frames = 12"));
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->safety.e2e_window_bad, 4);
  EXPECT_EQ(config->safety.e2e_window_frames, 12);
  EXPECT_NE(error_of(with("e2e_max_bad_in_row = 5", "e2e_window_bad = 8\ne2e_window_frames = 4"))
                .find("safety.e2e_window_bad = 8 is more than safety.e2e_window_frames = 4"),
            std::string::npos);
  EXPECT_EQ(error_of(with("e2e_max_bad_in_row = 5", "e2e_window_frames = 65")),
            "safety.e2e_window_frames = 65 is outside [2, 64]");
}

TEST(Config, SolverIterationBudgetIsReadAndChecked) {
  auto config = parse_config(with("c_gain = 1.0", "c_gain = 1.0\nsolver_max_iterations = 12"));
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->controller.solver_max_iterations, 12);
  EXPECT_EQ(proposed_params_of(config->controller).solver.max_iterations, 12);
  EXPECT_EQ(error_of(with("c_gain = 1.0", "solver_max_iterations = 0")),
            "controller.solver_max_iterations = 0 is outside [1, 200]");
}

TEST(Config, UncertifiedRegionMustNotClaimAnAlpha) {
  EXPECT_TRUE(parse_config(with("e2e_max_bad_in_row = 5", "region = \"uncertified\"")).has_value());
  EXPECT_NE(error_of(with("e2e_max_bad_in_row = 5", "region = \"uncertified\"\nalpha_max = 0.2"))
                .find("W unknown"),
            std::string::npos);
}

TEST(Config, MalformedCertificateIsRejected) {
  const std::string error =
      error_of(with("e2e_max_bad_in_row = 5", "certificate = { chair = \"12\" }"));
  EXPECT_NE(error.find("safety.certificate.chair = \"12\""), std::string::npos) << error;
  EXPECT_NE(error.find("tools/estimate-region --certify"), std::string::npos) << error;
}

TEST(Config, EnvelopeKeysAreReadAndEMustLieInsideU) {
  auto config = parse_config(kValid +
                             "[envelope]\nmode = \"uncertified\"\nv_min_mps = 0.15\n"
                             "v_max_mps = 0.9\nyaw_rate_max_radps = 0.7\naccel_max_mps2 = 0.4\n"
                             "decel_max_mps2 = 0.6\n");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->envelope.mode, EnvelopeMode::uncertified);
  const ReferenceEnvelope e = envelope_of(config->envelope);
  EXPECT_EQ(e.v_min_mps, 0.15);
  EXPECT_EQ(e.v_max_mps, 0.9);
  EXPECT_EQ(e.yaw_rate_max_radps, 0.7);
  EXPECT_EQ(e.accel_max_mps2, 0.4);
  EXPECT_EQ(e.decel_max_mps2, 0.6);
  // (1.6 m/s, 0.8 rad/s) leaves the asymmetric ellipse of the limits: refused, unless off.
  const std::string outside = kValid + "[envelope]\nmode = \"uncertified\"\nv_max_mps = 1.6\n";
  const std::string error = error_of(outside);
  EXPECT_NE(error.find("[envelope] against constraint.model = \"asymmetric\""), std::string::npos)
      << error;
  EXPECT_NE(error.find("lower v_max or yaw_rate_max"), std::string::npos) << error;
  EXPECT_TRUE(parse_config(kValid + "[envelope]\nmode = \"off\"\nv_max_mps = 1.6\n"));
  EXPECT_NE(
      error_of(kValid + "[envelope]\nmode = \"uncertified\"\nalpha_max = 0.2\n").find("W unknown"),
      std::string::npos);
  EXPECT_NE(error_of(kValid + "[envelope]\nmode = \"certified\"\nv_min_mps = 1.0\n")
                .find("0 < v_min < v_max"),
            std::string::npos);
}

TEST(Config, TheConfiguredTrajectoryInsideTheEnvelopeOrNot) {
  // The deployed eight (u1r <= 0.566 m/s) lies inside the wheelchair's E; the paper's circle
  // (1.57 m/s) does not, and the reason says so.
  auto wheelchair = load_config(TCLF_DEPLOY_DIR "/wheelchair.toml");
  ASSERT_TRUE(wheelchair.has_value()) << wheelchair.error().message();
  const auto inside = check_trajectory_in_envelope(*wheelchair);
  EXPECT_TRUE(inside.has_value()) << inside.error().message();
  auto paper = load_config(TCLF_DEPLOY_DIR "/paper.toml");
  ASSERT_TRUE(paper.has_value()) << paper.error().message();
  paper->envelope = wheelchair->envelope;
  const auto outside = check_trajectory_in_envelope(*paper);
  ASSERT_FALSE(outside.has_value());
  EXPECT_EQ(outside.error().reason, ReferenceReason::speed_above_envelope)
      << outside.error().message();
}

TEST(Schema, EveryRowHasAFieldDocAndKnownSection) {
  for (const ConfigKey& row : config_schema()) {
    EXPECT_NE(std::string_view(row.doc), "") << row.key;
    EXPECT_EQ(find_config_key(row.section, row.key), &row) << row.key << " is listed twice";
    switch (row.type) {
      case KeyType::number:
        EXPECT_NE(row.number_at, nullptr) << row.key;
        break;
      case KeyType::integer:
        EXPECT_NE(row.integer_at, nullptr) << row.key;
        break;
      case KeyType::choice:
        EXPECT_NE(row.choice_at, nullptr) << row.key;
        EXPECT_FALSE(row.choices.empty()) << row.key;
        break;
      default:
        break;
    }
  }
}

TEST(Config, OdriveKeysAreReadAndChecked) {
  const std::string drive =
      "[drive]\nprofile = \"odrive\"\nodrive_current_limit_a = 25.0\n"
      "odrive_endpoint_vel_limit = 400\nodrive_endpoints_fw_version = \"0.6.11\"\n"
      "odrive_endpoints_hw_version = \"4.4.58\"\n";
  auto config = parse_config(kValid + drive);
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->drive.odrive_current_limit_a, 25.0);
  EXPECT_EQ(config->drive.odrive_endpoint_vel_limit, 400);
  EXPECT_STREQ(config->drive.odrive_endpoints_fw_version.data(), "0.6.11");
  EXPECT_EQ(parse_dotted_version(config->drive.odrive_endpoints_hw_version.data()),
            (std::array<std::uint8_t, 3>{4, 4, 58}));
  EXPECT_NE(error_of(kValid + "[drive]\nodrive_current_limit_a = 200.0\n")
                .find("drive.odrive_current_limit_a = 200 is outside [1, 120]"),
            std::string::npos);
  // The rules between the odrive_* keys are the ODrive profile's (OdriveProfile::validate,
  // tests/drive/test_odrive_profile.cpp): the keys alone read.
  EXPECT_TRUE(
      parse_config(kValid + "[drive]\nprofile = \"odrive\"\nodrive_endpoint_vel_limit = 201\n")
          .has_value());
}

TEST(Config, DottedVersionsAreThreeBytes) {
  EXPECT_EQ(parse_dotted_version("0.6.10"), (std::array<std::uint8_t, 3>{0, 6, 10}));
  EXPECT_EQ(parse_dotted_version("255.0.1"), (std::array<std::uint8_t, 3>{255, 0, 1}));
  for (const char* bad :
       {"", "0.6", "0.6.10.1", "0.6.256", "0..1", "a.b.c", "0.6.10-rc1", ".6.1"}) {
    EXPECT_FALSE(parse_dotted_version(bad)) << bad;
  }
}

// read_config_text is the parser without the cross-key rules (bootstrap() validates once after
// it); check_config_text is the same with them.
TEST(ConfigCheck, ReadingLeavesTheCrossKeyRulesToValidation) {
  const std::string text = "[loop]\nperiod_ms = 10\nstatus_period_ms = 5\n";
  const ConfigCheck read = read_config_text(text, "c.toml", ConfigUse::library);
  ASSERT_TRUE(read.config.has_value());
  EXPECT_EQ(read.config->loop.status_period_ms, 5);
  const ConfigCheck checked = check_config_text(text, "c.toml", ConfigUse::library);
  ASSERT_FALSE(checked.config.has_value());
  ASSERT_EQ(checked.errors.size(), 1u);
  EXPECT_EQ(checked.errors[0],
            "c.toml: loop.status_period_ms = 5 is shorter than loop.period_ms = 10");
  // Key errors are the reader's: the same with or without the rules.
  const std::string bad = "[loop]\nperiod_ms = 0\n";
  EXPECT_EQ(read_config_text(bad, "c.toml", ConfigUse::library).errors,
            check_config_text(bad, "c.toml", ConfigUse::library).errors);
}

}  // namespace
}  // namespace tclf::firmware
