// tclf-robot-sim in the drive profiles ([drive] profile = "odrive" / "cia402") on the in-process
// virtual bus, driven with HAND-WRITTEN frames (cansend notation ID#DATA, hex), as a master that
// shares no code with the firmware's profiles would send them. The native profile is covered by
// test_robot_sim_node.cpp and must not change.
//
// Conversions used (from [drive]): gear_ratio 10 motor turns per wheel turn; left sign +1, right
// sign -1 (a positive drive velocity turns the right wheel backwards). So 2 motor turn/s on the
// left and -2 on the right are 0.2 wheel turn/s forward on both: 0.4 pi rad/s.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <numbers>
#include <string>
#include <string_view>
#include <vector>

#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/robot_sim/sim_config.hpp"

namespace tclf::robot_sim {
namespace {

constexpr hal::TimeNs kMsNs = 1'000'000;
constexpr double kPi = std::numbers::pi;

int hex_digit(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  return -1;
}

// "02D#0000004000000000" -> frame (cansend notation).
hal::CanFrame cansend(std::string_view text) {
  hal::CanFrame frame;
  const std::size_t hash = text.find('#');
  for (char c : text.substr(0, hash)) {
    frame.id = frame.id * 16 + static_cast<std::uint32_t>(hex_digit(c));
  }
  const std::string_view data = text.substr(hash + 1);
  for (std::size_t i = 0; i + 1 < data.size(); i += 2) {
    frame.data[frame.dlc++] =
        static_cast<std::uint8_t>(hex_digit(data[i]) * 16 + hex_digit(data[i + 1]));
  }
  return frame;
}

std::string to_cansend(const hal::CanFrame& frame) {
  char buffer[32];
  int n = std::snprintf(buffer, sizeof buffer, "%03X#", static_cast<unsigned>(frame.id));
  for (std::size_t i = 0; i < frame.dlc; ++i) {
    n += std::snprintf(buffer + n, sizeof buffer - static_cast<std::size_t>(n), "%02X",
                       static_cast<unsigned>(frame.data[i]));
  }
  return buffer;
}

float f32_at(const hal::CanFrame& frame, std::size_t at) {
  std::uint32_t bits = 0;
  for (std::size_t i = 0; i < 4; ++i)
    bits |= static_cast<std::uint32_t>(frame.data[at + i]) << 8 * i;
  float value = 0.0f;
  std::memcpy(&value, &bits, sizeof value);
  return value;
}
std::uint32_t u32_at(const hal::CanFrame& frame, std::size_t at) {
  std::uint32_t value = 0;
  for (std::size_t i = 0; i < 4; ++i)
    value |= static_cast<std::uint32_t>(frame.data[at + i]) << 8 * i;
  return value;
}
std::uint16_t u16_at(const hal::CanFrame& frame, std::size_t at) {
  return static_cast<std::uint16_t>(frame.data[at] | frame.data[at + 1] << 8);
}

struct ProfileFrames {
  hal::TimeNs t_ns;
  hal::CanFrame frame;
};

// The simulated chair and a "master" endpoint on one virtual bus, stepped 1 ms at a time.
class ProfileBench {
 public:
  explicit ProfileBench(const SimConfig& config)
      : bus_(clock_, hal::VirtualCanConfig{}),
        drive_(*bus_.attach()),
        master_(*bus_.attach()),
        node_(config, *drive_, clock_) {
    node_.start();
  }

  void send(std::string_view text) { ASSERT_TRUE(master_->send(cansend(text)).ok()); }

  // Run for duration; every 10 ms send the `cyclic` frames.
  void run(hal::TimeNs duration_ns, const std::vector<std::string>& cyclic = {}) {
    const hal::TimeNs end_ns = clock_.now_ns() + duration_ns;
    while (clock_.now_ns() < end_ns) {
      clock_.advance_ns(kMsNs);
      if (clock_.now_ns() % (10 * kMsNs) == 0) {
        for (const std::string& f : cyclic) send(f);
      }
      node_.poll();
      hal::CanFrame frame;
      while (master_->receive(frame, 0).ok()) received.push_back({clock_.now_ns(), frame});
    }
  }
  // Send one frame and let the node answer (one 1 ms step).
  void exchange(std::string_view text) {
    send(text);
    run(kMsNs);
  }

  [[nodiscard]] std::vector<ProfileFrames> with_id(std::uint32_t id,
                                                   hal::TimeNs from_ns = 0) const {
    std::vector<ProfileFrames> out;
    for (const ProfileFrames& r : received) {
      if (r.frame.id == id && r.t_ns >= from_ns) out.push_back(r);
    }
    return out;
  }
  [[nodiscard]] std::string last(std::uint32_t id) const {
    const auto all = with_id(id);
    return all.empty() ? std::string{} : to_cansend(all.back().frame);
  }
  [[nodiscard]] hal::TimeNs now_ns() const { return clock_.now_ns(); }

