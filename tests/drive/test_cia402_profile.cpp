// The cia402 drive profile (the services composed: cia402_profile.hpp) against a small scripted
// fake CiA 402 node (cia402_fake_node.hpp). Every frame the profile must send, and every frame
// the fake node answers with, is a golden string in cansend notation (ID#DATA, hex), derived by
// hand from CiA 301 v4.2 / CiA 402 in the comments; the test does not use the profile's own
// encoders to build them. Each service alone: test_cia402_<service>.cpp; the configuration
// table's frames for the documented config: test_cia402_config_table.cpp.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <expected>
#include <numbers>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "alloc_counter.hpp"
#include "cia402_bench.hpp"
#include "tclf/firmware/drive/cia402_profile.hpp"

namespace tclf::firmware::drive {
namespace {

using namespace test;  // NOLINT: text, parse, Recorder, FakeNode, with_id, kMs
using Phase = Cia402Profile::NodePhase;

FirmwareConfig cia402_config() {
  FirmwareConfig config;
  config.drive.profile = DriveProfileType::cia402;
  config.drive.left_node_id = 1;
  config.drive.right_node_id = 2;
  config.drive.left_sign = 1;
  config.drive.right_sign = -1;
  config.drive.gear_ratio = 1.0;
  config.drive.velocity_unit = DriveVelocityUnit::rpm;
  config.drive.cia402_mode = Cia402Mode::profile_velocity;
  config.loop.period_ms = 10;
  return config;
}

// What validate() (validated_config.hpp) asks of a cia402 config: validate_config's rules, then
// the profile's own.
std::expected<void, Error> validated(const FirmwareConfig& config) {
  if (auto rules = validate_config(config); !rules) return rules;
  return Cia402Profile::validate(config);
}

// ---- golden frames --------------------------------------------------------------------------

TEST(Cia402Profile, StartUpFramesThenNmtStartRpdoAndSync) {
  Bench b(cia402_config());
  // First write: the firmware's boot-up (0x700 + master_node_id 127 = 0x77F, data 00, CiA 301
  // §7.2.8.3.2.1), then NMT reset communication (§7.2.8.3.1: byte 0 = 0x82, byte 1 = node ID).
  EXPECT_EQ(b.write(), (std::vector<std::string>{"77F#00", "000#8201", "000#8202"}));
  // Boot-up of the nodes: 0x700+id, one byte 00.
  EXPECT_TRUE(b.rx("701#00"));
  EXPECT_TRUE(b.rx("702#00"));
  EXPECT_EQ(b.profile.phase(kLeft), Phase::configuring);
  // The first row of the table: 0x6060 = 3, INTEGER8: download initiate, expedited, size
  // indicated, 1 byte: 001 0 11 1 1 = 0x2F; index LE 60 60, sub 00, data 03.
  b.now += 10 * kMs;
  const auto first = b.write();
  EXPECT_EQ(with_id(first, "601#"), std::vector<std::string>{"601#2F60600003000000"});
  EXPECT_EQ(with_id(first, "602#"), std::vector<std::string>{"602#2F60600003000000"});
  // The fake nodes answer the rest (the rows, frame by frame: test_cia402_config_table.cpp).
  b.nodes_react();
  b.now += 10 * kMs;
  for (int i = 0; i < 200 && b.profile.phase(kRight) != Phase::operational; ++i) b.cycle();
  ASSERT_EQ(b.profile.phase(kLeft), Phase::operational) << b.profile.fault_message();
  ASSERT_EQ(b.profile.phase(kRight), Phase::operational) << b.profile.fault_message();
  EXPECT_EQ(b.profile.config_step(kLeft), b.profile.config_step_count());
  // NMT start (byte 0 = 0x01, node ID), then RPDO1 (controlword LE16 + target velocity LE32):
  // enable false -> shutdown 0x0006, velocity 0; then SYNC, DLC 0. (No heartbeat due: the boot
  // was at 0 ms and the heartbeat is every 50 ms.)
  std::vector<std::string> out;
  for (const std::string& f : b.write()) {
    if (!f.starts_with("77F#")) out.push_back(f);
  }
  EXPECT_EQ(out, (std::vector<std::string>{"000#0101", "000#0102", "201#060000000000",
                                           "202#060000000000", "080#"}));
  b.now += 10 * kMs;
  out.clear();
  for (const std::string& f : b.write()) {
    if (!f.starts_with("77F#")) out.push_back(f);
  }
  EXPECT_EQ(out, (std::vector<std::string>{"201#060000000000", "202#060000000000", "080#"}));
}

// The firmware's heartbeat: boot-up once, then NMT state operational (05) every P = 5 loop
// periods = 50 ms (cia402_monitoring.hpp), whatever the drives do.
TEST(Cia402Profile, FirmwareHeartbeatIsBootUpThen05Every50Ms) {
  Bench b(cia402_config());
  std::vector<std::pair<hal::TimeNs, std::string>> heartbeats;
  for (int i = 0; i < 30; ++i) {
    b.cycle();
    for (const std::string& f : with_id(b.sent(), "77F#")) heartbeats.emplace_back(b.now, f);
  }
  // cycle() advanced now after the write: the frame went out at now - 10 ms.
  const std::vector<std::pair<hal::TimeNs, std::string>> expected{
      {10 * kMs, "77F#00"},  {60 * kMs, "77F#05"},  {110 * kMs, "77F#05"},
      {160 * kMs, "77F#05"}, {210 * kMs, "77F#05"}, {260 * kMs, "77F#05"}};
  EXPECT_EQ(heartbeats, expected);
}

// With the defaults every drive is told to watch the firmware, and reads it back: 0x6007 = 3
// (quick stop), 0x1016:01 = 127 << 16 | 120 ms, 0x1400:05 = 50 ms.
TEST(Cia402Profile, DrivesAreToldToWatchTheFirmwareByDefault) {
  const FirmwareConfig config = cia402_config();
  ASSERT_EQ(config.drive.master_node_id, 127);
  ASSERT_EQ(config.drive.cia402_monitoring, Cia402Monitoring::required);
  ASSERT_TRUE(validated(config).has_value());
  Bench b(config);
  b.bring_up();
  for (const FakeNode& node : b.nodes) {
    EXPECT_EQ(node.value(0x6007, 0x00), 3u);
    EXPECT_EQ(node.value(0x1016, 0x01), 0x007F0078u);
    EXPECT_EQ(node.value(0x1400, 0x05), 50u);
  }
  using cia402::StepOutcome;
  const Cia402Profile::Monitoring m = b.profile.monitoring(kRight);
  EXPECT_EQ(m.heartbeat_consumer, StepOutcome::verified);
  EXPECT_EQ(m.abort_connection, StepOutcome::verified);
  EXPECT_EQ(m.rpdo_deadline, StepOutcome::verified);
  EXPECT_TRUE(b.enable().ready) << b.profile.fault_message();
}

TEST(Cia402Profile, CyclicSyncVelocityModeWrites9) {
  FirmwareConfig config = cia402_config();
  config.drive.cia402_mode = Cia402Mode::cyclic_sync_velocity;
  Bench b(config);
  b.write();
  b.rx("701#00");
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(), "601#"), std::vector<std::string>{"601#2F60600009000000"});
}

