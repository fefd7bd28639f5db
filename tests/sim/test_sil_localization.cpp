// SIL, scenario localized (firmware/deploy/localized.toml): five laps of the eight on odometry
// that is 2 % / 1 % wrong per wheel. Without corrections the chair ends far off the reference;
// with the simulated localizer's (5 Hz, 150 ms late) it ends within a few centimetres, every
// command inside U.
#include <gtest/gtest.h>

#include <string>

#include "tclf/sil/sil_runner.hpp"

namespace tclf::sil {
namespace {

const std::string kLocalized = std::string(TCLF_SOURCE_DIR) + "/firmware/deploy/localized.toml";

SilSummary run(bool localizer) {
  SilOptions options;
  options.config_path = kLocalized;
  options.quiet = true;
  options.localizer = localizer;
  auto summary = run_scenario(options);
  EXPECT_TRUE(summary.has_value()) << (summary ? "" : summary.error().message());
  return summary ? *summary : SilSummary{};
}

TEST(SilLocalization, WithoutCorrectionsTheOdometryDriftsFarOff) {
  const SilSummary s = run(false);
  EXPECT_EQ(s.corrections_sent, 0U);
  EXPECT_GT(s.final_position_error_m, 0.5);
  EXPECT_GT(s.late_max_position_error_m, 1.0);
  EXPECT_EQ(s.final_state, "IDLE");
}

TEST(SilLocalization, CorrectionsKeepTheChairOnTheReference) {
  const SilSummary s = run(true);
  EXPECT_EQ(s.final_state, "IDLE");
  EXPECT_GT(s.tracking_cycles, 15'000U);  // the whole mission, no stop on the way
  EXPECT_LT(s.final_position_error_m, 0.05);
  EXPECT_LT(s.final_estimate_error_m, 0.05);
  EXPECT_LT(s.late_max_position_error_m, 0.1);
  EXPECT_GT(s.corrections_accepted, 700U);
  // The one stamped before the enable's odometry reset is refused (too old for the new history).
  EXPECT_LE(s.corrections_refused, 2U);
  EXPECT_EQ(s.violating_cycles, 0U);
  EXPECT_LE(s.max_constraint_value, 0.0);
}

}  // namespace
}  // namespace tclf::sil