  hal::SimulatedClock clock_{0};
  hal::VirtualCanBus bus_;
  hal::VirtualCanEndpoint* drive_;
  hal::VirtualCanEndpoint* master_;
  RobotSimNode node_;
  std::vector<ProfileFrames> received;
};

SimConfig profile_config(firmware::DriveProfileType profile) {
  SimConfig config;
  config.model.motor_time_constant_s = 0.0;  // the wheels follow the drives' demand at once
  config.drive.profile = profile;
  config.drive.left_node_id = 1;
  config.drive.right_node_id = 2;
  config.drive.left_sign = 1;
  config.drive.right_sign = -1;
  config.drive.gear_ratio = 10.0;
  config.drive.encoder_increments_per_rev = 4096;
  config.drive.velocity_unit = firmware::DriveVelocityUnit::rpm;
  return config;
}

std::uint32_t native_id(protocol::MessageKind kind) { return protocol::message_info(kind).can_id; }

// ---------------------------------------------------------------------------------------------
// ODrive CANSimple, firmware 0.6. IDs: node 1 -> 0x020 | cmd, node 2 -> 0x040 | cmd.

// Input_Vel floats: 2.0 = 0x40000000 (LE 00 00 00 40), -2.0 = 0xC0000000 (LE 00 00 00 C0).
const std::vector<std::string> kOdriveForward = {"02D#0000004000000000", "04D#000000C000000000"};

void odrive_enable(ProfileBench& bench) {
  bench.send("038#");                  // node 1 Clear_Errors (0x20 | 0x18)
  bench.send("02B#0200000001000000");  // node 1 Set_Controller_Mode VELOCITY 2, PASSTHROUGH 1
  bench.send("027#08000000");          // node 1 Set_Axis_State CLOSED_LOOP_CONTROL 8
  bench.send("058#");                  // node 2 Clear_Errors (0x40 | 0x18)
  bench.send("04B#0200000001000000");  // node 2 Set_Controller_Mode
  bench.send("047#08000000");          // node 2 Set_Axis_State 8
}

TEST(RobotSimProfiles, OdriveEnableThenSetInputVelTurnsTheWheels) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::odrive));
  bench.run(50 * kMsNs);
  // Heartbeats of both axes, 0.6 layout: error 0, IDLE 1, procedure result 0, trajectory done 1.
  EXPECT_EQ(bench.last(0x021), "021#0000000001000100");
  EXPECT_EQ(bench.last(0x041), "041#0000000001000100");
  // No native drive messages in this profile; the ground truth goes on.
  EXPECT_TRUE(bench.with_id(native_id(protocol::MessageKind::wheel_odometry)).empty());
  EXPECT_TRUE(bench.with_id(native_id(protocol::MessageKind::drive_status)).empty());
  EXPECT_FALSE(bench.with_id(native_id(protocol::MessageKind::sim_ground_truth)).empty());

  odrive_enable(bench);
  bench.run(100 * kMsNs, kOdriveForward);
  ASSERT_NE(bench.node_.front_end(), nullptr);
  EXPECT_TRUE(bench.node_.front_end()->enabled());
  EXPECT_EQ(bench.last(0x021), "021#0000000008000100");  // CLOSED_LOOP_CONTROL in byte 4
  EXPECT_EQ(bench.last(0x041), "041#0000000008000100");
  // 2 motor turn/s through gear 10: 0.2 wheel turn/s = 0.4 pi rad/s, both wheels forward.
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 0.4 * kPi, 1e-6);
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 0.4 * kPi, 1e-6);

  const hal::TimeNs t0 = bench.now_ns();
  const auto before = bench.with_id(0x029).back().frame;
  bench.run(1000 * kMsNs, kOdriveForward);
  const auto after = bench.with_id(0x029).back().frame;
  // Get_Encoder_Estimates (0x029 / 0x049): Pos_Estimate advances 2 turns in 1 s, Vel_Estimate 2.
  EXPECT_NEAR(f32_at(after, 0) - f32_at(before, 0), 2.0, 0.05);
  EXPECT_NEAR(f32_at(after, 4), 2.0, 1e-3);
  EXPECT_NEAR(f32_at(bench.with_id(0x049).back().frame, 4), -2.0, 1e-3);
  EXPECT_GE(bench.with_id(0x029, t0).size(), 99u);  // every 10 ms ([sim] odometry_rate_hz)
  // The chair drove forward: r * 0.4 pi m/s for about 1.1 s.
  EXPECT_NEAR(bench.node_.model().pose().x_m, 0.1325 * 0.4 * kPi * 1.1, 0.02);
}

TEST(RobotSimProfiles, OdriveWatchdogStopsTheWheelsWhenSetInputVelStops) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::odrive));
  odrive_enable(bench);
  bench.run(300 * kMsNs, kOdriveForward);
  ASSERT_GT(bench.node_.model().left_wheel_radps(), 1.0);
  bench.run(300 * kMsNs);  // nothing for 300 ms > [sim] watchdog_ms 70
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);
  EXPECT_EQ(bench.node_.model().right_wheel_radps(), 0.0);
  // 0.6 WATCHDOG_TIMER_EXPIRED 0x01000000 (LE 00 00 00 01), axis back in IDLE 1.
  EXPECT_EQ(bench.last(0x021), "021#0000000101000100");
}