TEST(Cia402Profile, ControlwordWalkOnTheRpdoThenVelocityInRpm) {
  Bench b(cia402_config());
  for (FakeNode& n : b.nodes) n.follow_controlword = false;  // statuswords scripted here
  b.bring_up();
  DriveSetpoint sp;
  sp.enable = true;
  sp.wheel_radps = {1.0, 1.0};
  // Switch on disabled (0x0250: bit 6 | voltage enabled bit 4 | remote bit 9): shutdown 0x06.
  auto out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#060000000000"});
  // Ready to switch on 0x0231 ((sw & 0x6F) == 0x21): switch on 0x07.
  b.rx("181#310200000000");
  b.rx("182#310200000000");
  b.now += 10 * kMs;
  out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#070000000000"});
  EXPECT_FALSE(b.profile.poll(b.now).ready);
  // Switched on 0x0233 ((sw & 0x6F) == 0x23): enable operation 0x0F, still velocity 0.
  b.rx("181#330200000000");
  b.rx("182#330200000000");
  b.now += 10 * kMs;
  out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#0F0000000000"});
  // Only the left one reaches operation enabled 0x0237: not ready, still velocity 0.
  b.rx("181#370200000000");
  b.now += 10 * kMs;
  out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#0F0000000000"});
  EXPECT_FALSE(b.profile.poll(b.now).ready);
  b.rx("182#370200000000");
  EXPECT_TRUE(b.profile.poll(b.now).ready);
  b.now += 10 * kMs;
  out = b.write(sp);
  // 1 rad/s at the wheel, gear 1: 60/2π = 9.549 rpm -> 10 = 0x0000000A; the right drive is
  // mirrored (right_sign = -1): -10 = 0xFFFFFFF6.
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#0F000A000000"});
  EXPECT_EQ(with_id(out, "202#"), std::vector<std::string>{"202#0F00F6FFFFFF"});
  // Quick stop: controlword 0x0002 (bit 2 = 0), velocity 0.
  sp.quick_stop = true;
  b.now += 10 * kMs;
  out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#020000000000"});
  EXPECT_EQ(with_id(out, "202#"), std::vector<std::string>{"202#020000000000"});
  // Disable: shutdown 0x0006, velocity 0.
  sp.quick_stop = false;
  sp.enable = false;
  b.now += 10 * kMs;
  out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#060000000000"});
  EXPECT_EQ(b.profile.fault(), DriveFault::none) << b.profile.fault_message();
}

TEST(Cia402Profile, SyncProducerFollowsSyncPeriod) {
  FirmwareConfig config = cia402_config();
  config.drive.sync_period_ms = 20;  // every other 10 ms cycle
  Bench b(config);
  b.bring_up();
  int syncs = 0;
  int rpdos = 0;
  for (int i = 0; i < 20; ++i) {
    b.cycle();
    for (const std::string& f : b.sent()) {
      syncs += f == "080#" ? 1 : 0;
      rpdos += f.starts_with("201#") ? 1 : 0;
    }
  }
  EXPECT_EQ(syncs, 10);
  EXPECT_EQ(rpdos, 20);  // the RPDO goes out every cycle; the drive applies it at the next SYNC
  // sync_period_ms = 0: one SYNC per write(), i.e. per loop period.
  Bench c(cia402_config());
  c.bring_up();
  syncs = 0;
  for (int i = 0; i < 20; ++i) {
    c.cycle();
    for (const std::string& f : c.sent()) syncs += f == "080#" ? 1 : 0;
  }
  EXPECT_EQ(syncs, 20);
}

