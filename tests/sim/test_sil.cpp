// SIL: the firmware's ControlLoop against the simulated wheelchair, lock-step on the virtual bus.
// Determinism (two runs, identical files), and the two demo scenarios: the constraint holds on
// every command decoded from the bus, and the tracking error converges.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include "tclf/sil/sil_runner.hpp"

namespace tclf::sil {
namespace {

std::string deploy(const char* name) {
  return std::string(TCLF_SOURCE_DIR) + "/firmware/deploy/" + name;
}

std::string make_temp_dir() {
  char dir[] = "/tmp/tclf-sil-test.XXXXXX";
  EXPECT_NE(mkdtemp(dir), nullptr);
  return dir;
}

std::string slurp(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

SilSummary run(const std::string& config, const std::string& out_dir = {}) {
  SilOptions options;
  options.config_path = config;
  options.out_dir = out_dir;
  options.quiet = true;
  auto summary = run_scenario(options);
  EXPECT_TRUE(summary.has_value()) << (summary ? "" : summary.error().message());
  return summary ? *summary : SilSummary{};
}

TEST(Sil, TwoRunsWriteIdenticalFiles) {
  const std::string a = make_temp_dir();
  const std::string b = make_temp_dir();
  run(deploy("wheelchair.toml"), a);
  run(deploy("wheelchair.toml"), b);
  const std::string csv = slurp(a + "/wheelchair.csv");
  EXPECT_GT(csv.size(), 100000u);
  EXPECT_EQ(csv, slurp(b + "/wheelchair.csv"));
  EXPECT_EQ(slurp(a + "/wheelchair.json"), slurp(b + "/wheelchair.json"));
  std::filesystem::remove_all(a);
  std::filesystem::remove_all(b);
}

TEST(Sil, PaperScenarioStaysInsideTheBallAndConverges) {
  const SilSummary s = run(deploy("paper.toml"));
  EXPECT_EQ(s.violating_cycles, 0u);
  EXPECT_LE(s.max_constraint_value, 0.0);
  EXPECT_GT(s.command_frames, 2000u);
  EXPECT_GE(s.tracking_cycles, 1990u);   // the whole 20 s circle
  EXPECT_GT(s.initial_error_norm, 3.0);  // e(0) = (−3, −2, π/3)
  EXPECT_LT(s.final_error_norm, 0.02);
  EXPECT_LT(s.final_true_error_norm, 0.02);
  EXPECT_EQ(s.final_state, "IDLE");
  EXPECT_EQ(s.drive_over_limit, 0u);
}

TEST(Sil, WheelchairScenarioStaysInsideTheLimitsAndConverges) {
  const SilSummary s = run(deploy("wheelchair.toml"));
  EXPECT_EQ(s.violating_cycles, 0u);
  EXPECT_LE(s.max_constraint_value, 0.0);
  EXPECT_GE(s.tracking_cycles, 3100u);
  EXPECT_LT(s.final_error_norm, 0.2 * s.initial_error_norm);
  EXPECT_LT(s.final_true_error_norm, 0.05);
  EXPECT_EQ(s.final_state, "IDLE");
  EXPECT_EQ(s.drive_over_limit, 0u);
}

// The drive goes silent mid-run: the controller stops the chair and latches FAULT, still
// within the constraint.
TEST(Sil, SilentDriveLeadsToFault) {
  const std::string dir = make_temp_dir();
  const std::string config = dir + "/silent.toml";
  std::ofstream(config) << slurp(deploy("wheelchair.toml"))
                        << "\nfaults = [{ at_s = 5.0, kind = \"stop_sending\", duration_s = 0 }]\n";
  const SilSummary s = run(config);
  EXPECT_EQ(s.final_state, "FAULT");
  EXPECT_EQ(s.violating_cycles, 0u);
  EXPECT_LT(s.tracking_cycles, 500u);
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace tclf::sil