TEST(RobotSimProfiles, OdriveInjectedAxisErrorStopsTheLeftAxis) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  ASSERT_TRUE(add_fault(config, {0.5, FaultKind::odrive_axis_error, 0.0, 0.5}).has_value());
  ProfileBench bench(config);
  odrive_enable(bench);
  bench.run(600 * kMsNs, kOdriveForward);
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);
  EXPECT_GT(bench.node_.model().right_wheel_radps(), 1.0);  // the right axis is fine
  EXPECT_EQ(bench.last(0x021), "021#2000000001000100");     // 0.6 DRV_FAULT 0x20, IDLE
  // Closed loop is refused while the error is there.
  bench.exchange("027#08000000");
  EXPECT_FALSE(bench.node_.front_end()->enabled());
}

TEST(RobotSimProfiles, OdriveSetpointsOverTheDriveLimitAreCounted) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  config.model.max_wheel_speed_radps = 1.0;  // below 0.4 pi rad/s = 1.257 rad/s
  ProfileBench bench(config);
  odrive_enable(bench);
  bench.run(100 * kMsNs, kOdriveForward);
  EXPECT_EQ(bench.node_.stats().commands_over_limit, 1u);          // one new setpoint, held
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 1.0, 1e-9);  // clamped by the drive
}

TEST(RobotSimProfiles, OdriveFirmware05HeartbeatLayout) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  config.drive.odrive_firmware = firmware::OdriveFirmware::v0_5;
  ProfileBench bench(config);
  bench.run(50 * kMsNs);
  // 0.5: flags in bytes 5..7, trajectory done in bit 7 of byte 7.
  EXPECT_EQ(bench.last(0x021), "021#0000000001000080");
}

TEST(RobotSimProfiles, OdriveHeartbeatStopAndStopSending) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  ASSERT_TRUE(add_fault(config, {0.2, FaultKind::heartbeat_stop, 0.3, 0.5}).has_value());
  ASSERT_TRUE(add_fault(config, {0.6, FaultKind::stop_sending, 0.2, 0.5}).has_value());
  ProfileBench bench(config);
  bench.run(1000 * kMsNs);
  const auto in = [&](std::uint32_t id, double from_s, double to_s) {
    std::size_t n = 0;
    for (const ProfileFrames& r : bench.with_id(id)) {
      const double t_s = static_cast<double>(r.t_ns) * 1e-9;
      n += t_s >= from_s && t_s < to_s ? 1 : 0;
    }
    return n;
  };
  EXPECT_EQ(in(0x021, 0.21, 0.5), 0u);  // left heartbeat stopped
  EXPECT_GT(in(0x041, 0.21, 0.5), 0u);  // right one not
  EXPECT_GT(in(0x029, 0.21, 0.5), 0u);  // the left encoder estimates go on
  EXPECT_EQ(in(0x029, 0.61, 0.8), 0u);  // stop_sending: nothing at all
  EXPECT_EQ(in(native_id(protocol::MessageKind::sim_ground_truth), 0.61, 0.8), 0u);
  EXPECT_GT(in(0x021, 0.81, 1.0), 0u);
}

TEST(RobotSimProfiles, FaultsOfAnotherProfileAreRefused) {
  SimConfig odrive = profile_config(firmware::DriveProfileType::odrive);
  EXPECT_FALSE(add_fault(odrive, {1.0, FaultKind::emcy_overcurrent, 1.0, 0.5}).has_value());
  EXPECT_FALSE(add_fault(odrive, {1.0, FaultKind::corrupt_crc, 1.0, 0.5}).has_value());
  EXPECT_TRUE(add_fault(odrive, {1.0, FaultKind::odrive_watchdog, 1.0, 0.5}).has_value());
  SimConfig cia402 = profile_config(firmware::DriveProfileType::cia402);
  EXPECT_FALSE(add_fault(cia402, {1.0, FaultKind::odrive_axis_error, 1.0, 0.5}).has_value());
  EXPECT_TRUE(add_fault(cia402, {1.0, FaultKind::node_reboot, 1.0, 0.5}).has_value());
  SimConfig native = profile_config(firmware::DriveProfileType::tclf);
  EXPECT_FALSE(add_fault(native, {1.0, FaultKind::heartbeat_stop, 1.0, 0.5}).has_value());
  EXPECT_TRUE(add_fault(native, {1.0, FaultKind::repeat_counter, 1.0, 0.5}).has_value());
}

