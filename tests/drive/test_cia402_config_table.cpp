// The configuration table (cia402_config_table.hpp) as the profile walks it, for the
// documented config: firmware/deploy/wheelchair.toml with the CiA 402 [drive] example of
// docs/drives/cia402.md
// appended (between its cia402-drive-example markers). Every request of node 1 is a golden
// frame derived by hand (cansend notation; CiA 301 v4.2 §7.2.4.3 command bytes: download 0x23 /
// 0x2B / 0x2F for 4 / 2 / 1 bytes, upload 0x40; data little-endian), from these values:
//   wheel acceleration (a + α·track/2)/r = (1.0 + 3.0·0.496/2)/0.1325 = 13.1623 rad/s²;
//     · gear 24 · 60/2π = 3016.57 rpm/s, rounded up: 3017 = 0x0BC9 (0x6083, 0x6084, 0x6085);
//   wheel_speed_radps 12.6 · 24 · 60/2π = 2887.71 rpm, rounded down: 2887 = 0x0B47 (0x6080,
//     0x607F: velocity_unit rpm);
//   loop 10 ms: P = 5·10 = 50 ms, J = max(2·10, 20) = 20 ms, C = 2·50 + 20 = 120 ms = 0x78,
//     D = 3·10 + 20 = 50 ms = 0x32; 0x1016:01 = 127 << 16 | 120 = 0x007F0078.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <numbers>
#include <sstream>
#include <string>
#include <vector>

#include "cia402_bench.hpp"
#include "tclf/firmware/drive/cia402_config_table.hpp"
#include "tclf/firmware/drive/cia402_monitoring.hpp"
#include "tclf/firmware/drive/profiles.hpp"

