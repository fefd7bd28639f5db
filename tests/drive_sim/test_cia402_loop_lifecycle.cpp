// The drive profile's lifecycle as the loop drives it: the read and write stages
// (firmware/loop) with the CiA 402 profile, against two simulated CiA 402 drives
// (tools/drive_sim) on an in-process bus. The loop asks for enable from the first cycle, before
// the drives are configured; the profile must still pass through every lifecycle state in order
// (drive_profile.hpp), and the controlwords on the bus must be the standard's for each.
#include <gtest/gtest.h>

#include <cstdint>
#include <ostream>
#include <vector>

#include "cia402_pair_config.hpp"
#include "tclf/drive_sim/cia402_slave.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/drive/profiles.hpp"
#include "tclf/firmware/loop_stages.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"

namespace tclf::firmware::drive {
// gtest prints a LifecycleState by name.
inline void PrintTo(LifecycleState state, std::ostream* os) { *os << to_string(state); }
}  // namespace tclf::firmware::drive

namespace tclf {
namespace {

using firmware::drive::LifecycleState;
constexpr hal::TimeNs kLoopMs = 1'000'000;

firmware::FirmwareConfig lifecycle_config() { return drive_sim_test::cia402_pair_config(); }

drive_sim::Cia402SlaveParams slave_params(std::uint8_t node_id) {
  drive_sim::Cia402SlaveParams params;
  params.node_id = node_id;
  params.transition_delay_ns = 10 * kLoopMs;  // a state change shows one SYNC later
  return params;
}

class Cia402LoopLifecycle : public ::testing::Test {
 protected:
  Cia402LoopLifecycle()
      : config_(lifecycle_config()),
        bus_(clock_, hal::VirtualCanConfig{}),
        controller_(*bus_.attach()),
        drives_bus_(*bus_.attach()),
        profile_(*firmware::drive::make_drive_profile(config_)),
        constraint_(*firmware::make_constraint(config_)),
        reader_(config_, *controller_, stats_),
        writer_(config_),
        out_(*controller_, clock_, stats_),
        left_(slave_params(1)),
        right_(slave_params(2)) {
    left_.power_on(clock_.now_ns());
    right_.power_on(clock_.now_ns());
  }

  LifecycleState state() const {
    return std::visit([](const auto& p) { return p.state(); }, profile_);
  }
  void observe() {
    const LifecycleState s = state();
    if (observed_.empty() || observed_.back() != s) observed_.push_back(s);
  }

  // One loop cycle (read, write) with the drives answering in between; observes the state after
  // each stage. Returns the controlword the loop sent node 1 this cycle (-1: none).
  int cycle(const firmware::drive::DriveSetpoint& setpoint) {
    const hal::TimeNs now = clock_.now_ns();
    (void)reader_.read(now, 0, profile_);
    observe();
    firmware::UpdateOutput cmd;
    cmd.state = firmware::ControllerState::tracking;
    cmd.drive = setpoint;
    (void)writer_.write(cmd, constraint_, now, profile_, out_);
    observe();
    int controlword = -1;
    hal::CanFrame frame;
    while (drives_bus_->receive(frame, 0).ok()) {
      if (frame.id == 0x201U) controlword = frame.data[0] | frame.data[1] << 8;
      left_.on_frame(frame, now);
      right_.on_frame(frame, now);
    }
    left_.poll(now);
    right_.poll(now);
    while (left_.pop_frame(frame) || right_.pop_frame(frame)) (void)drives_bus_->send(frame);
    clock_.advance_ns(10 * kLoopMs);
    return controlword;
  }

  // Cycles until the profile is in `until` (at most max_cycles); the distinct controlwords
  // node 1 got on the way, in order.
  std::vector<int> run_until(const firmware::drive::DriveSetpoint& setpoint, LifecycleState until,
                             int max_cycles) {
    std::vector<int> controlwords;
    for (int i = 0; i < max_cycles && state() != until; ++i) {
      const int cw = cycle(setpoint);
      if (cw >= 0 && (controlwords.empty() || controlwords.back() != cw)) {
        controlwords.push_back(cw);
      }
    }
    return controlwords;
  }