TEST(RobotSimProfiles, OdriveFreezeOdometryFreezesTheEncoderEstimates) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  ASSERT_TRUE(add_fault(config, {0.5, FaultKind::freeze_odometry, 0.3, 0.5}).has_value());
  ProfileBench bench(config);
  odrive_enable(bench);
  bench.run(520 * kMsNs, kOdriveForward);
  const float frozen = f32_at(bench.with_id(0x029).back().frame, 0);
  bench.run(250 * kMsNs, kOdriveForward);
  EXPECT_EQ(f32_at(bench.with_id(0x029).back().frame, 0), frozen);  // stuck, the wheels turn
  EXPECT_GT(bench.node_.model().left_wheel_radps(), 1.0);
  bench.run(100 * kMsNs, kOdriveForward);
  EXPECT_GT(f32_at(bench.with_id(0x029).back().frame, 0), frozen + 0.5f);  // live again
}

TEST(RobotSimProfiles, SimConfigTakesDriveFromTheSharedFile) {
  const auto odrive = parse_sim_config(
      "[drive]\nprofile = \"odrive\"\nleft_node_id = 3\nright_node_id = 4\n"
      "[sim]\nfaults = [{ at_s = 1.0, kind = \"odrive_watchdog\" }]\n");
  ASSERT_TRUE(odrive.has_value()) << odrive.error().message();
  EXPECT_EQ(odrive->drive.profile, firmware::DriveProfileType::odrive);
  EXPECT_EQ(odrive->drive.left_node_id, 3);
  EXPECT_EQ(odrive->faults[0].kind, FaultKind::odrive_watchdog);
  // A fault the profile does not have is refused with a message naming both.
  const auto refused = parse_sim_config(
      "[drive]\nprofile = \"odrive\"\n[sim]\nfaults = [{ at_s = 1.0, kind = \"node_reboot\" }]\n");
  ASSERT_FALSE(refused.has_value());
  EXPECT_NE(refused.error().message().find("node_reboot"), std::string_view::npos);
  EXPECT_NE(refused.error().message().find("odrive"), std::string_view::npos);
  const auto native = parse_sim_config("");
  ASSERT_TRUE(native.has_value());
  EXPECT_EQ(native->drive.profile, firmware::DriveProfileType::tclf);
}

// ---------------------------------------------------------------------------------------------
// CANopen CiA 301 + CiA 402, nodes 1 and 2. COB-IDs: NMT 0x000, SYNC 0x080, EMCY 0x080 + id,
// TPDO1 0x180 + id, RPDO1 0x200 + id, SDO 0x600 + id (request) / 0x580 + id (response),
// heartbeat / boot-up 0x700 + id. Expedited SDO download command bytes: 0x2F (1 data byte),
// 0x2B (2), 0x23 (4); response 0x60. Upload request 0x40; response 0x4B = 2 bytes, sized.

// Statusword from an SDO upload response of 0x6041 (581#4B416000 LL HH 00 00).
std::uint16_t statusword_of(const ProfileBench& bench, std::uint32_t response_id) {
  const auto all = bench.with_id(response_id);
  if (all.empty()) return 0xFFFF;
  const hal::CanFrame& f = all.back().frame;
  EXPECT_EQ(to_cansend(f).substr(0, 12), "58" + std::to_string(response_id - 0x580) + "#4B416000");
  return u16_at(f, 4);
}

// The standard's masks (CiA 402 statusword): ready to switch on, switched on, operation enabled.
bool ready_to_switch_on(std::uint16_t sw) { return (sw & 0x6F) == 0x21; }
bool switched_on(std::uint16_t sw) { return (sw & 0x6F) == 0x23; }
bool operation_enabled(std::uint16_t sw) { return (sw & 0x6F) == 0x27; }

