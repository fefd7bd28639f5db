// Issue 11, "the injected drive faults each lead to STOPPING or FAULT and zero commands": the
// firmware's ControlLoop against tclf-robot-sim's simulated drives (tools/drive_sim, written apart
// from the firmware's profiles), lock-step on the in-process virtual bus as tclf-sil runs them,
// with the wheelchair scenario (firmware/deploy/wheelchair.toml) in [drive] profile cia402 and
// odrive. Each fault of [sim].faults is injected into the left drive while TRACKING, and:
// - the loop leaves TRACKING (STOPPING or FAULT) within a bound, and ends in FAULT with the
//   reason drive_fault (and drive_status_timeout where the drive's status stream died too), in
//   CycleReport.reasons and in the ControllerStatus flags on the bus;
// - the setpoints the simulated drives decode from the bus (CiA 402 0x60FF target velocity,
//   ODrive Set_Input_Vel) become 0 within a bound and stay 0 until the next enable; the wheels
//   come to rest;
// - once the cause is gone, fault_reset with the current challenge (from ControllerStatus)
//   brings the loop to IDLE, and a new enable tracks again (after a node reboot: a full
//   re-initialisation of the node).
// Start-up faults (an SDO abort on 0x6060, no SDO answer) must never let the chair move.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"
#include "tclf/protocol/protocol.hpp"
#include "tclf/robot_sim/robot_sim_node.hpp"
#include "tclf/robot_sim/sim_config.hpp"

namespace tclf {
namespace {

using firmware::ControllerState;
using firmware::DriveProfileType;
using robot_sim::FaultKind;
namespace fault_bit = firmware::fault_bit;
namespace controller_fault = protocol::controller_fault;

constexpr hal::TimeNs kStartNs = 1'000'000'000;  // as tclf-sil: no timestamp is 0
constexpr double kInjectAtS = 4.0;               // seconds after the simulator started
constexpr double kFaultForS = 1.0;               // how long the cause lasts

std::string wheelchair_toml() {
  return std::string(TCLF_SOURCE_DIR) + "/firmware/deploy/wheelchair.toml";
}

// The controller, the simulated chair (two drives of one profile), a supervisor and an observer
// on one virtual bus, stepped one control period at a time as tools/sil/src/sil_runner.cpp does.
class Bench {
 public:
  struct Options {
    DriveProfileType profile = DriveProfileType::cia402;
    std::vector<robot_sim::FaultEvent> faults;
    double sim_watchdog_ms = 70.0;  // [sim] watchdog_ms: the ODrive axis watchdog (5 T + J)
  };

  explicit Bench(const Options& options) : bus_(clock_, hal::VirtualCanConfig{}) {
    // The SIL's start-up (tools/sil): the profile override, validated once, the certificate.
    firmware::StartupRequest request;
    const std::string path = wheelchair_toml();
    request.config_path = path.c_str();
    request.drive_profile = firmware::to_string(options.profile);
    firmware::Startup startup = firmware::bootstrap(request);
    if (!startup.ok()) {
      ADD_FAILURE() << startup.message();
      return;
    }
    auto sim = robot_sim::sim_config_of(startup.config->config(), startup.text);
    if (!sim) {
      ADD_FAILURE() << sim.error().message();
      return;
    }
    sim->watchdog_ms = options.sim_watchdog_ms;
    for (const robot_sim::FaultEvent& fault : options.faults) {
      const auto added = robot_sim::add_fault(*sim, fault);
      if (!added) ADD_FAILURE() << added.error().message();
    }
    config_ = startup.config->config();
    controller_bus_ = *bus_.attach();
    drive_bus_ = *bus_.attach();
    supervisor_bus_ = *bus_.attach();
    observer_bus_ = *bus_.attach();
    auto loop = firmware::ControlLoop::create(*startup.config, std::move(*startup.plant),
                                              *controller_bus_, clock_, nullptr);
    if (!loop) {
      ADD_FAILURE() << loop.error().message();
      return;
    }
    loop_.emplace(std::move(*loop));
    drive_.emplace(*sim, *drive_bus_, clock_);
    drive_->start();
  }

  [[nodiscard]] bool ok() const { return loop_.has_value() && drive_.has_value(); }