// The odometry's sample period (position_sample_period_ns) is the shortest interval between the
// SYNCs the profile sends: S, or for an S that is no multiple of the loop period the multiple
// below it (SYNCs go out with a write()).
TEST(Cia402Profile, PositionSamplePeriodIsTheShortestSyncInterval) {
  for (const std::int32_t sync_ms : {0, 20, 15, 25, 50}) {
    FirmwareConfig config = cia402_config();
    config.drive.sync_period_ms = sync_ms;
    Bench b(config);
    b.bring_up();
    hal::TimeNs last_ns = -1;
    hal::TimeNs shortest_ns = INT64_MAX;
    for (int i = 0; i < 60; ++i) {
      const hal::TimeNs now_ns = b.now;
      b.cycle();
      const std::vector<std::string> sent = b.sent();
      if (std::find(sent.begin(), sent.end(), "080#") == sent.end()) continue;
      if (last_ns >= 0) shortest_ns = std::min(shortest_ns, now_ns - last_ns);
      last_ns = now_ns;
    }
    EXPECT_EQ(b.profile.position_sample_period_ns(), shortest_ns) << "sync_period_ms " << sync_ms;
  }
}

TEST(Cia402Profile, UnsizedUploadAndStaleResponsesAreHandled) {
  Bench b(cia402_config());
  b.write();
  b.rx("701#00");
  b.now += 10 * kMs;
  b.write();  // 0x6060
  // An answer for another multiplexer is not the answer to 0x6060: ignored, counted.
  b.rx("581#6017100000000000");
  EXPECT_EQ(b.profile.config_step(kLeft), 0u);
  b.rx("581#6060600000000000");
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(), "601#"), std::vector<std::string>{"601#4061600000000000"});
  // Expedited upload, size not indicated: 010 0 00 1 0 = 0x42; data 03.
  b.rx("581#4261600003000000");
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(), "601#"), std::vector<std::string>{"601#2B17100064000000"});
  EXPECT_EQ(b.profile.fault(), DriveFault::none);
  b.profile.poll(b.now);
  EXPECT_EQ(b.profile.stats().stale_sdo_responses, 1u);
}

// ---- faults ---------------------------------------------------------------------------------

void expect_no_motion(Bench& b, const DriveInputs& in) {
  EXPECT_FALSE(in.ready);
  DriveSetpoint sp;
  sp.enable = true;
  sp.wheel_radps = {2.0, 2.0};
  b.now += 10 * kMs;
  const auto out = b.write(sp);
  for (const std::string& f : out) {
    if (f.starts_with("201#") || f.starts_with("202#")) {
      EXPECT_EQ(f.substr(3), "#020000000000") << "quick stop, velocity 0 in fault: " << f;
    }
  }
}

TEST(Cia402Profile, SdoAbortOn6060IsAFaultWithItsCodeAndName) {
  Bench b(cia402_config());
  b.nodes[0].abort(0x6060, 0x00, 0x06090030);
  b.write();
  b.rx("701#00");
  b.rx("702#00");
  b.now += 10 * kMs;
  b.write();
  // Abort transfer: 0x80, multiplexer 60 60 00, abort code 0x06090030 LE.
  EXPECT_TRUE(b.rx("581#8060600030000906"));
  DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 0x06090030u);
  EXPECT_EQ(in.fault_node, 1);
  const std::string message(b.profile.fault_message());
  EXPECT_NE(message.find("0x6060:00"), std::string::npos) << message;
  EXPECT_NE(message.find("value range of parameter exceeded"), std::string::npos) << message;
  EXPECT_NE(message.find("node 1: SDO write 0x6060:00 (modes of operation) = 3 aborted with "
                         "0x06090030"),
            std::string::npos)
      << message;
  EXPECT_EQ(b.profile.phase(kLeft), Phase::lost);
  // Node 1 gets no more configuration; node 2 goes on and runs, but never with motion.
  for (int i = 0; i < 40; ++i) {
    b.cycle();
    EXPECT_TRUE(with_id(b.sent(), "601#").empty());
  }
  b.started = true;
  in = b.enable();
  EXPECT_FALSE(in.ready);
  expect_no_motion(b, in);
  EXPECT_EQ(b.profile.fault(), DriveFault::sdo_abort);  // the first cause stays
}

TEST(Cia402Profile, SdoWithoutAnswerIsRetriedThenTimesOut) {
  Bench b(cia402_config());  // sdo_timeout_ms = 100, sdo_retries = 2
  b.nodes[0].silence(0x6060, 0x00);
  int requests = 0;
  std::vector<std::string> aborts;
  for (int i = 0; i < 60; ++i) {
    b.cycle();
    for (const std::string& f : with_id(b.sent(), "601#")) {
      if (f == "601#2F60600003000000") ++requests;
      if (f.starts_with("601#80")) aborts.push_back(f);
    }
  }
  EXPECT_EQ(requests, 3);  // 1 + 2 retries
  // Each timeout aborts the transfer with 0x05040000 "SDO protocol timed out" LE = 00 00 04 05
  // (the two before the retries, and the last one).
  EXPECT_EQ(aborts, std::vector<std::string>(3, "601#8060600000000405"));
  const DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::sdo_timeout);
  EXPECT_EQ(in.fault_code, 0x05040000u);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_NE(std::string(b.profile.fault_message()).find("3 tries"), std::string::npos)
      << b.profile.fault_message();
}