namespace tclf::firmware::drive {
namespace {

using namespace test;  // NOLINT: Bench, FakeNode, with_id, kMs

std::string read_text(const std::string& path) {
  std::ifstream file(path);
  std::stringstream text;
  text << file.rdbuf();
  return text.str();
}

// wheelchair.toml with the CiA 402 [drive] example of docs/drives/cia402.md over its [drive], as
// a deployer would edit it.
FirmwareConfig readme_config() {
  const std::string readme = read_text(TCLF_DOC_CIA402);
  const std::size_t begin = readme.find("<!-- cia402-drive-example: begin");
  const std::size_t open = readme.find("```toml\n", begin);
  const std::size_t close = readme.find("```", open + 8);
  EXPECT_NE(begin, std::string::npos);
  const std::string drive = readme.substr(open + 8, close - open - 8);
  auto text =
      overlay_config_text(read_text(TCLF_SOURCE_DIR "/firmware/deploy/wheelchair.toml"), drive);
  EXPECT_TRUE(text.has_value()) << text.error().message();
  auto config = parse_config(text.value_or(""));
  EXPECT_TRUE(config.has_value()) << config.error().message();
  const auto valid = Cia402Profile::validate(*config);
  EXPECT_TRUE(valid.has_value()) << valid.error().message();
  return *config;
}

// Boot, then the whole configuration with the fake nodes answering; node 1's requests in order.
std::vector<std::string> configuration_requests(Bench& b) {
  std::vector<std::string> requests;
  const auto configured = [&] {
    return b.profile.phase(kLeft) == Cia402Profile::NodePhase::operational &&
           b.profile.phase(kRight) == Cia402Profile::NodePhase::operational;
  };
  for (int i = 0; i < 300 && !configured() && b.profile.fault() == DriveFault::none; ++i) {
    b.cycle();
    for (const std::string& f : with_id(b.sent(), "601#")) requests.push_back(f);
  }
  return requests;
}

TEST(Cia402ConfigTable, ReadmeConfigIsSafeAsWritten) {
  const FirmwareConfig config = readme_config();
  EXPECT_EQ(config.drive.profile, DriveProfileType::cia402);
  EXPECT_EQ(config.drive.master_node_id, 127);
  EXPECT_EQ(config.drive.cia402_monitoring, Cia402Monitoring::required);
  EXPECT_TRUE(check_id_plan(config).has_value());
}

TEST(Cia402ConfigTable, ReadmeConfigWritesEveryRowInOrder) {
  Bench b(readme_config());
  b.nodes[0].preset(0x1401, 0x01, 4, 0x00000301);  // RPDO2 valid (predefined connection set)
  b.nodes[0].preset(0x1801, 0x01, 4, 0x40000281);  // TPDO2 valid, no RTR (bit 30)
  const std::vector<std::string> expected{
      "601#2F60600003000000",  // 0x6060 modes of operation = 3, INTEGER8
      "601#4061600000000000",  // read 0x6061: 3
      "601#2B17100064000000",  // 0x1017 producer heartbeat time = 100 ms, UNSIGNED16
      "601#23836000C90B0000",  // 0x6083 profile acceleration = 3017
      "601#23846000C90B0000",  // 0x6084 profile deceleration = 3017
      "601#23856000C90B0000",  // 0x6085 quick stop deceleration = 3017
      "601#4085600000000000",  //   read back
      "601#2B5A600002000000",  // 0x605A quick stop option code = 2, INTEGER16
      "601#23806000470B0000",  // 0x6080 max motor speed = 2887 rpm
      "601#4080600000000000",  //   read back
      "601#237F6000470B0000",  // 0x607F max profile velocity = 2887 rpm (profile velocity)
      "601#407F600000000000",  //   read back
      "601#2B07600003000000",  // 0x6007 abort connection option code = 3 (quick stop)
      "601#4007600000000000",  //   read back
      "601#2316100178007F00",  // 0x1016:01 consumer heartbeat time = 0x007F0078
      "601#4016100100000000",  //   read back
      "601#4001140100000000",  // read RPDO2 COB-ID 0x1401:01: 0x00000301
      "601#2301140101030080",  //   write 0x80000301: off
      "601#4002140100000000",  // read 0x1402:01: absent (0x06020000), nothing to do
      "601#4003140100000000",  // read 0x1403:01: absent
      "601#4001180100000000",  // read TPDO2 COB-ID 0x1801:01: 0x40000281
      "601#23011801810200C0",  //   write 0xC0000281: off, bit 30 kept
      "601#4002180100000000",  // read 0x1802:01: absent
      "601#4003180100000000",  // read 0x1803:01: absent
      "601#2300140101020080",  // 0x1400:01 RPDO1 COB-ID 0x80000201: not valid while mapping
      "601#2F00160000000000",  // 0x1600:00 = 0
      "601#2300160110004060",  // 0x1600:01 = 0x60400010 controlword, 16 bits
      "601#230016022000FF60",  // 0x1600:02 = 0x60FF0020 target velocity, 32 bits
      "601#2F00160002000000",  // 0x1600:00 = 2
      "601#2F00140201000000",  // 0x1400:02 transmission type 1 (synchronous)
      "601#2B00140532000000",  // 0x1400:05 RPDO1 deadline = 50 ms, UNSIGNED16
      "601#4000140500000000",  //   read back
      "601#2300140101020000",  // 0x1400:01 = 0x00000201: valid
      "601#2300180181010080",  // 0x1800:01 TPDO1 COB-ID 0x80000181
      "601#2F001A0000000000",  // 0x1A00:00 = 0
      "601#23001A0110004160",  // 0x1A00:01 = 0x60410010 statusword, 16 bits
      "601#23001A0220006460",  // 0x1A00:02 = 0x60640020 position actual, 32 bits
      "601#2F001A0002000000",  // 0x1A00:00 = 2
      "601#2F00180201000000",  // 0x1800:02 transmission type 1
      "601#2300180181010000",  // 0x1800:01 = 0x00000181: valid
  };
  EXPECT_EQ(configuration_requests(b), expected) << b.profile.fault_message();
  EXPECT_EQ(b.profile.phase(kLeft), Cia402Profile::NodePhase::operational);
  EXPECT_EQ(b.profile.config_step_count(), 34u - 2u);  // 0x60C2:01/02 are mode 9 only
  EXPECT_EQ(b.nodes[0].value(0x1401, 0x01), 0x80000301u);
  EXPECT_EQ(b.nodes[0].value(0x1801, 0x01), 0xC0000281u);
}

// Cyclic synchronous velocity: 0x60C2 = SYNC period 10 · 10^-3 s; no 0x607F (profile velocity
// only). A SYNC of 20 ms gives 0x60C2:01 = 20 = 0x14.
TEST(Cia402ConfigTable, InterpolationPeriodOnlyInCyclicSyncVelocity) {
  FirmwareConfig config = readme_config();
  config.drive.cia402_mode = Cia402Mode::cyclic_sync_velocity;
  config.drive.sync_period_ms = 20;
  ASSERT_TRUE(validate_config(config).has_value());
  ASSERT_TRUE(Cia402Profile::validate(config).has_value());
  Bench b(config);
  for (FakeNode& node : b.nodes) node.mode_display = 9;
  const std::vector<std::string> requests = configuration_requests(b);
  const auto has = [&](const char* frame) {
    return std::find(requests.begin(), requests.end(), frame) != requests.end();
  };
  EXPECT_TRUE(has("601#2F60600009000000"));  // 0x6060 = 9
  EXPECT_TRUE(has("601#2FC2600114000000"));  // 0x60C2:01 = 20 ms
  EXPECT_TRUE(has("601#40C2600100000000"));  //   read back
  EXPECT_TRUE(has("601#2FC26002FD000000"));  // 0x60C2:02 = -3 = 0xFD, INTEGER8
  EXPECT_TRUE(has("601#40C2600200000000"));  //   read back
  EXPECT_TRUE(with_id(requests, "601#237F").empty()) << "0x607F is profile velocity only";
  EXPECT_TRUE(has("601#23806000470B0000"));  // 0x6080 in every mode
  EXPECT_EQ(b.profile.phase(kLeft), Cia402Profile::NodePhase::operational)
      << b.profile.fault_message();
  // Profile velocity: no 0x60C2 at all.
  Bench pv(readme_config());
  EXPECT_TRUE(with_id(configuration_requests(pv), "601#2FC260").empty());
  // 0x60C2:01 is UNSIGNED8 ms: a longer SYNC period is refused up front.
  config.drive.sync_period_ms = 300;
  const auto refused = Cia402Profile::validate(config);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().message(),
            "drive.sync_period_ms = 300 ms does not fit 0x60C2:01 interpolation time period "
            "(UNSIGNED8 ms) of cyclic_sync_velocity: use at most 255 ms");
}

// In increments/s (gear 16, 4096 increments): 0x607F = floor(12.6 · 65536 / 2π) = 131422,
// 0x6080 = floor(12.6 · 16 · 60 / 2π) = floor(1925.14) = 1925 rpm, 0x6085 = ceil(13.1623 ·
// 65536 / 2π) = ceil(137287.4) = 137288.
TEST(Cia402ConfigTable, LimitsAreRoundedTheSafeWay) {
  FirmwareConfig config = readme_config();
  config.drive.velocity_unit = DriveVelocityUnit::increments_per_s;
  config.drive.gear_ratio = 16.0;
  const cia402::ConfigValues v = cia402::config_values(config);
  EXPECT_EQ(v.max_velocity, 131422u);
  EXPECT_EQ(v.max_motor_speed_rpm, 1925u);
  EXPECT_EQ(v.acceleration, 137288u);
  // The drive's limit never exceeds the chair's; one unit more would.
  const double per_radps = 16.0 * 4096 / (2 * std::numbers::pi);
  EXPECT_LE(v.max_velocity / per_radps, config.limits.wheel_speed_radps);
  EXPECT_GT((v.max_velocity + 1) / per_radps, config.limits.wheel_speed_radps);
}

TEST(Cia402ConfigTable, MonitoringTimesComeFromTheLoopPeriod) {
  using cia402::monitoring_times;
  const auto m = monitoring_times(10, 0);
  EXPECT_EQ(m.producer_period_ms, 50);
  EXPECT_EQ(m.jitter_margin_ms, 20);
  EXPECT_EQ(m.consumer_time_ms, 120);
  EXPECT_EQ(m.rpdo_deadline_ms, 50);
  const auto fast = monitoring_times(1, 0);  // the 20 ms floor of J
  EXPECT_EQ(fast.consumer_time_ms, 2 * 5 + 20);
  EXPECT_EQ(fast.rpdo_deadline_ms, 3 + 20);
  EXPECT_EQ(monitoring_times(10, 20).rpdo_deadline_ms, 3 * 20 + 20);
  const auto slow = monitoring_times(100, 0);
  EXPECT_EQ(slow.consumer_time_ms, 2 * 500 + 200);
  // The documented config: 2887 / 3017 = 0.957 s of quick stop; at rest within 1.007 s (deadline)
  // or 1.077 s (heartbeat).
  const cia402::ConfigValues v = cia402::config_values(readme_config());
  const auto stop = cia402::stopping_time(v.monitoring, v.max_velocity, v.acceleration);
  EXPECT_NEAR(stop.deceleration_s, 2887.0 / 3017.0, 1e-12);
  EXPECT_NEAR(stop.with_deadline_s, 0.050 + 2887.0 / 3017.0, 1e-12);
  EXPECT_NEAR(stop.with_heartbeat_s, 0.120 + 2887.0 / 3017.0, 1e-12);
}

}  // namespace
}  // namespace tclf::firmware::drive