  firmware::FirmwareConfig config_;
  hal::SimulatedClock clock_{1'000 * kLoopMs};
  hal::VirtualCanBus bus_;
  hal::VirtualCanEndpoint* controller_;
  hal::VirtualCanEndpoint* drives_bus_;
  firmware::LoopStats stats_{};
  firmware::drive::DriveProfileVariant profile_;
  firmware::ConstraintVariant constraint_;
  firmware::ReadStage reader_;
  firmware::WriteStage writer_;
  firmware::BusWriter out_;
  drive_sim::Cia402Slave left_;
  drive_sim::Cia402Slave right_;
  std::vector<LifecycleState> observed_;
};

// Every observed change is an edge of the lifecycle, and the loop's enable, held from the first
// cycle, activates only once configuration is done: a loop that skipped configuring or inactive
// (activating the drives mid-configuration) fails here.
TEST_F(Cia402LoopLifecycle, TheLoopPassesThroughEveryStateInOrder) {
  firmware::drive::DriveSetpoint enable;
  enable.enable = true;
  const std::vector<int> walk = run_until(enable, LifecycleState::active, 400);
  ASSERT_EQ(state(), LifecycleState::active);
  EXPECT_TRUE(left_.operation_enabled());
  EXPECT_TRUE(right_.operation_enabled());
  // CiA 402 transitions 2, 3, 4: shutdown 0x06 while inactive, then switch on 0x07 and enable
  // operation 0x0F.
  EXPECT_EQ(walk, (std::vector<int>{0x06, 0x07, 0x0F}));

  // Disable: shutdown 0x06 (transition 8, operation enabled -> ready to switch on).
  const std::vector<int> shutdown = run_until({}, LifecycleState::inactive, 20);
  EXPECT_EQ(shutdown, std::vector<int>{0x06});
  EXPECT_FALSE(left_.operation_enabled());

  EXPECT_EQ(observed_,
            (std::vector<LifecycleState>{LifecycleState::configuring, LifecycleState::inactive,
                                         LifecycleState::activating, LifecycleState::active,
                                         LifecycleState::deactivating, LifecycleState::inactive}));
  for (std::size_t i = 1; i < observed_.size(); ++i) {
    EXPECT_TRUE(firmware::drive::lifecycle_edge_allowed(observed_[i - 1], observed_[i]))
        << to_string(observed_[i - 1]) << " -> " << to_string(observed_[i]);
  }
}

// The loop's FAULT: quick stop 0x02 (transition 11, reaction per 0x605A) every cycle, error;
// the fault reset and no enable: shutdown 0x06 again, inactive.
TEST_F(Cia402LoopLifecycle, QuickStopIsErrorUntilTheFaultReset) {
  firmware::drive::DriveSetpoint enable;
  enable.enable = true;
  (void)run_until(enable, LifecycleState::active, 400);
  ASSERT_EQ(state(), LifecycleState::active);
  firmware::drive::DriveSetpoint fault;
  fault.quick_stop = true;
  std::vector<int> quick_stop;
  for (int i = 0; i < 5; ++i) quick_stop.push_back(cycle(fault));
  EXPECT_EQ(state(), LifecycleState::error);
  EXPECT_EQ(quick_stop, std::vector<int>(5, 0x02));
  EXPECT_FALSE(left_.operation_enabled());

  firmware::drive::DriveSetpoint reset;
  reset.fault_reset = true;
  EXPECT_EQ(cycle(reset), 0x06);
  EXPECT_EQ(state(), LifecycleState::inactive) << "no drive is left operation enabled";
  EXPECT_EQ(cycle({}), 0x06);
  EXPECT_EQ(state(), LifecycleState::inactive);
  for (std::size_t i = 1; i < observed_.size(); ++i) {
    EXPECT_TRUE(firmware::drive::lifecycle_edge_allowed(observed_[i - 1], observed_[i]))
        << to_string(observed_[i - 1]) << " -> " << to_string(observed_[i]);
  }
}

}  // namespace
}  // namespace tclf