TEST(Cia402Profile, ModeDisplayMismatchIsAFault) {
  Bench b(cia402_config());
  b.nodes[0].mode_display = 1;  // profile position: the drive did not take mode 3
  for (int i = 0; i < 100; ++i) b.cycle();
  const DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::drive_reported);
  EXPECT_EQ(in.fault_code, 1u);
  EXPECT_NE(std::string(b.profile.fault_message())
                .find("0x6061:00 (modes of operation display) reads 1, not 3"),
            std::string::npos)
      << b.profile.fault_message();
}

TEST(Cia402Profile, NoBootUpIsABootTimeout) {
  Bench b(cia402_config());
  b.write();              // reset communication; nobody answers
  b.now += 10'001 * kMs;  // boot_timeout_ms = 10000
  const DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::boot_timeout);
  EXPECT_FALSE(in.ready);
}

TEST(Cia402Profile, HeartbeatThatStopsIsAFaultThenReinitAfterReset) {
  Bench b(cia402_config());
  b.bring_up();
  DriveInputs in = b.enable();
  ASSERT_TRUE(in.ready);
  EXPECT_TRUE(in.status.fresh);
  b.nodes[1].heartbeat = false;
  DriveSetpoint sp;
  sp.enable = true;
  for (int i = 0; i < 40 && in.fault == DriveFault::none; ++i) in = b.cycle(sp);
  EXPECT_EQ(in.fault, DriveFault::heartbeat_timeout);
  EXPECT_EQ(in.fault_node, 2);
  // A drive fault, not a tripped stream: a trip would hold the reset that clears it.
  EXPECT_FALSE(in.status.tripped);
  EXPECT_FALSE(in.status.fresh);
  expect_no_motion(b, in);
  // The lost node may still be powered and turning: it keeps getting quick stop (0x0002) and
  // target velocity 0, with the SYNC that applies them.
  const auto stopping = b.write(sp);
  EXPECT_EQ(with_id(stopping, "202#"), std::vector<std::string>{"202#020000000000"});
  EXPECT_EQ(with_id(stopping, "080#"), std::vector<std::string>{"080#"});
  // fault_reset: node 2 is re-initialised from NMT reset communication.
  b.nodes[1].heartbeat = true;
  sp.fault_reset = true;
  b.now += 10 * kMs;
  const auto out = b.write(sp);
  EXPECT_EQ(with_id(out, "000#"), std::vector<std::string>{"000#8202"});
  EXPECT_EQ(b.profile.fault(), DriveFault::none);
}

TEST(Cia402Profile, EmcyOvercurrentIsAFaultWithCodeAndRegister) {
  Bench b(cia402_config());
  b.bring_up();
  ASSERT_TRUE(b.enable().ready);
  // EMCY of node 1: 0x081, code 0x2310 LE = 10 23, error register 0x02 (current), 5 bytes 0.
  EXPECT_TRUE(b.rx("081#1023020000000000"));
  const DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::emergency);
  EXPECT_EQ(in.fault_code, 0x2310u);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_EQ(b.profile.last_emergency(kLeft).error_register, 0x02);
  EXPECT_NE(std::string(b.profile.fault_message()).find("current, device output side"),
            std::string::npos)
      << b.profile.fault_message();
  expect_no_motion(b, in);
  // An EMCY "error reset / no error" (code 0000) is not a fault.
  Bench c(cia402_config());
  c.bring_up();
  c.rx("081#0000000000000000");
  EXPECT_EQ(c.profile.poll(c.now).fault, DriveFault::none);
}

TEST(Cia402Profile, StatuswordFaultBitThenFaultResetEdgeAndWalk) {
  Bench b(cia402_config());
  b.bring_up();
  ASSERT_TRUE(b.enable().ready);
  b.nodes[0].fault = true;  // statusword 0x0238: fault ((sw & 0x4F) == 0x08)
  DriveSetpoint sp;
  sp.enable = true;
  DriveInputs in = b.cycle(sp);
  EXPECT_EQ(in.fault, DriveFault::drive_reported);
  EXPECT_EQ(in.fault_code, 0x0238u);
  EXPECT_EQ(in.fault_node, 1);
  expect_no_motion(b, in);
  b.nodes_react();
  // The cause is gone; the operator resets: controlword 0x0080 (bit 7 rises from 0x0002).
  b.nodes[0].fault = false;
  b.nodes[0].statusword = 0x0218;  // still latched in the drive until the reset edge
  sp.fault_reset = true;
  b.now += 10 * kMs;
  auto out = b.write(sp);
  EXPECT_EQ(with_id(out, "201#"), std::vector<std::string>{"201#800000000000"});
  b.nodes_react();
  sp.fault_reset = false;
  for (int i = 0; i < 10 && !in.ready; ++i) in = b.cycle(sp);
  EXPECT_TRUE(in.ready) << b.profile.fault_message();
  EXPECT_EQ(in.fault, DriveFault::none);
}

TEST(Cia402Profile, LeavingOperationEnabledIsAFault) {
  Bench b(cia402_config());
  b.bring_up();
  ASSERT_TRUE(b.enable().ready);
  b.nodes[1].follow_controlword = false;
  b.nodes[1].statusword = 0x0250;  // switch on disabled, no fault bit (e.g. STO opened)
  DriveSetpoint sp;
  sp.enable = true;
  const DriveInputs in = b.cycle(sp);
  EXPECT_EQ(in.fault, DriveFault::left_operation);
  EXPECT_EQ(in.fault_node, 2);
}

