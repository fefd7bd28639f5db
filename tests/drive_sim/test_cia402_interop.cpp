// The firmware's CiA 402 profile (firmware/drive/cia402, the NMT master and SDO client) against
// the simulated drive (tools/drive_sim/cia402, the slave), in lock-step on an in-process bus.
// The two were written independently from CiA 301 / CiA 402 and share no code; each has its own
// golden-frame tests (tests/drive/test_cia402_profile.cpp, test_cia402_slave.cpp). This test
// checks that they agree: the whole configuration, the controlword walk, the setpoints, and that
// every fault the drive can inject is reported by the profile as the right DriveFault.
#include <gtest/gtest.h>

#include <array>
#include <vector>

#include "cia402_pair_config.hpp"
#include "tclf/drive_sim/cia402_slave.hpp"
#include "tclf/firmware/drive/cia402_profile.hpp"

namespace tclf {
namespace {

using drive_sim::Cia402Fault;
using firmware::drive::DriveFault;
using firmware::drive::DriveInputs;
using firmware::drive::DriveSetpoint;
constexpr hal::TimeNs kMs = 1'000'000;

firmware::FirmwareConfig config() { return drive_sim_test::cia402_pair_config(); }

drive_sim::Cia402SlaveParams slave(int node_id) {
  drive_sim::Cia402SlaveParams params;
  params.node_id = static_cast<std::uint8_t>(node_id);
  params.transition_delay_ns = 10 * kMs;  // the profile must wait for the statusword
  params.fault_reaction_ns = 10 * kMs;
  return params;
}

struct Sink final : firmware::drive::FrameSink {
  bool send(const hal::CanFrame& frame) override {
    frames.push_back(frame);
    return true;
  }
  std::vector<hal::CanFrame> frames;
};

class Cia402Interop : public ::testing::Test {
 protected:
  explicit Cia402Interop(const firmware::FirmwareConfig& config_in = config())
      : config_(config_in),
        profile_(firmware::drive::Cia402Profile::params_from(config_)),
        left_(slave(1)),
        right_(slave(2)) {
    left_.power_on(now_);
    right_.power_on(now_);
  }

  // One 10 ms cycle: the profile writes, both drives take every frame and run, the profile
  // takes every frame of the drives and polls.
  DriveInputs cycle(const DriveSetpoint& setpoint) {
    Sink sink;
    // As the loop: the read stage configures, the write stage drives the lifecycle and writes.
    firmware::drive::configure_if_unconfigured(profile_, now_);
    firmware::drive::drive_lifecycle(profile_, setpoint, now_);
    profile_.write_cycle(setpoint.wheel_radps, now_, sink);
    for (const hal::CanFrame& frame : sink.frames) {
      left_.on_frame(frame, now_);
      right_.on_frame(frame, now_);
    }
    left_.poll(now_);
    right_.poll(now_);
    hal::CanFrame frame;
    while (left_.pop_frame(frame) || right_.pop_frame(frame)) {
      (void)profile_.on_frame(frame, now_);
    }
    const DriveInputs inputs = profile_.poll(now_);
    now_ += 10 * kMs;
    return inputs;
  }

  DriveInputs bring_up() {
    DriveInputs inputs;
    for (int i = 0; i < 300 && !inputs.ready; ++i) {
      inputs = cycle(enabled_);
    }
    return inputs;
  }

  DriveInputs run_until_fault(const DriveSetpoint& setpoint, int max_cycles) {
    DriveInputs inputs;
    for (int i = 0; i < max_cycles && inputs.fault == DriveFault::none; ++i) {
      inputs = cycle(setpoint);
    }
    return inputs;
  }

