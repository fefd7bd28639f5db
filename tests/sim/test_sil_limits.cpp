// SIL, scenario wheelchair_limits (firmware/deploy/wheelchair_limits.toml): the chair's limits
// bind (commands on the boundary of U) and every command is still inside U; the drive-lag
// predictor ([controller] motor_lag_s, lag_predictor.hpp) cuts the error the simulated 50 ms motor
// lag leaves, and keeps the constraint.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tclf/sil/sil_runner.hpp"

namespace tclf::sil {
namespace {

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const std::string kLimits =
    std::string(TCLF_SOURCE_DIR) + "/firmware/deploy/wheelchair_limits.toml";

// wheelchair_limits.toml with one line replaced.
std::string variant(const std::string& name, const std::string& line, const std::string& with) {
  std::string text = slurp(kLimits);
  const std::size_t at = text.find(line + "\n");
  EXPECT_NE(at, std::string::npos) << line;
  if (at != std::string::npos) text.replace(at, line.size(), with);
  const std::string path = ::testing::TempDir() + "tclf_" + name + ".toml";
  std::ofstream(path) << text;
  return path;
}

SilSummary run(const std::string& config) {
  SilOptions options;
  options.config_path = config;
  options.quiet = true;
  auto summary = run_scenario(options);
  EXPECT_TRUE(summary.has_value()) << (summary ? "" : summary.error().message());
  return summary ? *summary : SilSummary{};
}

TEST(SilLimits, TheLimitsBindAndEveryCommandStaysInsideU) {
  const SilSummary s = run(kLimits);
  EXPECT_EQ(s.violating_cycles, 0u);
  EXPECT_LE(s.max_constraint_value, 0.0);
  EXPECT_GT(s.max_constraint_value, -0.02);  // on the boundary, not merely near it
  EXPECT_GT(s.near_boundary_cycles, 50u);    // for a visible part of the run (> 0.5 s)
  EXPECT_EQ(s.drive_over_limit, 0u);
  EXPECT_EQ(s.final_state, "IDLE");
  EXPECT_LT(s.late_max_position_error_m, 0.2);
}

TEST(SilLimits, LagPredictorCutsTheLagErrorAndKeepsTheConstraint) {
  const SilSummary on = run(kLimits);  // motor_lag_s = 0.05, the drive's lag
  const SilSummary off =
      run(variant("limits_no_predictor", "motor_lag_s = 0.05", "motor_lag_s = 0"));
  const SilSummary no_lag =
      run(variant("limits_no_lag", "motor_time_constant_s = 0.05", "motor_time_constant_s = 0"));
  for (const SilSummary* s : {&on, &off, &no_lag}) {
    EXPECT_EQ(s->violating_cycles, 0u);
    EXPECT_LE(s->max_constraint_value, 0.0);
    EXPECT_EQ(s->final_state, "IDLE");
  }
  // Without the predictor the lag leaves centimetres behind; with it, about what a lag-free
  // drive leaves (the 10 ms sampling): less than a third of the uncompensated error.
  EXPECT_GT(off.late_mean_position_error_m, 0.02);
  EXPECT_LT(on.late_mean_position_error_m, off.late_mean_position_error_m / 3.0)
      << "on " << on.late_mean_position_error_m << " m, off " << off.late_mean_position_error_m
      << " m";
  EXPECT_LT(on.late_max_position_error_m, off.late_max_position_error_m / 2.0);
  EXPECT_LT(on.late_mean_position_error_m, 1.5 * no_lag.late_mean_position_error_m);
}

}  // namespace
}  // namespace tclf::sil