TEST(RobotSimProfiles, Cia402BootSdoNmtControlwordWalkPdosAndMotion) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::cia402));
  bench.run(5 * kMsNs);
  // Boot-up: 0x700 + id, one data byte 00.
  EXPECT_EQ(bench.last(0x701), "701#00");
  EXPECT_EQ(bench.last(0x702), "702#00");

  // The issue's golden frame: write 0x6060:00 = 3 (profile velocity) -> download response.
  bench.exchange("601#2F60600003000000");
  EXPECT_EQ(bench.last(0x581), "581#6060600000000000");
  bench.exchange("602#2F60600003000000");
  EXPECT_EQ(bench.last(0x582), "582#6060600000000000");

  // Node 1: map RPDO1 = 0x6040 controlword + 0x60FF target velocity, applied on receipt (255),
  // and TPDO1 = 0x6041 statusword + 0x6064 position actual, on every SYNC (type 1), by the
  // standard procedure: invalidate (bit 31), count 0, entries, count, re-validate.
  for (const char* sdo : {
           "601#2300140101020080",  // 0x1400:1 = 0x80000201 (RPDO1 COB-ID, invalid)
           "601#2F00160000000000",  // 0x1600:0 = 0
           "601#2300160110004060",  // 0x1600:1 = 0x60400010 (0x6040:00, 16 bits)
           "601#230016022000FF60",  // 0x1600:2 = 0x60FF0020 (0x60FF:00, 32 bits)
           "601#2F00160002000000",  // 0x1600:0 = 2
           "601#2F001402FF000000",  // 0x1400:2 = 255 (event-driven: applied on receipt)
           "601#2300140101020000",  // 0x1400:1 = 0x00000201 (valid)
           "601#2300180181010080",  // 0x1800:1 = 0x80000181 (TPDO1 COB-ID, invalid)
           "601#2F001A0000000000",  // 0x1A00:0 = 0
           "601#23001A0110004160",  // 0x1A00:1 = 0x60410010 (0x6041:00, 16 bits)
           "601#23001A0220006460",  // 0x1A00:2 = 0x60640020 (0x6064:00, 32 bits)
           "601#2F001A0002000000",  // 0x1A00:0 = 2
           "601#2F00180201000000",  // 0x1800:2 = 1 (synchronous, every SYNC)
           "601#2300180181010000",  // 0x1800:1 = 0x00000181 (valid)
       }) {
    bench.exchange(sdo);
    // Download response: 60, the same index and sub-index, 4 zero bytes.
    const std::string request = sdo;
    EXPECT_EQ(bench.last(0x581), "581#60" + request.substr(6, 6) + "00000000") << sdo;
  }

  // Heartbeats from power-on ([drive] heartbeat_producer_ms, as a commissioned drive): the NMT
  // state byte is 7F (pre-operational) until NMT start remote node, all nodes (000#01 00); then 05.
  bench.run(120 * kMsNs);
  EXPECT_EQ(bench.last(0x701), "701#7F");
  bench.exchange("000#0100");
  bench.run(150 * kMsNs);
  EXPECT_EQ(bench.last(0x701), "701#05");
  EXPECT_EQ(bench.last(0x702), "702#05");

  // Node 1 walks the controlword by RPDO and reads the statusword from the TPDO after SYNC.
  const auto tpdo_statusword = [&bench]() {
    bench.exchange("080#");  // SYNC, no counter
    const auto all = bench.with_id(0x181);
    return all.empty() ? std::uint16_t{0xFFFF} : u16_at(all.back().frame, 0);
  };
  bench.send("201#060000000000");  // controlword 0x0006 shutdown, target velocity 0
  bench.run(30 * kMsNs);
  EXPECT_TRUE(ready_to_switch_on(tpdo_statusword()));
  bench.send("201#070000000000");  // 0x0007 switch on
  bench.run(30 * kMsNs);
  EXPECT_TRUE(switched_on(tpdo_statusword()));
  bench.send("201#0F0000000000");  // 0x000F enable operation
  bench.run(30 * kMsNs);
  EXPECT_TRUE(operation_enabled(tpdo_statusword()));

  // Node 2 walks it by SDO (0x6040:00, 2 bytes) and reads 0x6041 by SDO upload.
  bench.exchange("602#2B40600006000000");
  EXPECT_EQ(bench.last(0x582), "582#6040600000000000");
  bench.run(30 * kMsNs);
  bench.exchange("602#4041600000000000");
  EXPECT_TRUE(ready_to_switch_on(statusword_of(bench, 0x582)));
  bench.exchange("602#2B40600007000000");
  bench.run(30 * kMsNs);
  bench.exchange("602#4041600000000000");
  EXPECT_TRUE(switched_on(statusword_of(bench, 0x582)));
  bench.exchange("602#2B4060000F000000");
  bench.run(30 * kMsNs);
  bench.exchange("602#4041600000000000");
  EXPECT_TRUE(operation_enabled(statusword_of(bench, 0x582)));
  ASSERT_NE(bench.node_.front_end(), nullptr);
  EXPECT_TRUE(bench.node_.front_end()->enabled());

  // Target velocity 600 rpm of the motor = 10 motor turn/s = 1 wheel turn/s through gear 10:
  // 2 pi rad/s. Left: RPDO, 600 = 0x00000258 (LE 58 02 00 00). Right (sign -1): SDO write of
  // 0x60FF:00 = -600 = 0xFFFFFDA8 (LE A8 FD FF FF).
  bench.exchange("602#23FF6000A8FDFFFF");
  EXPECT_EQ(bench.last(0x582), "582#60FF600000000000");
  bench.send("201#0F0058020000");
  bench.run(100 * kMsNs);
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 2.0 * kPi, 1e-6);
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 2.0 * kPi, 1e-6);

  // Position actual in the TPDO (bytes 2..5) advances 10 motor turns * 4096 = 40960 increments
  // in one second.
  bench.exchange("080#");
  const std::int32_t p0 = static_cast<std::int32_t>(u32_at(bench.with_id(0x181).back().frame, 2));
  bench.run(999 * kMsNs);
  bench.exchange("080#");
  const std::int32_t p1 = static_cast<std::int32_t>(u32_at(bench.with_id(0x181).back().frame, 2));
  EXPECT_NEAR(static_cast<double>(p1 - p0), 40960.0, 50.0);
  // The ground truth goes on in this profile too; the native messages do not.
  EXPECT_FALSE(bench.with_id(native_id(protocol::MessageKind::sim_ground_truth)).empty());
  EXPECT_TRUE(bench.with_id(native_id(protocol::MessageKind::wheel_odometry)).empty());
}