TEST(Cia402Profile, HeartbeatLeavingNmtOperationalIsAFault) {
  Bench b(cia402_config());
  b.bring_up();
  ASSERT_TRUE(b.enable().ready);  // the heartbeats said 05 (operational) meanwhile
  EXPECT_TRUE(b.rx("702#7F"));    // pre-operational: someone sent NMT enter pre-operational
  const DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::left_operation);
  EXPECT_EQ(in.fault_code, 0x7Fu);
  EXPECT_EQ(in.fault_node, 2);
}

TEST(Cia402Profile, TransitionThatNeverHappensIsAStateTimeout) {
  Bench b(cia402_config());
  b.bring_up();
  for (FakeNode& n : b.nodes) {
    n.follow_controlword = false;
    n.statusword = 0x0250;  // stays switch on disabled
  }
  DriveSetpoint sp;
  sp.enable = true;
  DriveInputs in;
  int cycles = 0;
  for (; cycles < 200 && in.fault == DriveFault::none; ++cycles) in = b.cycle(sp);
  EXPECT_EQ(in.fault, DriveFault::state_timeout);
  EXPECT_GE(cycles, 100);  // shutdown_timeout_ms = 1000
  EXPECT_LE(cycles, 103);
  EXPECT_NE(std::string(b.profile.fault_message()).find("drive.shutdown_timeout_ms"),
            std::string::npos);
}

TEST(Cia402Profile, RebootMidRunIsAFaultThenFullReinitialisation) {
  Bench b(cia402_config());
  b.bring_up();
  ASSERT_TRUE(b.enable().ready);
  EXPECT_TRUE(b.rx("701#00"));  // boot-up of node 1 while running
  DriveInputs in = b.profile.poll(b.now);
  EXPECT_EQ(in.fault, DriveFault::rebooted);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_EQ(b.profile.phase(kLeft), Phase::lost);
  expect_no_motion(b, in);
  // fault_reset: reset communication, then the whole configuration again, then NMT start.
  DriveSetpoint sp;
  sp.fault_reset = true;
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(sp), "000#"), std::vector<std::string>{"000#8201"});
  b.rx("701#00");
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(), "601#"), std::vector<std::string>{"601#2F60600003000000"});
  b.nodes_react();
  for (int i = 0; i < 40 && b.profile.phase(kLeft) != Phase::operational; ++i) b.cycle();
  ASSERT_EQ(b.profile.phase(kLeft), Phase::operational);
  b.now += 10 * kMs;
  EXPECT_EQ(with_id(b.write(), "000#"), std::vector<std::string>{"000#0101"});
  b.nodes_react();
  EXPECT_TRUE(b.enable().ready);
  EXPECT_EQ(b.profile.stats().reinitialisations, 1u);
}

// ---- the drives watch the firmware (refuse to enable an unmonitored drive) -------------------

// Bring up, then try to enable: the outcome for the monitoring tests.
DriveInputs bring_up_and_enable(Bench& b) {
  b.bring_up();
  return b.enable();
}

// A drive without 0x1016 would keep its last setpoint if the firmware died: it is not enabled.
TEST(Cia402Profile, ADriveThatCannotWatchTheHeartbeatIsNotEnabled) {
  Bench b(cia402_config());
  b.nodes[0].abort(0x1016, 0x01, 0x06020000);  // object does not exist
  const DriveInputs in = bring_up_and_enable(b);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 0x06020000u);
  EXPECT_EQ(in.fault_node, 1);
  EXPECT_EQ(b.profile.phase(kLeft), Phase::lost);
  const std::string message(b.profile.fault_message());
  EXPECT_NE(message.find("node 1: SDO write 0x1016:01 (consumer heartbeat time) = 0x007F0078 "
                         "aborted with 0x06020000 (object does not exist in the object "
                         "dictionary)"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("cannot watch the firmware"), std::string::npos) << message;
  EXPECT_NE(message.find("drive.cia402_monitoring = \"allow_unmonitored\""), std::string::npos)
      << message;
  expect_no_motion(b, in);
}

// A drive that takes the write but holds something else is refused too (read-back, CiA 301
// §7.2.4.3.6 upload: 0x43 = 4 bytes, data 00000000).
TEST(Cia402Profile, AConsumerTimeThatReadsBackOtherwiseIsRefused) {
  Bench b(cia402_config());
  b.nodes[1].read_back(0x1016, 0x01, 0);
  const DriveInputs in = bring_up_and_enable(b);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::drive_reported);
  EXPECT_EQ(in.fault_code, 0u);
  EXPECT_EQ(in.fault_node, 2);
  EXPECT_NE(std::string(b.profile.fault_message())
                .find("node 2: 0x1016:01 (consumer heartbeat time) reads 0x00000000, not "
                      "0x007F0078"),
            std::string::npos)
      << b.profile.fault_message();
}

// 0x6007 must read back 3 (quick stop); 1 (fault signal) would leave the stop to the drive's
// fault reaction.
TEST(Cia402Profile, AnAbortConnectionCodeThatReadsBackOtherwiseIsRefused) {
  Bench b(cia402_config());
  b.nodes[0].read_back(0x6007, 0x00, 1);
  const DriveInputs in = bring_up_and_enable(b);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::drive_reported);
  EXPECT_EQ(in.fault_code, 1u);
  EXPECT_NE(std::string(b.profile.fault_message()).find("0x6007:00"), std::string::npos);
}