  firmware::FirmwareConfig config_;
  firmware::drive::Cia402Profile profile_;
  drive_sim::Cia402Slave left_;
  drive_sim::Cia402Slave right_;
  hal::TimeNs now_ = 0;
  DriveSetpoint enabled_ = [] {
    DriveSetpoint setpoint;
    setpoint.enable = true;
    return setpoint;
  }();
};

TEST_F(Cia402Interop, ConfiguresEnablesAndCommandsBothDrives) {
  const DriveInputs inputs = bring_up();
  ASSERT_TRUE(inputs.ready) << profile_.fault_message();
  EXPECT_EQ(inputs.fault, DriveFault::none);
  EXPECT_TRUE(left_.operation_enabled());
  EXPECT_TRUE(right_.operation_enabled());
  EXPECT_EQ(left_.mode_of_operation(), 3);
  EXPECT_EQ(left_.nmt_state(), drive_sim::Cia402Slave::kNmtOperational);
  DriveSetpoint setpoint = enabled_;
  setpoint.wheel_radps = {1.0, 1.0};  // 1 rad/s = 60 / (2 pi) = 9.55 rpm: 10 in whole rpm
  // Profile velocity: the drive ramps on the 0x6083 the profile wrote from [limits]; 0.3 s is
  // plenty for 10 rpm.
  for (int i = 0; i < 30; ++i) {
    (void)cycle(setpoint);
  }
  EXPECT_EQ(left_.velocity_demand(), 10);
  EXPECT_EQ(right_.velocity_demand(), -10);  // right_sign = -1
}

struct InjectedCase {
  Cia402Fault injected;
  DriveFault reported;
  std::uint32_t code;
};

class Cia402InteropFault : public Cia402Interop,
                           public ::testing::WithParamInterface<InjectedCase> {};

TEST_P(Cia402InteropFault, RunningDriveFaultIsReported) {
  ASSERT_TRUE(bring_up().ready) << profile_.fault_message();
  left_.inject(GetParam().injected, true);
  const DriveInputs inputs = run_until_fault(enabled_, 100);
  EXPECT_EQ(inputs.fault, GetParam().reported) << profile_.fault_message();
  if (GetParam().code != 0) {
    EXPECT_EQ(inputs.fault_code, GetParam().code);
  }
  EXPECT_EQ(inputs.fault_node, 1);
}

INSTANTIATE_TEST_SUITE_P(
    Running, Cia402InteropFault,
    ::testing::Values(InjectedCase{Cia402Fault::heartbeat_stop, DriveFault::heartbeat_timeout, 0},
                      InjectedCase{Cia402Fault::emcy_overcurrent, DriveFault::emergency, 0x2310},
                      InjectedCase{Cia402Fault::statusword_fault, DriveFault::drive_reported, 0},
                      InjectedCase{Cia402Fault::reboot, DriveFault::rebooted, 0}));

TEST_F(Cia402Interop, SdoAbortOn6060IsReportedWithItsCode) {
  left_.inject(Cia402Fault::sdo_abort_6060, true);
  const DriveInputs inputs = run_until_fault(enabled_, 300);
  EXPECT_EQ(inputs.fault, DriveFault::sdo_abort) << profile_.fault_message();
  EXPECT_EQ(inputs.fault_code, 0x0609'0030U);
  EXPECT_FALSE(left_.operation_enabled());
}

TEST_F(Cia402Interop, SdoNoAnswerIsReportedAsTimeout) {
  left_.inject(Cia402Fault::sdo_no_answer, true);
  const DriveInputs inputs = run_until_fault(enabled_, 1000);
  EXPECT_EQ(inputs.fault, DriveFault::sdo_timeout) << profile_.fault_message();
  EXPECT_FALSE(left_.operation_enabled());
}

// [drive] master_node_id: the firmware configures the drives' heartbeat consumer (0x1016) and
// their reaction (0x6007 = 3) and produces its heartbeat; when the firmware dies, the drives
// stop on their own.
class Cia402InteropMaster : public Cia402Interop {
 protected:
  static firmware::FirmwareConfig with_master() {
    firmware::FirmwareConfig c = config();
    c.drive.master_node_id = 5;
    return c;
  }
  Cia402InteropMaster() : Cia402Interop(with_master()) {}
};

TEST_F(Cia402InteropMaster, DrivesQuickStopOnTheirOwnWhenTheFirmwareStops) {
  ASSERT_TRUE(bring_up().ready) << profile_.fault_message();
  DriveSetpoint setpoint = enabled_;
  setpoint.wheel_radps = {1.0, 1.0};
  for (int i = 0; i < 30; ++i) {
    (void)cycle(setpoint);
  }
  ASSERT_EQ(left_.velocity_demand(), 10);
  ASSERT_EQ(right_.velocity_demand(), -10);
  // The firmware is gone: no more frames. The drives' clocks run on.
  std::vector<hal::CanFrame> emcy;
  for (int i = 0; i < 200; ++i) {
    now_ += 10 * kMs;
    left_.poll(now_);
    right_.poll(now_);
    hal::CanFrame frame;
    while (left_.pop_frame(frame) || right_.pop_frame(frame)) {
      if (frame.id == 0x081 || frame.id == 0x082) emcy.push_back(frame);
    }
  }
  EXPECT_EQ(left_.velocity_demand(), 0);
  EXPECT_EQ(right_.velocity_demand(), 0);
  EXPECT_FALSE(left_.operation_enabled());
  // Each drive notices twice: first the RPDO1 deadline (0x1400:05, D = 50 ms at a 10 ms loop),
  // EMCY 0x8250, then the firmware's heartbeat (0x1016, C = 120 ms), EMCY 0x8130.
  ASSERT_EQ(emcy.size(), 4u);
  std::array<int, 2> deadline{};
  std::array<int, 2> heartbeat{};
  for (const hal::CanFrame& frame : emcy) {
    const int code = frame.data[0] | frame.data[1] << 8;
    const std::size_t node = frame.id == 0x081 ? 0 : 1;
    if (code == 0x8250) ++deadline[node];
    if (code == 0x8130) ++heartbeat[node];
  }
  EXPECT_EQ(deadline, (std::array<int, 2>{1, 1}));
  EXPECT_EQ(heartbeat, (std::array<int, 2>{1, 1}));
  drive_sim::Cia402Event event;
  ASSERT_TRUE(left_.pop_event(event));
  EXPECT_EQ(event.kind, drive_sim::Cia402EventKind::rpdo_deadline_missed);
  EXPECT_EQ(event.detail, 1);
  ASSERT_TRUE(left_.pop_event(event));
  EXPECT_EQ(event.kind, drive_sim::Cia402EventKind::abort_connection);
  EXPECT_EQ(event.detail, 3);  // 0x6007 = 3: quick stop, as the firmware wrote
  bool heartbeat_lost = false;
  while (left_.pop_event(event)) {
    heartbeat_lost = heartbeat_lost || (event.kind == drive_sim::Cia402EventKind::heartbeat_lost &&
                                        event.detail == 5);
  }
  EXPECT_TRUE(heartbeat_lost);
}

}  // namespace
}  // namespace tclf