// Enables both nodes by SDO only (no PDO mapping): mode 3, NMT start, controlword walk, target.
void cia402_enable_by_sdo(ProfileBench& bench) {
  bench.exchange("601#2F60600003000000");
  bench.exchange("602#2F60600003000000");
  bench.exchange("000#0100");
  for (const char* cw : {"06", "07", "0F"}) {
    bench.exchange(std::string("601#2B406000") + cw + "000000");
    bench.exchange(std::string("602#2B406000") + cw + "000000");
    bench.run(30 * kMsNs);
  }
  bench.exchange("601#23FF600058020000");  // 0x60FF = 600 rpm
  bench.exchange("602#23FF6000A8FDFFFF");  // 0x60FF = -600 rpm
  bench.run(20 * kMsNs);
}

TEST(RobotSimProfiles, Cia402VelocityInIncrementsPerSecond) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  config.drive.velocity_unit = firmware::DriveVelocityUnit::increments_per_s;
  ProfileBench bench(config);
  bench.exchange("601#2F60600003000000");
  bench.exchange("602#2F60600003000000");
  bench.exchange("000#0100");
  for (const char* cw : {"06", "07", "0F"}) {
    bench.exchange(std::string("601#2B406000") + cw + "000000");
    bench.exchange(std::string("602#2B406000") + cw + "000000");
    bench.run(30 * kMsNs);
  }
  // 40960 increments/s = 10 motor turn/s (4096 per turn) = 1 wheel turn/s: 0x0000A000 (LE 00 A0
  // 00 00) on the left, -40960 = 0xFFFF6000 (LE 00 60 FF FF) on the right (sign -1).
  bench.exchange("601#23FF600000A00000");
  bench.exchange("602#23FF60000060FFFF");
  bench.run(20 * kMsNs);
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 2.0 * kPi, 1e-6);
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 2.0 * kPi, 1e-6);
  // 0x606C velocity actual, read back by SDO upload (4 bytes: 0x43): 40960 on the left.
  bench.exchange("601#406C600000000000");
  EXPECT_EQ(bench.last(0x581), "581#436C600000A00000");
}

TEST(RobotSimProfiles, Cia402DriveFaultIsTheLeftDrivesFault) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  ASSERT_TRUE(add_fault(config, {0.5, FaultKind::drive_fault, 0.0, 0.5}).has_value());
  ProfileBench bench(config);
  cia402_enable_by_sdo(bench);
  bench.run(600 * kMsNs - bench.now_ns());
  EXPECT_FALSE(bench.with_id(0x081).empty());  // EMCY of node 1
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);
}

TEST(RobotSimProfiles, Cia402InjectedOvercurrentSendsEmcyAndStopsTheLeftWheel) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  ASSERT_TRUE(add_fault(config, {1.0, FaultKind::emcy_overcurrent, 0.0, 0.5}).has_value());
  ProfileBench bench(config);
  cia402_enable_by_sdo(bench);
  ASSERT_LT(bench.now_ns(), 1000 * kMsNs);
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 2.0 * kPi, 1e-6);
  bench.run(1000 * kMsNs - bench.now_ns() + 50 * kMsNs);
  // EMCY of node 1 (0x081): error code 0x2310 (LE 10 23) first.
  const auto emcy = bench.with_id(0x081);
  ASSERT_FALSE(emcy.empty());
  EXPECT_EQ(to_cansend(emcy.back().frame).substr(0, 8), "081#1023");
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 2.0 * kPi, 1e-6);
  bench.exchange("601#4041600000000000");
  EXPECT_NE(statusword_of(bench, 0x581) & 0x0008, 0);  // statusword bit 3: fault
  EXPECT_FALSE(bench.node_.front_end()->enabled());
}

TEST(RobotSimProfiles, Cia402InjectedRebootSendsBootUpAgain) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  ASSERT_TRUE(add_fault(config, {1.0, FaultKind::node_reboot, 0.1, 0.5}).has_value());
  ProfileBench bench(config);
  cia402_enable_by_sdo(bench);
  const hal::TimeNs before_ns = bench.now_ns();
  bench.run(1000 * kMsNs - bench.now_ns() + 200 * kMsNs);
  // Boot-up (state byte 00) once on the left, never on the right; heartbeats (05 / 7F) go on.
  const auto boot_ups = [&](std::uint32_t id) {
    std::size_t n = 0;
    for (const ProfileFrames& r : bench.with_id(id, before_ns))
      n += to_cansend(r.frame) == "70" + std::to_string(id - 0x700) + "#00" ? 1 : 0;
    return n;
  };
  EXPECT_EQ(boot_ups(0x701), 1u);
  EXPECT_EQ(boot_ups(0x702), 0u);
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);  // rebooted: disabled, pre-operational
  EXPECT_EQ(bench.last(0x701), "701#7F");
  EXPECT_EQ(bench.last(0x702), "702#05");
}