  // One control period: the drives take the frames of the previous cycle and publish, then the
  // loop runs; the observer decodes the controller's status from the bus.
  void step() {
    clock_.advance_ns(period_ns());
    hal::CanFrame frame;
    if (receive_cut_now()) {
      // The drives' receive path is cut (a broken CAN_H at the drive, a dead transceiver input):
      // everything the controller sends is lost, the drives still transmit.
      while (drive_bus_->receive(frame, 0).ok()) {
      }
    }
    drive_->poll();
    report_ = loop_->cycle();
    while (observer_bus_->receive(frame, 0).ok()) {
      if (frame.id == kStatusId) {
        if (auto status = protocol::decode_controller_status(frame)) {
          challenge_ = status->msg.challenge;
          bus_fault_bits_ = status->msg.fault_bits;
        }
      } else if (emcy_seen_at_s_ < 0.0 && frame.id == 0x080U + kLeftNode && frame.dlc == 8) {
        emcy_seen_at_s_ = now_s();  // CiA 301 EMCY of the left node (0x080 + node ID)
      }
    }
  }

  void run_for(double seconds) {
    const double until_s = now_s() + seconds;
    while (now_s() < until_s - 1e-9) step();
  }

  // Steps until pred() holds, at most `seconds`; true when it did.
  template <class Pred>
  bool run_until(double seconds, Pred pred) {
    const double until_s = now_s() + seconds;
    while (now_s() < until_s - 1e-9) {
      step();
      if (pred()) return true;
    }
    return false;
  }

  void send(protocol::SupervisorAction action) {
    const protocol::SupervisorCommand command{action, 0, challenge_};
    ASSERT_TRUE(supervisor_bus_->send(protocol::encode(command, supervisor_counter_.next())).ok());
  }

  // Enable (with the current challenge, retried every 200 ms as tclf-sil does) until the loop
  // tracks and both drives follow non-zero setpoints.
  bool enable_and_track(double within_s) {
    const double until_s = now_s() + within_s;
    double next_enable_s = now_s();
    while (now_s() < until_s) {
      if (state() == ControllerState::idle && now_s() >= next_enable_s) {
        send(protocol::SupervisorAction::enable);
        next_enable_s = now_s() + 0.2;
      }
      step();
      if (state() == ControllerState::tracking && front_end().enabled() && setpoint_nonzero()) {
        return true;
      }
    }
    return false;
  }

  // The setpoints as the simulated drives decoded them from the bus, at the wheel [rad/s].
  [[nodiscard]] robot_sim::WheelCommand setpoint() const { return front_end().received_setpoint(); }
  [[nodiscard]] bool setpoint_nonzero() const {
    return setpoint().left_wheel_radps != 0.0 || setpoint().right_wheel_radps != 0.0;
  }
  [[nodiscard]] bool setpoint_zero() const { return !setpoint_nonzero(); }
  // The drives are commanded 0: the setpoints they decode are 0; while their receive path is cut
  // (they cannot hear the controller), what they follow by themselves is 0.
  [[nodiscard]] bool commands_zero() const {
    if (!receive_cut_now()) return setpoint_zero();
    const robot_sim::WheelCommand demand = front_end().wheel_command();
    return demand.left_wheel_radps == 0.0 && demand.right_wheel_radps == 0.0;
  }
  [[nodiscard]] bool receive_cut_now() const {
    return now_s() >= drop_to_drive_from_s_ && now_s() < drop_to_drive_until_s_;
  }
  [[nodiscard]] bool wheels_at_rest() const {
    return std::abs(drive_->model().left_wheel_radps()) < 1e-3 &&
           std::abs(drive_->model().right_wheel_radps()) < 1e-3;
  }
  [[nodiscard]] const robot_sim::DriveFrontEnd& front_end() const {
    return *drive_->front_end();  // cia402 / odrive always have one
  }
  [[nodiscard]] ControllerState state() const { return report_.state; }
  [[nodiscard]] std::uint32_t reasons() const { return report_.reasons; }
  [[nodiscard]] std::uint16_t bus_fault_bits() const { return bus_fault_bits_; }
  [[nodiscard]] const firmware::ControlLoop& loop() const { return *loop_; }
  [[nodiscard]] double now_s() const {
    return static_cast<double>(clock_.now_ns() - kStartNs) * 1e-9;
  }
  [[nodiscard]] double emcy_seen_at_s() const { return emcy_seen_at_s_; }
  void cut_drive_receive(double from_s, double until_s) {
    drop_to_drive_from_s_ = from_s;
    drop_to_drive_until_s_ = until_s;
  }