// Explicitly allowed: the drive runs unmonitored, and says so.
TEST(Cia402Profile, AllowUnmonitoredEnablesADriveThatCannotWatch) {
  FirmwareConfig config = cia402_config();
  config.drive.cia402_monitoring = Cia402Monitoring::allow_unmonitored;
  ASSERT_TRUE(validated(config).has_value());
  Bench b(config);
  b.nodes[0].abort(0x1016, 0x01, 0x06020000);
  b.nodes[0].abort(0x6007, 0x00, 0x06020000);
  b.nodes[0].abort(0x1400, 0x05, 0x06090030);
  const DriveInputs in = bring_up_and_enable(b);
  EXPECT_TRUE(in.ready) << b.profile.fault_message();
  EXPECT_EQ(in.fault, DriveFault::none);
  using cia402::StepOutcome;
  EXPECT_EQ(b.profile.monitoring(kLeft).heartbeat_consumer, StepOutcome::refused);
  EXPECT_EQ(b.profile.monitoring(kLeft).abort_connection, StepOutcome::refused);
  EXPECT_EQ(b.profile.monitoring(kLeft).rpdo_deadline, StepOutcome::refused);
  EXPECT_EQ(b.profile.monitoring(kRight).heartbeat_consumer, StepOutcome::verified);
}

// 0x1400:05 is optional (CiA 301 v4.2): "does not exist" is "not supported", the heartbeat
// remains; any other refusal of it is a refusal of the monitoring.
TEST(Cia402Profile, AnRpdoDeadlineTheDriveDoesNotHaveIsAllowedOtherRefusalsAreNot) {
  for (const std::uint32_t absent : {0x06020000U, 0x06090011U}) {
    Bench b(cia402_config());
    b.nodes[0].abort(0x1400, 0x05, absent);
    const DriveInputs in = bring_up_and_enable(b);
    EXPECT_TRUE(in.ready) << b.profile.fault_message();
    EXPECT_EQ(b.profile.monitoring(kLeft).rpdo_deadline, cia402::StepOutcome::absent);
    EXPECT_EQ(b.profile.monitoring(kLeft).heartbeat_consumer, cia402::StepOutcome::verified);
  }
  Bench b(cia402_config());
  b.nodes[0].abort(0x1400, 0x05, 0x06090030);  // value range exceeded
  const DriveInputs in = bring_up_and_enable(b);
  EXPECT_FALSE(in.ready);
  EXPECT_EQ(in.fault, DriveFault::sdo_abort);
  EXPECT_EQ(in.fault_code, 0x06090030u);
}

// master_node_id = 0 (no heartbeat) is only a config that says the drives run unmonitored.
TEST(Cia402Profile, NoFirmwareHeartbeatOnlyWithAllowUnmonitored) {
  FirmwareConfig config = cia402_config();
  config.drive.master_node_id = 0;
  const auto refused = validated(config);
  ASSERT_FALSE(refused.has_value());
  EXPECT_EQ(refused.error().message(),
            "drive.master_node_id = 0 produces no heartbeat, so no drive could stop by itself "
            "when the firmware dies: set an unused node ID (127 by default), or "
            "drive.cia402_monitoring = \"allow_unmonitored\" to run the drives unmonitored");
  config.drive.cia402_monitoring = Cia402Monitoring::allow_unmonitored;
  ASSERT_TRUE(validated(config).has_value());
  Bench b(config);
  b.bring_up();
  EXPECT_TRUE(b.enable().ready);
  EXPECT_EQ(b.nodes[0].value(0x1016, 0x01), 0xDEADBEEFu);  // never written
  for (int i = 0; i < 20; ++i) {
    b.cycle();
    EXPECT_TRUE(with_id(b.sent(), "700#").empty());
    EXPECT_TRUE(with_id(b.sent(), "77F#").empty());
  }
}

// ---- units and odometry ---------------------------------------------------------------------

TEST(Cia402Profile, VelocityUnitsRoundTrip) {
  FirmwareConfig config = cia402_config();
  {
    const Cia402Profile p(Cia402Profile::params_from(config));
    // rpm, gear 1: 1 rad/s -> 9.549 -> 10 rpm -> 10·2π/60 = 1.047 rad/s; right mirrored.
    const auto applied = p.as_applied({1.0, 1.0});
    EXPECT_NEAR(applied[kLeft], 10 * 2 * std::numbers::pi / 60, 1e-12);
    EXPECT_NEAR(applied[kRight], 10 * 2 * std::numbers::pi / 60, 1e-12);
    EXPECT_EQ(p.units().velocity_to_drive(1.0, 1), 10);
    EXPECT_EQ(p.units().velocity_to_drive(1.0, -1), -10);
    EXPECT_EQ(p.units().velocity_to_drive(std::nan(""), 1), 0);
  }
  config.drive.velocity_unit = DriveVelocityUnit::increments_per_s;
  config.drive.gear_ratio = 16.0;
  config.drive.encoder_increments_per_rev = 4096;
  {
    const Cia402Profile p(Cia402Profile::params_from(config));
    // 1 rad/s · 16 · 4096 / 2π = 10430.38 -> 10430 inc/s -> 10430·2π/65536 = 0.999963 rad/s.
    EXPECT_EQ(p.units().velocity_to_drive(1.0, 1), 10430);
    EXPECT_NEAR(p.as_applied({1.0, -1.0})[kLeft], 10430 * 2 * std::numbers::pi / 65536, 1e-12);
    EXPECT_NEAR(p.as_applied({1.0, -1.0})[kRight], -10430 * 2 * std::numbers::pi / 65536, 1e-12);
    // Every as_applied value is a fixed point: encoding it again gives the same integer.
    for (double w = -12.6; w <= 12.6; w += 0.37) {
      const double a = p.as_applied({w, w})[kLeft];
      EXPECT_EQ(p.as_applied({a, a})[kLeft], a);
      EXPECT_LE(std::abs(a - w), 0.5 * 2 * std::numbers::pi / 65536 + 1e-12);
    }
  }
}