TEST(RobotSimProfiles, Cia402InjectedSdoAbortOn6060) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  ASSERT_TRUE(add_fault(config, {0.0, FaultKind::sdo_abort_6060, 0.0, 0.5}).has_value());
  ProfileBench bench(config);
  bench.run(5 * kMsNs);
  bench.exchange("601#2F60600003000000");
  // Abort transfer: 80, index 60 60, sub 00, abort code 0x06090030 (LE 30 00 09 06).
  EXPECT_EQ(bench.last(0x581), "581#8060600030000906");
  bench.exchange("602#2F60600003000000");
  EXPECT_EQ(bench.last(0x582), "582#6060600000000000");  // node 2 answers normally
}

TEST(RobotSimProfiles, Cia402InjectedSdoSilence) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  ASSERT_TRUE(add_fault(config, {0.0, FaultKind::sdo_no_answer, 0.0, 0.5}).has_value());
  ProfileBench bench(config);
  bench.run(5 * kMsNs);
  bench.exchange("601#2F60600003000000");
  bench.run(50 * kMsNs);
  EXPECT_TRUE(bench.with_id(0x581).empty());
}

// ---------------------------------------------------------------------------------------------
// What the drives do on their own when the master is gone or was never there.

std::vector<std::string> drive_events(ProfileBench& bench) {
  std::vector<std::string> out;
  DriveEvent event;
  while (bench.node_.pop_drive_event(event)) {
    out.push_back(std::to_string((event.at_ns - bench.node_.start_ns()) / kMsNs) + " ms " +
                  event.text.data());
  }
  return out;
}

TEST(RobotSimProfiles, OdriveWatchdogAtPowerUpReportsTheErrorInIdle) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::odrive));
  bench.run(300 * kMsNs);  // no master for 300 ms > [sim] watchdog_ms 70
  // 0.6 WATCHDOG_TIMER_EXPIRED 0x01000000 while IDLE 1, on both axes.
  EXPECT_EQ(bench.last(0x021), "021#0000000101000100");
  EXPECT_EQ(bench.last(0x041), "041#0000000101000100");
  const std::vector<std::string> events = drive_events(bench);
  ASSERT_EQ(events.size(), 2u);
  // Powered up at 0, the watchdog is over 70 ms at the 71 ms step.
  EXPECT_EQ(events[0],
            "71 ms node=1 event=watchdog_expired detail=1 axis_error=0x01000000 state=1");
  EXPECT_EQ(events[1],
            "71 ms node=2 event=watchdog_expired detail=1 axis_error=0x01000000 state=1");
  // Clear_Errors and the usual enable sequence bring the axes up.
  odrive_enable(bench);
  bench.run(100 * kMsNs, kOdriveForward);
  EXPECT_TRUE(bench.node_.front_end()->enabled());
  EXPECT_EQ(bench.last(0x021), "021#0000000008000100");
}

TEST(RobotSimProfiles, OdriveWithoutTheWatchdogAtPowerUpHasNone) {
  SimConfig config = profile_config(firmware::DriveProfileType::odrive);
  config.odrive_watchdog_at_power_up = false;
  ProfileBench bench(config);
  bench.run(300 * kMsNs);
  EXPECT_EQ(bench.last(0x021), "021#0000000001000100");
  odrive_enable(bench);
  bench.run(100 * kMsNs, kOdriveForward);
  bench.run(500 * kMsNs);  // nothing fed for 500 ms: still running, as no watchdog is enabled
  EXPECT_TRUE(bench.node_.front_end()->enabled());
}

TEST(RobotSimProfiles, OdriveSetLimitsBelowTheCommissionedLimitClampsTheAxis) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::odrive));
  odrive_enable(bench);
  // Set_Limits node 1 (0x02F): Velocity_Limit 1.0 turn/s (0x3F800000), Current_Limit 10 A
  // (0x41200000).
  bench.send("02F#0000803F00002041");
  bench.run(100 * kMsNs, kOdriveForward);  // 2 turn/s asked
  // 1 motor turn/s through gear 10: 0.2 pi rad/s on the left; the right axis still at 2.
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 0.2 * kPi, 1e-6);
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 0.4 * kPi, 1e-6);
  EXPECT_EQ(bench.node_.front_end()->velocity_limit_clamps(), 10u);  // one per Set_Input_Vel
}

// 0x1016:1 = node 5, 100 ms (LE 64 00 05 00) on node 1.
void cia402_monitor_node5(ProfileBench& bench) {
  bench.exchange("601#2316100164000500");
  EXPECT_EQ(bench.last(0x581), "581#6016100100000000");
}

