// SIL: the firmware's ControlLoop against the simulated wheelchair, lock-step on the virtual bus.
// Determinism (two runs, identical files), and the two demo scenarios: the constraint holds on
// every command decoded from the bus, and the tracking error converges.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "tclf/firmware/validated_config.hpp"
#include "tclf/protocol/protocol.hpp"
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

// --candump: every node's frames (drive, supervisor, controller) in candump -L form, time
// non-decreasing, one DriveCommand line per command the summary counted, identical across runs
// but for the random challenge (tclf-hil replay compares a real controller against it).
TEST(Sil, CandumpLogHoldsEveryNodesFramesDeterministically) {
  const std::string dir = make_temp_dir();
  SilSummary summaries[2];
  for (int i = 0; i < 2; ++i) {
    SilOptions options;
    options.config_path = deploy("wheelchair.toml");
    options.duration_s = 3.0;
    options.quiet = true;
    options.candump_path = dir + "/bus" + std::to_string(i) + ".log";
    auto summary = run_scenario(options);
    ASSERT_TRUE(summary.has_value()) << summary.error().message();
    summaries[i] = *summary;
  }
  // Identical but for the frames that carry the controller's freshness challenge, which is
  // random per start (ControllerStatus 0x200 and the enable that echoes it, 0x180).
  const auto id_of = [](protocol::MessageKind kind) { return protocol::message_info(kind).can_id; };
  using protocol::MessageKind;
  const unsigned status_id = id_of(MessageKind::controller_status);
  const unsigned supervisor_id = id_of(MessageKind::supervisor_command);
  std::vector<std::pair<double, unsigned>> frames[2];
  std::string kept[2];
  std::map<unsigned, std::uint64_t> count;
  for (int i = 0; i < 2; ++i) {
    std::istringstream lines(slurp(dir + "/bus" + std::to_string(i) + ".log"));
    for (std::string line; std::getline(lines, line);) {
      double t = 0.0;
      char iface[16] = {};
      unsigned id = 0;
      char data[17] = {};
      ASSERT_EQ(std::sscanf(line.c_str(), "(%lf) %15s %x#%16[0-9A-F]", &t, iface, &id, data), 4)
          << line;
      EXPECT_STREQ(iface, "vcan0");
      EXPECT_EQ(std::string(data).size(), 16u) << line;  // every tclf frame has 8 bytes
      if (!frames[i].empty()) {
        EXPECT_GE(t, frames[i].back().first) << line;
      }
      frames[i].emplace_back(t, id);
      if (i == 0) ++count[id];
      // Identical but for the frames that carry the controller's freshness challenge, which is
      // random per start (ControllerStatus and the enable that echoes it).
      if (id != status_id && id != supervisor_id) kept[i] += line + "\n";
    }
  }
  EXPECT_EQ(kept[0], kept[1]);
  EXPECT_EQ(frames[0], frames[1]);  // the same frames at the same times
  EXPECT_GT(frames[0].size(), 1000u);
  EXPECT_EQ(count[id_of(MessageKind::drive_command)], summaries[0].command_frames);
  EXPECT_GT(count[id_of(MessageKind::wheel_odometry)], 250u);  // 100 Hz
  EXPECT_GT(count[id_of(MessageKind::drive_status)], 120u);    // 50 Hz
  EXPECT_GE(count[supervisor_id], 1u);                         // the supervisor's enable
  EXPECT_GT(count[status_id], 20u);                            // ControllerStatus, 10 Hz
  const double last_t = frames[0].back().first;
  EXPECT_GT(last_t, 3.9);  // the simulated clock starts at 1 s
  std::filesystem::remove_all(dir);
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

// The SIL starts as tclf-controller does (firmware bootstrap()): a trajectory changed after its
// certificate of W was written is refused, with the section and the re-certify command, and
// nothing runs.
TEST(Sil, RefusesAStaleCertificateAsTheChairDoes) {
  const std::string dir = make_temp_dir();
  const std::string config = dir + "/stale.toml";
  std::string text = slurp(deploy("wheelchair.toml"));
  const std::size_t at = text.find("\nangular_rate_radps = ");
  ASSERT_NE(at, std::string::npos);
  text.replace(at + 1, text.find('\n', at + 1) - at - 1, "angular_rate_radps = 0.157");
  std::ofstream(config) << text;
  SilOptions options;
  options.config_path = config;
  options.out_dir = dir;
  options.quiet = true;
  const auto summary = run_scenario(options);
  ASSERT_FALSE(summary.has_value()) << "the SIL ran a config tclf-controller refuses";
  const std::string_view message = summary.error().message();
  EXPECT_NE(message.find("refusing to start: the certificate of W is stale; it fails on "
                         "[trajectory]"),
            std::string_view::npos)
      << message;
  EXPECT_NE(message.find("tools/estimate-region --config " + config + " --out DIR --certify"),
            std::string_view::npos)
      << message;
  EXPECT_FALSE(std::filesystem::exists(dir + "/stale.csv"));
  std::filesystem::remove_all(dir);
}

// One validation per SIL run: the controller's and the simulated chair's config are the same
// ValidatedConfig, not a file read and checked again.
TEST(Sil, ValidatesTheConfigOncePerRun) {
  const std::uint64_t before = firmware::validations_run();
  SilOptions options;
  options.config_path = deploy("paper.toml");
  options.duration_s = 1.0;
  options.quiet = true;
  ASSERT_TRUE(run_scenario(options).has_value());
  EXPECT_EQ(firmware::validations_run() - before, 1U);
}

}  // namespace
}  // namespace tclf::sil