TEST(Cia402Profile, PositionActualIsUnwrappedIntoWheelRadians) {
  Bench b(cia402_config());
  b.bring_up();
  b.profile.poll(b.now);
  // Left: 0x7FFFFFF0 then 0x80000010 (+0x20 increments across the INTEGER32 wrap); right
  // mirrored: -0x20 increments is +0x20·2π/4096 rad forward.
  b.rx("181#5002F0FFFF7F");
  b.rx("182#500210000000");
  b.rx("181#500210000080");
  b.rx("182#5002F0FFFFFF");
  const DriveInputs in = b.profile.poll(b.now);
  ASSERT_EQ(in.sample_count, 2u);
  const double step = 0x20 * 2 * std::numbers::pi / 4096;
  // Near 2^31 increments (3.3e6 rad) a double resolves about 5e-10 rad.
  EXPECT_NEAR(in.samples[1].position_rad[kLeft] - in.samples[0].position_rad[kLeft], step, 1e-8);
  EXPECT_NEAR(in.samples[1].position_rad[kRight] - in.samples[0].position_rad[kRight], step, 1e-8);
  EXPECT_TRUE(in.position.fresh);
  EXPECT_TRUE(in.moving);
  // A TPDO too short to hold statusword + position is dropped and counted.
  b.rx("181#5002");
  b.profile.poll(b.now);
  EXPECT_EQ(b.profile.stats().bad_frames, 1u);
}

TEST(Cia402Profile, PositionGoesStaleWithoutTpdo) {
  Bench b(cia402_config());
  b.bring_up();
  EXPECT_TRUE(b.cycle().position.fresh);
  b.started = false;  // the nodes stop answering SYNC
  DriveInputs in;
  for (int i = 0; i < 4; ++i) in = b.cycle();  // odometry_ms = 30
  EXPECT_FALSE(in.position.fresh);
  EXPECT_GT(in.position.age_ns, 30 * kMs);
}

TEST(Cia402Profile, ReceiveIdsAndForeignFrames) {
  const Cia402Profile p(Cia402Profile::params_from(cia402_config()));
  std::array<std::uint32_t, 16> ids{};
  const std::size_t n = p.receive_ids(ids);
  EXPECT_EQ(std::vector<std::uint32_t>(ids.begin(), ids.begin() + static_cast<long>(n)),
            (std::vector<std::uint32_t>{0x081, 0x181, 0x581, 0x701, 0x082, 0x182, 0x582, 0x702}));
  std::array<std::uint32_t, 3> few{};
  EXPECT_EQ(p.receive_ids(few), 3u);
  Bench b(cia402_config());
  EXPECT_FALSE(b.rx("201#060000000000"));  // our own RPDO
  EXPECT_FALSE(b.rx("703#05"));            // another node
  EXPECT_FALSE(b.rx("080#"));              // SYNC
}

TEST(Cia402Profile, TestConfigIsValidAndPdoCobIdCollisionsAreRejected) {
  FirmwareConfig config = cia402_config();
  ASSERT_TRUE(validated(config).has_value()) << validated(config).error().message();
  config.drive.rpdo_cob_id_base = 0x181;
  config.drive.tpdo_cob_id_base = 0x182;  // RPDO1 of node 2 (0x183) = TPDO1 of node 1 (0x183)
  const auto result = validated(config);
  ASSERT_FALSE(result.has_value());
  EXPECT_NE(std::string(result.error().message()).find("same COB-ID 0x183"), std::string::npos)
      << result.error().message();
}

// RPDO1 / TPDO1 = base + node ID stay inside the PDO COB-IDs of CiA 301 (0x181..0x57F).
TEST(Cia402Profile, PdoCobIdsOutsideThePdoRangeAreRejected) {
  FirmwareConfig config = cia402_config();
  config.drive.rpdo_cob_id_base = 0x57E;  // + node 2 = 0x580, the first SDO response
  const auto result = Cia402Profile::validate(config);
  ASSERT_FALSE(result.has_value());
  EXPECT_EQ(result.error().message(),
            "drive.rpdo_cob_id_base = 0x57E / drive.tpdo_cob_id_base = 0x180 plus the node IDs "
            "leave the PDO range 0x181..0x57F");
}

// The firmware's heartbeat (0x700 + master_node_id) must not be a drive's.
TEST(Cia402Profile, AMasterNodeIdOfADriveIsRejected) {
  FirmwareConfig config = cia402_config();
  config.drive.master_node_id = 1;
  const auto result = Cia402Profile::validate(config);
  ASSERT_FALSE(result.has_value());
  EXPECT_EQ(result.error().message(),
            "drive.master_node_id = 1 is a drive's node ID: the firmware's heartbeat needs an ID "
            "of its own");
}