TEST(RobotSimProfiles, Cia402LostMasterHeartbeatIsLoggedWithItsReaction) {
  ProfileBench bench(profile_config(firmware::DriveProfileType::cia402));
  bench.run(5 * kMsNs);
  bench.exchange("601#2B07600003000000");  // 0x6007 = 3: quick stop
  cia402_monitor_node5(bench);
  cia402_enable_by_sdo(bench);
  ASSERT_TRUE(bench.node_.front_end()->enabled());
  const hal::TimeNs fed_ns = bench.now_ns();
  bench.exchange("705#05");  // the master's heartbeat, received at fed_ns: monitoring starts
  bench.run(200 * kMsNs);    // then it dies
  // EMCY 0x081: 0x8130 heartbeat error, register 0x11.
  ASSERT_FALSE(bench.with_id(0x081).empty());
  EXPECT_EQ(to_cansend(bench.with_id(0x081).front().frame), "081#3081110000000000");
  EXPECT_EQ(bench.with_id(0x081).front().t_ns, fed_ns + 101 * kMsNs);
  EXPECT_EQ(bench.node_.model().left_wheel_radps(), 0.0);                 // 0x6085 = 0: a step to 0
  EXPECT_NEAR(bench.node_.model().right_wheel_radps(), 2.0 * kPi, 1e-6);  // not monitoring
  const std::vector<std::string> events = drive_events(bench);
  ASSERT_EQ(events.size(), 3u);
  const std::string at = std::to_string((fed_ns + 101 * kMsNs) / kMsNs) + " ms ";
  // Lost while OPERATION ENABLED (0x0637); the reaction leaves it in QUICK STOP ACTIVE (0x0217).
  EXPECT_EQ(events[0], at + "node=1 event=heartbeat_lost detail=5 emcy=0x8130 state=0x0637");
  EXPECT_EQ(events[1], at + "node=1 event=abort_connection detail=3 emcy=0x8130 state=0x0217");
  EXPECT_NE(events[2].find("node=1 event=motor_stopped"), std::string::npos) << events[2];
}

TEST(RobotSimProfiles, Cia402InjectedMissingObjectsAreAbsentOnTheLeftDrive) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  for (FaultKind kind : {FaultKind::cia402_unsupported_1016, FaultKind::cia402_unsupported_1400_05,
                         FaultKind::cia402_unsupported_6080}) {
    ASSERT_TRUE(add_fault(config, {0.0, kind, 0.0, 0.5}).has_value());  // for the whole run
  }
  ProfileBench bench(config);
  bench.run(5 * kMsNs);
  bench.exchange("601#2316100164000500");
  EXPECT_EQ(bench.last(0x581), "581#8016100100000206");  // 0x06020000
  bench.exchange("601#2B00140532000000");
  EXPECT_EQ(bench.last(0x581), "581#8000140511000906");  // 0x06090011
  bench.exchange("601#4080600000000000");
  EXPECT_EQ(bench.last(0x581), "581#8080600000000206");
  bench.exchange("602#2316100164000500");
  EXPECT_EQ(bench.last(0x582), "582#6016100100000000");  // node 2 has them
}

TEST(RobotSimProfiles, Cia402MaxMotorSpeedAtPowerOnIsTheModelsClamp) {
  SimConfig config = profile_config(firmware::DriveProfileType::cia402);
  config.model.max_wheel_speed_radps = 1.0;  // 1 rad/s * 10 / (2 pi) * 60 = 95.5 rpm -> 96
  ProfileBench bench(config);
  bench.run(5 * kMsNs);
  bench.exchange("601#4080600000000000");
  EXPECT_EQ(bench.last(0x581), "581#4380600060000000");             // 0x6080 = 96 (0x60)
  cia402_enable_by_sdo(bench);                                      // 600 rpm asked
  EXPECT_NEAR(bench.node_.model().left_wheel_radps(), 1.0, 1e-9);   // the model's clamp binds
  EXPECT_EQ(bench.node_.front_end()->velocity_limit_clamps(), 2u);  // 600 and -600 were cut
  config.cia402_max_motor_speed = 50.0;
  ProfileBench set(config);
  set.run(5 * kMsNs);
  set.exchange("601#4080600000000000");
  EXPECT_EQ(set.last(0x581), "581#4380600032000000");  // [sim] cia402_max_motor_speed = 50
}

TEST(RobotSimProfiles, SimConfigReadsTheDriveParameters) {
  const auto config = parse_sim_config(
      "[drive]\nprofile = \"odrive\"\n[sim]\nodrive_watchdog_at_power_up = false\n"
      "odrive_vel_limit_turns_per_s = 3.5\ncia402_max_motor_speed = 3000\n");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_FALSE(config->odrive_watchdog_at_power_up);
  EXPECT_EQ(config->odrive_vel_limit_turns_per_s, 3.5);
  EXPECT_EQ(config->cia402_max_motor_speed, 3000.0);
  EXPECT_TRUE(parse_sim_config("")->odrive_watchdog_at_power_up);
  const auto bad = parse_sim_config("[sim]\nodrive_watchdog_at_power_up = 1\n");
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().message(), "sim.odrive_watchdog_at_power_up must be true or false");
  const auto fault = parse_fault("cia402_unsupported_1400_05@0:0");
  ASSERT_TRUE(fault.has_value());
  EXPECT_EQ(fault->kind, FaultKind::cia402_unsupported_1400_05);
}

}  // namespace
}  // namespace tclf::robot_sim