 private:
  [[nodiscard]] hal::TimeNs period_ns() const { return loop_->period_ns(); }

  static constexpr std::uint32_t kLeftNode = 1;  // [drive] left_node_id default
  const std::uint32_t kStatusId =
      protocol::message_info(protocol::MessageKind::controller_status).can_id;

  firmware::FirmwareConfig config_;
  hal::SimulatedClock clock_{kStartNs};
  hal::VirtualCanBus bus_;
  hal::VirtualCanEndpoint* controller_bus_ = nullptr;
  hal::VirtualCanEndpoint* drive_bus_ = nullptr;
  hal::VirtualCanEndpoint* supervisor_bus_ = nullptr;
  hal::VirtualCanEndpoint* observer_bus_ = nullptr;
  std::optional<firmware::ControlLoop> loop_;
  std::optional<robot_sim::RobotSimNode> drive_;
  firmware::CycleReport report_{};
  protocol::AliveCounter supervisor_counter_;
  std::uint16_t challenge_ = 0;
  std::uint16_t bus_fault_bits_ = 0;
  double emcy_seen_at_s_ = -1.0;
  double drop_to_drive_from_s_ = -1.0;
  double drop_to_drive_until_s_ = -1.0;
};

struct MidRunCase {
  const char* name;
  DriveProfileType profile;
  std::optional<FaultKind> kind;  // nullopt: cut the drives' receive path instead
  double stop_within_s;           // injection -> STOPPING or FAULT, and setpoints 0
  std::uint32_t reasons;          // each of these is in the FAULT reasons
  std::uint16_t bus_flags;        // ... and in ControllerStatus.fault_bits
};

// Bounds: heartbeat_timeout_ms = 300 after the last heartbeat (CiA 402: 0x1017 = 100 ms apart,
// ODrive: 20 ms) for a heartbeat that stops; the ODrive axis watchdog
// ([sim] watchdog_ms = 70) plus one heartbeat (20 ms) for a cut receive path; one SYNC / one
// heartbeat period and a cycle for what the drive reports itself.
const MidRunCase kMidRun[] = {
    {"cia402_heartbeat_stop", DriveProfileType::cia402, FaultKind::heartbeat_stop, 0.42,
     fault_bit::drive_fault | fault_bit::drive_status_timeout,
     controller_fault::drive_fault | controller_fault::drive_status_timeout},
    {"cia402_emcy_overcurrent", DriveProfileType::cia402, FaultKind::emcy_overcurrent, 0.03,
     fault_bit::drive_fault, controller_fault::drive_fault},
    {"cia402_statusword_fault", DriveProfileType::cia402, FaultKind::statusword_fault, 0.03,
     fault_bit::drive_fault, controller_fault::drive_fault},
    {"cia402_node_reboot", DriveProfileType::cia402, FaultKind::node_reboot, 0.03,
     fault_bit::drive_fault, controller_fault::drive_fault},
    {"odrive_heartbeat_stop", DriveProfileType::odrive, FaultKind::heartbeat_stop, 0.35,
     fault_bit::drive_fault | fault_bit::drive_status_timeout,
     controller_fault::drive_fault | controller_fault::drive_status_timeout},
    {"odrive_watchdog_injected", DriveProfileType::odrive, FaultKind::odrive_watchdog, 0.05,
     fault_bit::drive_fault, controller_fault::drive_fault},
    {"odrive_watchdog_receive_cut", DriveProfileType::odrive, std::nullopt, 0.25,
     fault_bit::drive_fault, controller_fault::drive_fault},
    {"odrive_axis_error", DriveProfileType::odrive, FaultKind::odrive_axis_error, 0.05,
     fault_bit::drive_fault, controller_fault::drive_fault},
};

class SilDriveFault : public ::testing::TestWithParam<MidRunCase> {};

TEST_P(SilDriveFault, StopsZeroesTheSetpointsFaultsAndRecoversAfterReset) {
  const MidRunCase& c = GetParam();
  Bench::Options options;
  options.profile = c.profile;
  if (c.kind) options.faults.push_back({kInjectAtS, *c.kind, kFaultForS, 0.5});
  Bench bench(options);
  ASSERT_TRUE(bench.ok());
  if (!c.kind) bench.cut_drive_receive(kInjectAtS, kInjectAtS + kFaultForS);

  // Tracking, the drives following non-zero setpoints, up to the injection.
  bench.run_for(0.5);
  ASSERT_TRUE(bench.enable_and_track(kInjectAtS - 1.0));
  while (bench.now_s() < kInjectAtS - 0.015) {  // the last cycle before the injection
    bench.step();
    ASSERT_EQ(bench.state(), ControllerState::tracking) << "at " << bench.now_s() << " s";
  }
  ASSERT_TRUE(bench.setpoint_nonzero());

  // The loop leaves TRACKING and the drives are commanded 0, within the bound.
  double left_tracking_s = -1.0;
  double zero_since_s = -1.0;
  while (bench.now_s() < kInjectAtS + c.stop_within_s - 1e-9) {
    bench.step();
    if (left_tracking_s < 0.0 && bench.state() != ControllerState::tracking) {
      left_tracking_s = bench.now_s();
    }
    if (zero_since_s < 0.0 && bench.commands_zero()) zero_since_s = bench.now_s();
    ASSERT_TRUE(zero_since_s < 0.0 || bench.commands_zero())
        << "commanded to move again at " << bench.now_s() << " s";
  }
  ASSERT_GE(left_tracking_s, 0.0) << "still TRACKING " << c.stop_within_s << " s after the fault";
  EXPECT_TRUE(bench.state() == ControllerState::stopping ||
              bench.state() == ControllerState::fault);
  ASSERT_GE(zero_since_s, 0.0) << "the drives are still commanded to move";
  if (c.kind == FaultKind::emcy_overcurrent) {
    // EMCY is the drive's first word about it: the loop stops in the cycle that received it.
    // (The simulated drive's TPDO with the statusword fault bit arrives in the same cycle, so
    // this does not tell which of the two the profile acted on; test_cia402_interop does.)
    EXPECT_GE(bench.emcy_seen_at_s(), kInjectAtS);
    EXPECT_DOUBLE_EQ(left_tracking_s, bench.emcy_seen_at_s());
  }

  // FAULT (the drive cannot be trusted), with the reason, while the setpoints stay 0 and the
  // wheels come to rest. Wait until the cause is gone.
  bool wheels_stopped = false;
  while (bench.now_s() < kInjectAtS + kFaultForS + 0.5) {
    bench.step();
    ASSERT_TRUE(bench.commands_zero()) << "commanded to move at " << bench.now_s() << " s";
    wheels_stopped = wheels_stopped || bench.wheels_at_rest();
  }
  EXPECT_TRUE(wheels_stopped);
  ASSERT_EQ(bench.state(), ControllerState::fault);
  EXPECT_EQ(bench.reasons() & c.reasons, c.reasons) << std::hex << bench.reasons();
  EXPECT_EQ(bench.bus_fault_bits() & c.bus_flags, c.bus_flags)
      << std::hex << bench.bus_fault_bits();
  EXPECT_FALSE(bench.front_end().enabled());

  // An enable does nothing in FAULT; fault_reset with the challenge brings IDLE.
  bench.send(protocol::SupervisorAction::enable);
  bench.run_for(0.1);
  EXPECT_EQ(bench.state(), ControllerState::fault);
  EXPECT_TRUE(bench.setpoint_zero());
  bench.send(protocol::SupervisorAction::fault_reset);
  EXPECT_TRUE(bench.run_until(0.1, [&] { return bench.state() == ControllerState::idle; }));
  EXPECT_EQ(bench.reasons(), fault_bit::none);
  bench.run_for(0.5);
  EXPECT_EQ(bench.state(), ControllerState::idle);  // the fault does not come back
  EXPECT_TRUE(bench.setpoint_zero());

  // A new enable tracks again (the rebooted or silent node is re-initialised first).
  EXPECT_TRUE(bench.enable_and_track(5.0)) << "state " << firmware::to_string(bench.state());
}

INSTANTIATE_TEST_SUITE_P(MidRun, SilDriveFault, ::testing::ValuesIn(kMidRun),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

// A misconfigured ODrive: its axis watchdog (5 ms) is shorter than the control period (10 ms),
// so it expires between two Set_Input_Vel. The enable must end in FAULT without any motion.
TEST(SilDriveFaultOdrive, WatchdogShorterThanTheControlPeriodNeverMoves) {
  Bench::Options options;
  options.profile = DriveProfileType::odrive;
  options.sim_watchdog_ms = 5.0;
  Bench bench(options);
  ASSERT_TRUE(bench.ok());
  bench.run_for(0.5);
  bench.send(protocol::SupervisorAction::enable);
  bool left_idle = false;
  while (bench.now_s() < 3.5) {
    bench.step();
    left_idle = left_idle || bench.state() != ControllerState::idle;
    ASSERT_TRUE(bench.setpoint_zero()) << "non-zero setpoint at " << bench.now_s() << " s";
    ASSERT_TRUE(bench.wheels_at_rest()) << "wheels turn at " << bench.now_s() << " s";
  }
  EXPECT_TRUE(left_idle);  // the enable was taken: the drives were asked to close the loop
  EXPECT_EQ(bench.state(), ControllerState::fault);
  EXPECT_NE(bench.reasons() & fault_bit::drive_fault, 0u) << std::hex << bench.reasons();
}

// Start-up: the left node refuses 0x6060 (modes of operation) or answers no SDO at all while
// the firmware configures it. Enables are refused or the loop FAULTs; nothing ever moves.
struct StartUpCase {
  const char* name;
  FaultKind kind;
};
const StartUpCase kStartUp[] = {{"sdo_abort_6060", FaultKind::sdo_abort_6060},
                                {"sdo_no_answer", FaultKind::sdo_no_answer}};

class SilDriveStartUpFault : public ::testing::TestWithParam<StartUpCase> {};

TEST_P(SilDriveStartUpFault, EnableNeverMovesTheChair) {
  Bench::Options options;
  options.profile = DriveProfileType::cia402;
  options.faults.push_back({0.0, GetParam().kind, 0.0, 0.5});  // for the whole run
  Bench bench(options);
  ASSERT_TRUE(bench.ok());
  bench.run_for(0.5);
  int enables = 0;
  while (bench.now_s() < 4.0) {
    if (bench.state() == ControllerState::idle && enables < 15) {
      bench.send(protocol::SupervisorAction::enable);
      ++enables;
    }
    bench.run_for(0.2);
    ASSERT_TRUE(bench.setpoint_zero()) << "non-zero setpoint at " << bench.now_s() << " s";
    ASSERT_FALSE(bench.front_end().enabled()) << "drives enabled at " << bench.now_s() << " s";
    ASSERT_NE(bench.state(), ControllerState::tracking) << "TRACKING at " << bench.now_s();
  }
  EXPECT_TRUE(bench.state() == ControllerState::fault ||
              bench.loop().stats().enables_rejected >= 10u)
      << "state " << firmware::to_string(bench.state()) << ", "
      << bench.loop().stats().enables_rejected << " enables refused";
}

// The configuration fault is reported as FAULT with drive_fault (what a supervisor sees on the
// bus) and, once the drive answers as configured, cleared by fault_reset: the firmware
// re-initialises the node and a new enable tracks.
TEST_P(SilDriveStartUpFault, FaultsAndRecoversOnceTheDriveIsFixed) {
  Bench::Options options;
  options.profile = DriveProfileType::cia402;
  options.faults.push_back({0.0, GetParam().kind, 3.0, 0.5});  // fixed after 3 s
  Bench bench(options);
  ASSERT_TRUE(bench.ok());
  EXPECT_TRUE(bench.run_until(2.5, [&] { return bench.state() == ControllerState::fault; }))
      << "state " << firmware::to_string(bench.state());
  EXPECT_NE(bench.reasons() & fault_bit::drive_fault, 0u) << std::hex << bench.reasons();
  EXPECT_NE(bench.bus_fault_bits() & controller_fault::drive_fault, 0u);
  bench.run_for(3.5 - bench.now_s());
  bench.send(protocol::SupervisorAction::fault_reset);
  bench.run_for(0.1);
  EXPECT_EQ(bench.state(), ControllerState::idle);
  EXPECT_TRUE(bench.enable_and_track(5.0)) << "state " << firmware::to_string(bench.state());
}

INSTANTIATE_TEST_SUITE_P(StartUp, SilDriveStartUpFault, ::testing::ValuesIn(kStartUp),
                         [](const auto& param_info) { return std::string(param_info.param.name); });

}  // namespace
}  // namespace tclf