TEST(Cia402Profile, AbortCodesAndEmcyClassesHaveNames) {
  EXPECT_STREQ(canopen::sdo_abort_to_string(0x06090030), "value range of parameter exceeded");
  EXPECT_STREQ(canopen::sdo_abort_to_string(0x06020000),
               "object does not exist in the object dictionary");
  EXPECT_STREQ(canopen::sdo_abort_to_string(0x06010002), "attempt to write a read only object");
  EXPECT_STREQ(canopen::sdo_abort_to_string(0x05040000), "SDO protocol timed out");
  EXPECT_STREQ(canopen::sdo_abort_to_string(0x12345678), "unknown abort code");
  EXPECT_STREQ(canopen::emcy_to_string(0x2310), "current, device output side");
  EXPECT_STREQ(canopen::emcy_to_string(0x4210), "device temperature");
  EXPECT_STREQ(canopen::emcy_to_string(0x5530), "device hardware");
  EXPECT_STREQ(Cia402Profile::to_string(Phase::lost), "lost (re-initialised after fault reset)");
}

TEST(Cia402Profile, StatuswordDecodingFollowsTheStandardMasks) {
  using cia402::PowerState;
  EXPECT_EQ(cia402::decode_statusword(0x0000), PowerState::not_ready_to_switch_on);
  EXPECT_EQ(cia402::decode_statusword(0x0250), PowerState::switch_on_disabled);
  EXPECT_EQ(cia402::decode_statusword(0x0231), PowerState::ready_to_switch_on);
  EXPECT_EQ(cia402::decode_statusword(0x0233), PowerState::switched_on);
  EXPECT_EQ(cia402::decode_statusword(0x0237), PowerState::operation_enabled);
  EXPECT_EQ(cia402::decode_statusword(0x0217), PowerState::quick_stop_active);
  EXPECT_EQ(cia402::decode_statusword(0x021F), PowerState::fault_reaction_active);
  EXPECT_EQ(cia402::decode_statusword(0x0218), PowerState::fault);
}

// ---- odometry samples -------------------------------------------------------------------------

// Both wheels turn alike (node 2 mirrored): every sample must join the two TPDOs of one SYNC.
// One lost TPDO of node 1 once joined its next sample with node 2's previous one for the rest of
// the run (a one-period skew that trips the odometry's plausibility check after a stall).
TEST(Cia402Profile, OneLostTpdoDoesNotSkewTheWheelsSamples) {
  Bench b(cia402_config());
  b.bring_up();
  b.nodes[0].velocity_per_sync = 40;
  b.nodes[1].velocity_per_sync = -40;
  for (int i = 0; i < 5; ++i) (void)b.cycle();
  b.nodes[0].drop_next_tpdo = true;
  std::size_t samples = 0;
  for (int i = 0; i < 20; ++i) {
    const DriveInputs in = b.cycle();
    for (std::size_t k = 0; k < in.sample_count; ++k) {
      const auto& p = in.samples[k].position_rad;
      EXPECT_NEAR(p[kLeft], p[kRight], 1e-12) << "cycle " << i << ": wheels from different SYNCs";
      ++samples;
    }
  }
  EXPECT_GE(samples, 18u) << "the pairing dropped more than the one incomplete SYNC";
}

// ---- no heap after construction ---------------------------------------------------------------

TEST(Cia402Profile, NoHeapInWritePollOnFrameAfterConstruction) {
  Bench b(cia402_config());
  b.nodes[0].velocity_per_sync = 7;
  b.nodes[1].velocity_per_sync = -7;
  DriveSetpoint run;
  run.enable = true;
  run.wheel_radps = {3.0, 3.0};
  DriveSetpoint reset;
  reset.fault_reset = true;
  std::uint64_t faults = 0;
  std::uint64_t ready_cycles = 0;
  {
    tclf::test::AllocationCounter counter;
    // Boot, configure, start, walk, run; then EMCY, reset, reboot mid-run, reset, re-init.
    for (int i = 0; i < 60; ++i) b.cycle();
    b.started = true;
    for (int round = 0; round < 3; ++round) {
      for (int i = 0; i < 300; ++i) {
        const DriveInputs in = b.cycle(run);
        ready_cycles += in.ready ? 1 : 0;
      }
      hal::CanFrame emcy;
      emcy.id = 0x081;
      emcy.dlc = 8;
      emcy.data[0] = 0x10;
      emcy.data[1] = 0x23;
      b.rx(emcy);
      faults += b.cycle(run).fault != DriveFault::none ? 1 : 0;
      b.cycle(reset);
      for (int i = 0; i < 50; ++i) b.cycle(run);
      hal::CanFrame boot;
      boot.id = 0x702;
      boot.dlc = 1;
      b.rx(boot);
      faults += b.cycle(run).fault != DriveFault::none ? 1 : 0;
      b.cycle(reset);
      for (int i = 0; i < 60; ++i) b.cycle();
    }
    EXPECT_EQ(counter.count(), 0u) << "the cia402 profile allocated after construction";
  }
  EXPECT_EQ(faults, 6u);
  EXPECT_GT(ready_cycles, 800u);
  EXPECT_EQ(b.profile.stats().reinitialisations, 3u);
}

}  // namespace
}  // namespace tclf::firmware::drive
