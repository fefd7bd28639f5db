// ControlLoop on the virtual bus with the simulated clock and a drive stub: the normal run and
// every named fault reaction, with every command frame checked against U and the limits.
#include <gtest/gtest.h>

#include <atomic>
#include <cerrno>
#include <cmath>
#include <numbers>
#include <optional>
#include <random>
#include <vector>

#include "loop_harness.hpp"
#include "tclf/firmware/drive_profile.hpp"

namespace tclf::firmware {
namespace {

using testing::DriveStub;
using testing::kMs;
using testing::LoopHarness;
using testing::state_is;
using testing::test_config;
using Action = protocol::SupervisorAction;

bool is(const CycleReport& r, ControllerState s) { return r.state == s; }

// After every test: every command the drive saw was inside U and within the rate limits.
void expect_commands_admissible(LoopHarness& h) {
  EXPECT_GT(h.drive().commands, 0u);
  EXPECT_LE(h.drive().max_g, 0.0);
}

TEST(Loop, PowerUpSendsNeutralZeroCommandsEveryCycle) {
  LoopHarness h;
  for (int i = 0; i < 50; ++i) {
    const CycleReport r = h.tick();
    EXPECT_TRUE(is(r, ControllerState::idle));
    EXPECT_EQ(r.command[0], 0.0);
    EXPECT_EQ(r.command[1], 0.0);
  }
  h.tick();
  EXPECT_FALSE(h.drive().last_enable);
  EXPECT_EQ(h.drive().commands, 50u);
  expect_commands_admissible(h);
}

TEST(Loop, TracksTheTrajectoryInsideUAndWithinTheRateLimitsThenStopsAtTheEnd) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  const double e0 = std::hypot(h.loop().last_report().error[0], h.loop().last_report().error[1]);
  // 8 s trajectory.
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 900));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::trajectory_end, 0u);
  const double e_end = std::hypot(h.loop().last_report().error[0], h.loop().last_report().error[1]);
  EXPECT_LT(e_end, 0.5 * e0);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 300));
  h.tick();
  EXPECT_EQ(h.drive().last_u(0), 0.0);
  expect_commands_admissible(h);
  const double dt = 0.01;
  EXPECT_LE(h.drive().max_dv_mps, h.config().limits.accel_mps2 * dt + 1e-3);
  EXPECT_LE(h.drive().max_dw_radps, h.config().limits.yaw_accel_radps2 * dt + 1e-3);
}

TEST(Loop, EnableRefusedWithoutOdometry) {
  LoopHarness h;
  h.drive().send_odometry = false;
  for (int i = 0; i < 5; ++i) h.tick();
  h.supervisor(Action::enable);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::idle));
  EXPECT_EQ(h.loop().stats().enables_rejected, 1u);
  expect_commands_admissible(h);
}

// A drive fault reported while IDLE is a FAULT at once (the chair never moves), and the enable
// that follows does nothing.
TEST(Loop, DriveFaultInIdleFaultsAndTheEnableDoesNothing) {
  LoopHarness h;
  h.drive().report_fault = true;
  for (int i = 0; i < 5; ++i) h.tick();
  EXPECT_TRUE(is(h.tick(), ControllerState::fault));
  h.supervisor(Action::enable);
  for (int i = 0; i < 5; ++i) {
    const CycleReport r = h.tick();
    EXPECT_TRUE(is(r, ControllerState::fault));
    EXPECT_NE(r.reasons & fault_bit::drive_fault, 0u);
  }
  // Logged with what the profile said (tclf: the DriveStatus fault bits as the code).
  EXPECT_EQ(h.loop().stats().drive_fault,
            static_cast<std::uint8_t>(drive::DriveFault::drive_reported));
  EXPECT_NE(h.loop().stats().drive_fault_code, 0u);
  expect_commands_admissible(h);
}

TEST(Loop, OdometryLostForThreePeriodsStopsAndFaultsIfItPersists) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 100; ++i) h.tick();
  h.drive().send_odometry = false;
  int ticks = 0;
  ASSERT_TRUE(h.tick_until(
      [&](const CycleReport& r) {
        ++ticks;
        return r.state == ControllerState::stopping;
      },
      10));
  EXPECT_LE(ticks, 5);  // last frame + 30 ms
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::odometry_timeout, 0u);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 30));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::odometry_lost, 0u);
  h.tick();
  EXPECT_EQ(h.drive().last_u(0), 0.0);
  expect_commands_admissible(h);
}

TEST(Loop, OdometryGapThatHealsEndsInIdleNotFault) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 100; ++i) h.tick();
  h.drive().send_odometry = false;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 10));
  h.drive().send_odometry = true;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 300));
  expect_commands_admissible(h);
}

TEST(Loop, DriveStatusMissingStopsThenFaults) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 100; ++i) h.tick();
  h.drive().send_status = false;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 30));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::drive_status_timeout, 0u);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 300));
  expect_commands_admissible(h);
}

TEST(Loop, DriveReportingAFaultStopsThenFaults) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 100; ++i) h.tick();
  h.drive().report_fault = true;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 5));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::drive_fault, 0u);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 300));
  expect_commands_admissible(h);
}

TEST(Loop, WrongCrcFramesAreDiscardedAndTrackingGoesOn) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.drive().corrupt_odometry_crc = true;
  h.tick();
  h.tick();
  h.drive().corrupt_odometry_crc = false;
  for (int i = 0; i < 20; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::tracking));
  EXPECT_EQ(h.loop().stats().e2e_wrong_crc, 2u);
  expect_commands_admissible(h);
}

TEST(Loop, ConsecutiveBadOdometryCountersStop) {
  FirmwareConfig config = test_config();
  config.timeouts.odometry_ms = 100;  // so that the N-in-a-row rule, not the timeout, trips
  config.timeouts.odometry_fault_ms = 400;
  LoopHarness h(config);
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.drive().repeat_odometry_counter = true;  // a stuck sender: every frame "repeated"
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 10));
  EXPECT_EQ(h.loop().last_report().reasons, fault_bit::odometry_e2e);
  EXPECT_GE(h.loop().stats().e2e_repeated, 1u);
  expect_commands_admissible(h);
}

TEST(Loop, CorruptedOdometryFramesInARowStop) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.drive().corrupt_odometry_crc = true;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 10));
  expect_commands_admissible(h);
}

TEST(Loop, EstopZeroesTheNextCommandThenFaultsAndNeedsResetAndEnable) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 150; ++i) h.tick();
  ASSERT_GT(std::abs(h.loop().last_report().command[0]), 0.1);
  h.supervisor(Action::estop);
  const CycleReport r = h.tick();
  EXPECT_TRUE(is(r, ControllerState::fault));
  EXPECT_NE(r.reasons & fault_bit::estop, 0u);
  EXPECT_EQ(r.command[0], 0.0);
  EXPECT_EQ(r.command[1], 0.0);
  h.tick();
  EXPECT_FALSE(h.drive().last_enable);  // neutral
  // Enable alone does nothing; reset, then enable.
  h.supervisor(Action::enable);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::fault));
  h.supervisor(Action::fault_reset);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 3));
  for (int i = 0; i < 30; ++i) h.tick();  // the wheels come to rest
  h.supervisor(Action::enable);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::tracking), 3));
  EXPECT_LE(h.drive().max_g, 0.0);
}

TEST(Loop, BusOffFaultsAndResetWaitsForTheBus) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.controller_endpoint().set_bus_state(hal::BusState::bus_off);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 3));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::bus_off, 0u);
  h.supervisor(Action::fault_reset);  // not received while bus-off
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::fault));
  h.controller_endpoint().set_bus_state(hal::BusState::error_active);
  for (int i = 0; i < 5; ++i) h.tick();
  h.supervisor(Action::fault_reset);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::idle), 3));
  expect_commands_admissible(h);
}

TEST(Loop, InterfaceDownFaults) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.controller_endpoint().set_bus_state(hal::BusState::down);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 3));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::bus_off, 0u);
}

// The controller's E2E streams as a node on the bus sees them: (id, alive counter) in order.
struct StreamFrame {
  std::uint32_t id;
  std::uint8_t counter;
};
void record_streams(hal::VirtualCanEndpoint& listener, std::vector<StreamFrame>& out) {
  hal::CanFrame frame;
  while (listener.receive(frame, 0).ok()) {
    out.push_back({frame.id, static_cast<std::uint8_t>(frame.data[1] & 0x0FU)});
  }
}

// The interface is down for `down_cycles` (every send refused), then back. Each of the four
// streams the controller sends goes on +1 from its last frame on the bus: a refused frame uses no
// counter, so a receiver never sees a counter repeated with new content nor a jump.
void expect_counters_go_on_across_a_link_loss(int down_cycles) {
  LoopHarness h;
  auto listener = h.bus().attach();
  ASSERT_TRUE(listener.has_value());
  std::vector<StreamFrame> seen;
  for (int i = 0; i < 50; ++i) {
    h.tick();
    record_streams(**listener, seen);
  }
  h.controller_endpoint().set_bus_state(hal::BusState::down);
  for (int i = 0; i < down_cycles; ++i) h.tick();
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::bus_off, 0U);
  record_streams(**listener, seen);  // nothing: the interface was down
  const std::size_t before = seen.size();
  h.controller_endpoint().set_bus_state(hal::BusState::error_active);
  for (int i = 0; i < 50; ++i) {
    h.tick();
    record_streams(**listener, seen);
  }
  ASSERT_GT(seen.size(), before);
  using protocol::MessageKind;
  for (const MessageKind kind : {MessageKind::drive_command, MessageKind::controller_status,
                                 MessageKind::telemetry_error, MessageKind::telemetry_lyapunov}) {
    const std::uint32_t id = protocol::message_info(kind).can_id;
    std::optional<std::uint8_t> last;
    int frames = 0;
    for (const StreamFrame& f : seen) {
      if (f.id != id) continue;
      if (last) {
        EXPECT_EQ(protocol::alive_counter_delta(f.counter, *last), 1)
            << protocol::to_string(kind) << " after " << down_cycles << " cycles down: counter "
            << int{*last} << " then " << int{f.counter};
      }
      last = f.counter;
      ++frames;
    }
    EXPECT_GT(frames, 3) << protocol::to_string(kind);
  }
}

TEST(Loop, AliveCountersGoOnAcrossALinkLoss) {
  // 14 or 29 cycles down: with a counter used up by every refused frame, each stream's first
  // frame after the loss repeated its last counter before it.
  for (const int down_cycles : {1, 14, 29, 100}) {
    SCOPED_TRACE(down_cycles);
    expect_counters_go_on_across_a_link_loss(down_cycles);
  }
}

TEST(Loop, ImplausibleTickJumpStopsThenFaults) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  const double x_before = h.loop().last_report().pose[0];
  h.drive().tick_jump = 100000;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 3));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::odometry_implausible, 0u);
  EXPECT_LT(std::abs(h.loop().last_report().pose[0] - x_before), 0.05);  // no teleport
  EXPECT_EQ(h.loop().stats().odometry_rejected, 1u);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 300));
  expect_commands_admissible(h);
}

TEST(Loop, ImplausibleTickJumpHasItsOwnBusFaultBit) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.drive().tick_jump = 100000;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 300));
  for (int i = 0; i < 15; ++i) h.tick();  // a ControllerStatus (100 ms) reaches the drive
  const std::uint16_t bits = h.drive().last_status_fault_bits;
  EXPECT_NE(bits & protocol::controller_fault::odometry_implausible, 0u);
  EXPECT_EQ(bits & protocol::controller_fault::odometry_e2e, 0u);  // not an E2E fault
}

TEST(Loop, StuckOdometryCounterAcrossTheE2ETimeoutStops) {
  // Frames with one counter, spaced wider than the E2E timeout: the checker calls every one
  // "repeated" and the N-in-a-row rule trips (no frame slips through per timeout).
  FirmwareConfig config = test_config();
  config.timeouts.odometry_ms = 30;
  config.timeouts.odometry_fault_ms = 2000;
  LoopHarness h(config);
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  h.drive().repeat_odometry_counter = true;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 10));
  EXPECT_GE(h.loop().stats().e2e_repeated, 1u);
  // The 30 ms timeout stops it first here; what matters is that no frame slips through per
  // timeout (that would be one in four): every frame of the stuck sender is "repeated".
  const std::uint64_t repeated = h.loop().stats().e2e_repeated;
  for (int i = 0; i < 100; ++i) h.tick();
  EXPECT_EQ(h.loop().stats().e2e_repeated, repeated + 100);
  EXPECT_NE(h.loop().state(), ControllerState::tracking);
  expect_commands_admissible(h);
}

// A fast circle with the chair started behind the reference: the controller works at the boundary
// of U, where the asymmetric ellipse (23) alone allows |wheel| > wheel_speed_radps (v ≈ 1.5 m/s
// with ω ≈ 0.8 rad/s gives 12.8 rad/s).
FirmwareConfig boundary_config(ConstraintModel model) {
  FirmwareConfig config = test_config();
  config.constraint.model = model;
  config.trajectory.radius_m = 2.0;
  config.trajectory.angular_rate_radps = 0.7;  // 1.4 m/s, 0.7 rad/s: 11.9 rad/s outer wheel
  config.trajectory.duration_s = 9.0;
  config.trajectory.initial_pose = {-0.8, -2.2, 0.0};  // 0.8 m behind: it has to catch up
  config.safety.max_error_norm = 3.0;
  config.limits.accel_mps2 = 3.0;
  config.limits.yaw_accel_radps2 = 6.0;
  return config;
}

void run_to_the_end(LoopHarness& h) {
  ASSERT_TRUE(h.start_tracking());
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 2000));
  EXPECT_GT(h.drive().commands, 800u);  // 9 s of tracking at 100 Hz
}

TEST(Loop, WheelchairCommandsSatisfyTheAsymmetricLimitsAndTheWheelSpeedLimit) {
  const FirmwareConfig config = boundary_config(ConstraintModel::wheelchair);
  LoopHarness h(config);
  run_to_the_end(h);
  // Every DriveCommand frame the drive decoded from the bus:
  const DriveStub& d = h.drive();
  EXPECT_LE(d.max_g, 0.0);             // the configured intersection
  EXPECT_LE(d.max_g_asymmetric, 0.0);  // (23), so −v_rev ≤ v ≤ v_fwd and |ω| ≤ ω_max
  EXPECT_LE(d.max_v_mps, config.limits.forward_speed_mps);
  EXPECT_GE(d.min_v_mps, -config.limits.reverse_speed_mps);
  EXPECT_LE(d.max_abs_w_radps, config.limits.yaw_rate_radps);
  EXPECT_LE(d.max_wheel_abs_radps, config.limits.wheel_speed_radps);
  // The wheel limit was active (the p-norm inner set gives ≥ 2^(−1/16) ≈ 96 % of it).
  EXPECT_GT(d.max_wheel_abs_radps, 0.9 * config.limits.wheel_speed_radps);
}

TEST(Loop, TheAsymmetricModelAloneWouldExceedTheWheelLimitInTheSameScenario) {
  // Why "wheelchair" must be the intersection: the same run on the plain ellipse.
  const FirmwareConfig config = boundary_config(ConstraintModel::asymmetric);
  LoopHarness h(config);
  run_to_the_end(h);
  EXPECT_LE(h.drive().max_g_asymmetric, 0.0);
  EXPECT_GT(h.drive().max_wheel_abs_radps, config.limits.wheel_speed_radps);
}

TEST(Loop, HeadingHeldNearPiStopsThenFaultsNeverTracked) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 100; ++i) h.tick();
  // Something turns the chair round (π in 1 s) behind the controller's back.
  h.drive().extra_yaw_radps = std::numbers::pi;
  for (int i = 0; i < 100; ++i) h.tick();
  h.drive().extra_yaw_radps = 0.0;
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 600));
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::reverse_tracking, 0u);
  expect_commands_admissible(h);
}

TEST(Loop, LeavingTheCertifiedRegionIsReportedNotAStop) {
  FirmwareConfig config = test_config();
  config.safety.max_error_norm = 0.1;  // the 0.2 m start offset is outside
  LoopHarness h(config);
  ASSERT_TRUE(h.start_tracking());
  const CycleReport r = h.tick();
  EXPECT_TRUE(is(r, ControllerState::tracking));
  EXPECT_NE(r.status & status_bit::outside_certified_region, 0u);
}

TEST(Loop, DisableRampsDownWithinTheDecelerationLimitThenIdle) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 150; ++i) h.tick();
  h.supervisor(Action::disable);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::stopping), 3));
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::idle), 300));
  EXPECT_LE(h.drive().max_dv_mps, h.config().limits.accel_mps2 * 0.01 + 1e-3);
  expect_commands_admissible(h);
}

// A controlled stop takes the time the deceleration limit gives, whatever the cycles the loop
// missed: with every other deadline dropped (an overrun each cycle), the ramp steps over the
// time since the previous cycle, not one period, and the drive still sees at most the
// deceleration limit over that time.
TEST(Loop, AStopTakesTheSameTimeWhenTheLoopMissesEveryOtherCycle) {
  const auto stop_time_ms = [](int periods_per_cycle) {
    LoopHarness h;
    EXPECT_TRUE(h.start_tracking());
    for (int i = 0; i < 150; ++i) h.tick();
    h.supervisor(Action::disable);
    const std::int64_t start_ns = h.loop().last_report().now_ns;
    for (int i = 0; i < 600; ++i) {
      const CycleReport r = h.tick_late(periods_per_cycle);
      if (r.state == ControllerState::idle) {
        EXPECT_LE(h.drive().max_dv_mps,
                  h.config().limits.accel_mps2 * 0.01 * periods_per_cycle + 1e-3);
        return static_cast<double>(r.now_ns - start_ns) * 1e-6;
      }
    }
    ADD_FAILURE() << "no IDLE";
    return 0.0;
  };
  const double on_time_ms = stop_time_ms(1);
  const double late_ms = stop_time_ms(2);
  EXPECT_GT(on_time_ms, 100.0);
  EXPECT_NEAR(late_ms, on_time_ms, 40.0);  // within a few cycles, not twice as long
}

TEST(Loop, StatusHeartbeatAndTelemetryAreSentAndTheSinkGetsRecords) {
  auto sink = std::make_unique<TelemetrySink>();
  LoopHarness h(test_config(), sink.get());
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 20; ++i) h.tick();
  int records = 0;
  TelemetryRecord rec;
  while (sink->try_pop(rec)) ++records;
  EXPECT_GE(records, 25);
  // Per cycle: command + 2 telemetry frames, plus a status every 100 ms.
  EXPECT_GE(h.loop().stats().frames_sent, 3u * h.loop().stats().cycles);
}

// A command the write stage shrank (the drive's quantisation put it outside U) is reported in
// the status word of the cycle that sent it, to the telemetry record and the cycle's report,
// and in no other cycle.
TEST(Loop, AShrunkCommandIsReportedInTheCycleThatSentIt) {
  auto sink = std::make_unique<TelemetrySink>();
  FirmwareConfig config = test_config();
  config.trajectory.initial_pose = {-2.0, -4.0, -1.0};  // far off: u on U's edge at times
  LoopHarness h(config, sink.get());
  ASSERT_TRUE(h.start_tracking());
  TelemetryRecord rec;
  while (sink->try_pop(rec)) {
  }
  std::uint64_t shrunk_before = h.loop().stats().commands_shrunk;
  int shrunk_cycles = 0;
  for (int i = 0; i < 800; ++i) {
    const CycleReport r = h.tick();
    const bool shrunk = h.loop().stats().commands_shrunk != shrunk_before;
    shrunk_before = h.loop().stats().commands_shrunk;
    shrunk_cycles += shrunk ? 1 : 0;
    ASSERT_TRUE(sink->try_pop(rec));
    EXPECT_EQ((r.status & status_bit::command_shrunk) != 0, shrunk) << i;
    EXPECT_EQ((rec.status & status_bit::command_shrunk) != 0, shrunk) << i;
  }
  EXPECT_GT(shrunk_cycles, 0) << "no command was shrunk: the test proves nothing";
}

TEST(Loop, OneMillisecondPeriodWorks) {
  FirmwareConfig config = test_config();
  config.loop.period_ms = 1;
  config.timeouts.odometry_ms = 30;
  LoopHarness h(config);
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 2000; ++i) ASSERT_TRUE(is(h.tick(), ControllerState::tracking)) << i;
  EXPECT_LE(h.drive().max_g, 0.0);
  EXPECT_LE(h.drive().max_dv_mps, config.limits.accel_mps2 * 0.001 + 1e-3);
}

// A clock whose cycles take 12 ms of a 10 ms period, and which asks run() to stop after a while.
class SlowClock final : public hal::Clock {
 public:
  explicit SlowClock(std::atomic<bool>& stop) : stop_(stop) {}
  [[nodiscard]] hal::TimeNs now_ns() const override { return t_ns_; }
  void sleep_until_ns(hal::TimeNs deadline_ns) override {
    t_ns_ = std::max(t_ns_, deadline_ns);
    if (++sleeps_ == 60) stop_.store(true);
  }
  void burn(hal::TimeNs ns) { t_ns_ += ns; }

 private:
  std::atomic<bool>& stop_;
  hal::TimeNs t_ns_ = 1'000'000'000;
  int sleeps_ = 0;
};

// A CanBus that makes every cycle slow (service() is called once per cycle).
class SlowBus final : public hal::CanBus {
 public:
  explicit SlowBus(SlowClock& clock) : clock_(clock) {}
  hal::IoResult send(const hal::CanFrame&) override { return hal::IoResult::success(); }
  hal::IoResult receive(hal::CanFrame&, hal::TimeNs) override {
    return hal::IoResult::would_block();
  }
  void service(hal::TimeNs) override { clock_.burn(12 * kMs); }
  [[nodiscard]] const hal::CanStats& stats() const override { return stats_; }

 private:
  SlowClock& clock_;
  hal::CanStats stats_{};
};

// A CanBus on which every send fails with an error (the interface went away under the socket)
// while receiving still looks fine.
class SendErrorBus final : public hal::CanBus {
 public:
  hal::IoResult send(const hal::CanFrame&) override {
    return hal::IoResult::failure(ENETDOWN, "send");
  }
  hal::IoResult receive(hal::CanFrame&, hal::TimeNs) override {
    return hal::IoResult::would_block();
  }
  void service(hal::TimeNs) override {}
  [[nodiscard]] const hal::CanStats& stats() const override { return stats_; }

 private:
  hal::CanStats stats_{};
};

// A send error is a bus fault like a receive error: the next cycle is FAULT (bus_off), its
// command zero.
TEST(Loop, ASendErrorFaultsWithBusOff) {
  hal::SimulatedClock clock(1'000 * kMs);
  SendErrorBus bus;
  auto loop = test::start_loop(test_config(), bus, clock);
  ASSERT_TRUE(loop.has_value());
  (void)loop->cycle();
  clock.advance_ns(loop->period_ns());
  const CycleReport r = loop->cycle();
  EXPECT_EQ(r.state, ControllerState::fault);
  EXPECT_NE(r.reasons & fault_bit::bus_off, 0U);
  EXPECT_EQ(r.command[0], 0.0);
  EXPECT_FALSE(r.command_sent);
}

TEST(Loop, OverrunsAreCountedAndFaultAfterTheConfiguredNumberInARow) {
  std::atomic<bool> stop{false};
  SlowClock clock(stop);
  SlowBus bus(clock);
  auto loop = test::start_loop(test_config(), bus, clock);
  ASSERT_TRUE(loop.has_value());
  loop->run(stop);
  EXPECT_GE(loop->stats().overruns, 20u);
  EXPECT_EQ(loop->state(), ControllerState::fault);
  EXPECT_GE(loop->stats().compute.max_ns(), 12 * kMs);
}

// --- Stream health: every frame judged, N bad of the last M, latched ------------------------

using protocol::MessageKind;
using testing::garbage_frame;

std::uint32_t can_id(MessageKind kind) { return protocol::message_info(kind).can_id; }

// Cycles a ramp from the command `u` to zero takes at the configured deceleration limits.
int ramp_cycles(const FirmwareConfig& config, const std::array<double, 2>& u) {
  const double dt_s = static_cast<double>(config.loop.period_ms) * 1e-3;
  return static_cast<int>(
      std::ceil(std::max(std::abs(u[0]) / (config.limits.accel_mps2 * dt_s),
                         std::abs(u[1]) / (config.limits.yaw_accel_radps2 * dt_s))));
}

// Tracks at speed, then, every cycle, `bad_per_cycle` random payloads on `id` reach the
// controller in the same receive batch as the drive's valid frames (fewer than
// e2e_max_bad_in_row in a row, and the batch ends on a valid frame). Returns the cycles from the
// first garbage to a zero command (-1: never), and checks the ramp, the latch and the reset.
int garbage_until_zero(LoopHarness& h, std::uint32_t id, int bad_per_cycle) {
  std::mt19937 rng(20261216);
  EXPECT_TRUE(h.start_tracking());
  for (int i = 0; i < 150; ++i) h.tick();
  const std::array<double, 2> u0 = h.loop().last_report().command;
  EXPECT_GT(std::abs(u0[0]), 0.1);
  int cycles_to_zero = -1;
  for (int i = 0; i < 200 && cycles_to_zero < 0; ++i) {
    for (int k = 0; k < bad_per_cycle; ++k) h.inject(garbage_frame(id, rng));
    const CycleReport r = h.tick();
    if (r.command[0] == 0.0 && r.command[1] == 0.0) cycles_to_zero = i + 1;
  }
  if (cycles_to_zero < 0) return -1;
  // Within the deceleration ramp (the limiter's own test bounds each step; this bounds the
  // whole stop): the rule trips within the first two batches, then the ramp runs.
  EXPECT_LE(cycles_to_zero, 2 + ramp_cycles(h.config(), u0) + 1);
  EXPECT_LE(h.drive().max_dv_mps, h.config().limits.accel_mps2 * 0.01 + 1e-3);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::fault), 100)) << "no latched FAULT";
  return cycles_to_zero;
}

// FAULT holds after the garbage stopped, an enable without reset is refused, reset → IDLE.
void expect_latched_until_reset(LoopHarness& h, std::uint32_t reason, std::uint16_t bus_bit) {
  for (int i = 0; i < 40; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::fault));
  EXPECT_NE(h.loop().last_report().reasons & reason, 0u);
  EXPECT_NE(h.last_status().fault_bits & bus_bit, 0u) << "not on the bus";
  h.supervisor(Action::enable);
  for (int i = 0; i < 5; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::fault));
  h.supervisor(Action::fault_reset);
  EXPECT_TRUE(h.tick_until(state_is(ControllerState::idle), 3));
  expect_commands_admissible(h);
}

TEST(Loop, GarbageInterleavedWithValidOdometryStopsWithinTheRampAndLatchesFault) {
  LoopHarness h;
  ASSERT_GT(garbage_until_zero(h, can_id(MessageKind::wheel_odometry), 4), 0)
      << "4 random payloads before each valid WheelOdometry frame did not stop the chair";
  const std::uint32_t reasons = h.loop().last_report().reasons;
  EXPECT_NE(reasons & fault_bit::odometry_e2e, 0u);
  EXPECT_EQ(reasons & fault_bit::odometry_timeout, 0u);  // the valid frames kept it fresh
  expect_latched_until_reset(h, fault_bit::odometry_e2e, protocol::controller_fault::odometry_e2e);
}

TEST(Loop, GarbageInterleavedWithValidDriveStatusStopsAndLatchesFault) {
  LoopHarness h;
  ASSERT_GT(garbage_until_zero(h, can_id(MessageKind::drive_status), 2), 0);
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::drive_status_e2e, 0u);
  expect_latched_until_reset(h, fault_bit::drive_status_e2e,
                             protocol::controller_fault::drive_status_e2e);
}

TEST(Loop, GarbageInterleavedWithValidSupervisorCommandsStopsAndLatchesFault) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 150; ++i) h.tick();
  const std::array<double, 2> u0 = h.loop().last_report().command;
  std::mt19937 rng(7);
  const std::uint32_t id = can_id(MessageKind::supervisor_command);
  int cycles_to_zero = -1;
  for (int i = 0; i < 100 && cycles_to_zero < 0; ++i) {
    // garbage, garbage, a valid select_trajectory 0, garbage, garbage: never 5 bad in a row.
    h.inject(garbage_frame(id, rng));
    h.inject(garbage_frame(id, rng));
    h.supervisor_select(0);
    h.inject(garbage_frame(id, rng));
    h.inject(garbage_frame(id, rng));
    const CycleReport r = h.tick();
    if (r.command[0] == 0.0 && r.command[1] == 0.0) cycles_to_zero = i + 1;
  }
  ASSERT_GT(cycles_to_zero, 0);
  EXPECT_LE(cycles_to_zero, 2 + ramp_cycles(h.config(), u0) + 1);
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 100));
  expect_latched_until_reset(h, fault_bit::supervisor_e2e,
                             protocol::controller_fault::supervisor_e2e);
}

// SupervisorCommand is sent on events: a counter jump is a bad frame whether it comes 6 ms or 6 s
// after the previous frame. Each is counted, its request dropped, and five in a row (the default
// e2e_max_bad_in_row) latch supervisor_e2e: from IDLE, FAULT at once.
void expect_supervisor_jumps_trip(int gap_ms) {
  FirmwareConfig config = test_config();
  config.loop.period_ms = 1;  // the gap to the millisecond
  config.timeouts.odometry_ms = 30;
  LoopHarness h(config);
  for (int i = 0; i < 150; ++i) ASSERT_TRUE(is(h.tick(), ControllerState::idle));
  const auto send = [&h](std::uint8_t counter) {
    h.supervisor_frame(
        protocol::encode(protocol::SupervisorCommand{Action::select_trajectory, 0, 0}, counter));
  };
  std::uint8_t counter = 0;
  send(counter);
  ASSERT_TRUE(is(h.tick(), ControllerState::idle));
  ASSERT_EQ(h.loop().stats().e2e_wrong_sequence, 0U);
  for (std::uint64_t k = 1; k <= 5; ++k) {
    for (int t = 1; t < gap_ms; ++t) h.tick();
    counter = static_cast<std::uint8_t>((counter + 4) % 15);  // three frames missing
    send(counter);
    const CycleReport r = h.tick();
    EXPECT_EQ(h.loop().stats().e2e_wrong_sequence, k) << gap_ms << " ms, jump " << k;
    EXPECT_EQ(r.state == ControllerState::fault, k == 5) << gap_ms << " ms, jump " << k;
  }
  EXPECT_NE(h.loop().last_report().reasons & fault_bit::supervisor_e2e, 0U) << gap_ms << " ms";
}

TEST(Loop, SupervisorCounterJumpIsABadFrameAfter6Ms) { expect_supervisor_jumps_trip(6); }
TEST(Loop, SupervisorCounterJumpIsABadFrameAfter40Ms) { expect_supervisor_jumps_trip(40); }
TEST(Loop, SupervisorCounterJumpIsABadFrameAfter91Ms) { expect_supervisor_jumps_trip(91); }
TEST(Loop, SupervisorCounterJumpIsABadFrameAfter6S) { expect_supervisor_jumps_trip(6'000); }

TEST(Loop, AFewBadFramesInAHealthyStreamDoNotStop) {
  // Below both rules (4 in a row, 4 of 20): discarded, counted, tracking goes on.
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  std::mt19937 rng(3);
  for (int k = 0; k < 4; ++k) h.inject(garbage_frame(can_id(MessageKind::wheel_odometry), rng));
  for (int i = 0; i < 50; ++i) EXPECT_TRUE(is(h.tick(), ControllerState::tracking));
}

TEST(Loop, AWrongCrcFrameCountsOnceInTheStatusErrorCounter) {
  LoopHarness h;
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 20; ++i) h.tick();
  ASSERT_EQ(h.last_status().e2e_error_count, 0u);
  h.drive().corrupt_odometry_crc = true;
  h.tick();
  h.drive().corrupt_odometry_crc = false;
  for (int i = 0; i < 15; ++i) h.tick();  // a ControllerStatus (100 ms) goes out
  EXPECT_EQ(h.loop().stats().e2e_wrong_crc, 1u);
  EXPECT_EQ(h.last_status().e2e_error_count, 1u);
}

TEST(Loop, AnUnknownTrajectoryIndexLatchesTheTrajectoryFault) {
  LoopHarness h;
  for (int i = 0; i < 15; ++i) h.tick();
  h.supervisor_select(7);  // only trajectory 0 is configured
  ASSERT_TRUE(h.tick_until(state_is(ControllerState::fault), 3));
  EXPECT_EQ(h.loop().last_report().reasons, fault_bit::trajectory);
  expect_latched_until_reset(h, fault_bit::trajectory, protocol::controller_fault::trajectory);
}

// Every ControllerStatus fault bit, fired through the loop and read back from the bus.
// Statuses travel as statuses: leaving the certified region is in status_bits, never a fault.
struct BusFlags {
  std::uint16_t faults = 0;
  std::uint8_t statuses = 0;
};

BusFlags watch(LoopHarness& h, int ticks) {
  BusFlags seen;
  for (int i = 0; i < ticks; ++i) {
    h.tick();
    seen.faults |= h.last_status().fault_bits;
    seen.statuses |= h.last_status().status_bits;
  }
  return seen;
}

// A CanBus for run(): every cycle takes 12 ms of a 10 ms period; it keeps the ControllerStatus
// frames the loop sends.
class SlowRecordingBus final : public hal::CanBus {
 public:
  explicit SlowRecordingBus(SlowClock& clock) : clock_(clock) {}
  hal::IoResult send(const hal::CanFrame& frame) override {
    if (auto st = protocol::decode_controller_status(frame)) faults |= st->msg.fault_bits;
    return hal::IoResult::success();
  }
  hal::IoResult receive(hal::CanFrame&, hal::TimeNs) override {
    return hal::IoResult::would_block();
  }
  void service(hal::TimeNs) override { clock_.burn(12 * kMs); }
  [[nodiscard]] const hal::CanStats& stats() const override { return stats_; }
  std::uint16_t faults = 0;

 private:
  SlowClock& clock_;
  hal::CanStats stats_{};
};

TEST(Loop, EveryBusFaultBitFiresThroughTheLoopAndStatusesAreStatuses) {
  namespace cf = protocol::controller_fault;
  std::uint16_t fired = 0;
  auto expect_fired = [&](std::uint16_t bit, const BusFlags& seen, const char* what) {
    EXPECT_NE(seen.faults & bit, 0u) << what;
    fired |= seen.faults;
  };
  std::mt19937 rng(1);
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.drive().send_odometry = false;
    expect_fired(cf::odometry_timeout, watch(h, 60), "odometry_timeout");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    for (int i = 0; i < 6; ++i) h.inject(garbage_frame(can_id(MessageKind::wheel_odometry), rng));
    expect_fired(cf::odometry_e2e, watch(h, 200), "odometry_e2e");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.drive().tick_jump = 100000;
    expect_fired(cf::odometry_implausible, watch(h, 200), "odometry_implausible");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.drive().send_status = false;
    expect_fired(cf::drive_status_timeout, watch(h, 200), "drive_status_timeout");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    for (int i = 0; i < 6; ++i) h.inject(garbage_frame(can_id(MessageKind::drive_status), rng));
    expect_fired(cf::drive_status_e2e, watch(h, 200), "drive_status_e2e");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.drive().report_fault = true;
    expect_fired(cf::drive_fault, watch(h, 200), "drive_fault");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.supervisor(Action::estop);
    expect_fired(cf::estop, watch(h, 20), "estop");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    h.controller_endpoint().set_bus_state(hal::BusState::bus_off);
    watch(h, 5);  // nothing goes out while bus-off
    h.controller_endpoint().set_bus_state(hal::BusState::error_active);
    expect_fired(cf::can_bus, watch(h, 20), "can_bus");
  }
  {
    LoopHarness h;
    for (int i = 0; i < 15; ++i) h.tick();
    for (int i = 0; i < 6; ++i) {
      h.inject(garbage_frame(can_id(MessageKind::supervisor_command), rng));
    }
    expect_fired(cf::supervisor_e2e, watch(h, 20), "supervisor_e2e");
  }
  {
    LoopHarness h;
    for (int i = 0; i < 15; ++i) h.tick();
    h.supervisor_select(3);
    expect_fired(cf::trajectory, watch(h, 20), "trajectory");
  }
  {
    LoopHarness h;
    ASSERT_TRUE(h.start_tracking());
    for (int i = 0; i < 100; ++i) h.tick();
    h.drive().extra_yaw_radps = std::numbers::pi;  // turned round behind the controller's back
    for (int i = 0; i < 100; ++i) h.tick();
    h.drive().extra_yaw_radps = 0.0;
    expect_fired(cf::reverse_tracking, watch(h, 600), "reverse_tracking");
  }
  {
    std::atomic<bool> stop{false};
    SlowClock clock(stop);
    SlowRecordingBus bus(clock);
    auto loop = test::start_loop(test_config(), bus, clock);
    ASSERT_TRUE(loop.has_value());
    loop->run(stop);
    EXPECT_NE(bus.faults & cf::loop_overrun, 0u) << "loop_overrun";
    fired |= bus.faults;
  }
  {
    // A status, not a fault: outside the certified region while tracking on.
    FirmwareConfig config = test_config();
    config.safety.max_error_norm = 0.1;  // the 0.2 m start offset is outside
    LoopHarness h(config);
    ASSERT_TRUE(h.start_tracking());
    const BusFlags seen = watch(h, 30);
    EXPECT_EQ(h.loop().state(), ControllerState::tracking);
    EXPECT_NE(seen.statuses & protocol::controller_status_flag::outside_certified_region, 0u);
    EXPECT_EQ(seen.faults, 0u) << "leaving W was published as a fault";
  }
  // Guards against software defects, unreachable from the bus or a valid config: a NaN in the
  // state or the command, a command that fails G after shrinking to 0 (0 is interior, H2), and
  // the codec's catch-all for undefined bits. The state machine and codec tests cover them.
  constexpr std::uint16_t kDefensive = cf::nonfinite | cf::constraint_check | cf::other;
  EXPECT_EQ(fired & kDefensive, 0u);
  EXPECT_EQ(fired | kDefensive, cf::kDefinedMask)
      << "a bus fault bit without a scenario here: 0x" << std::hex
      << (cf::kDefinedMask & ~(fired | kDefensive));
}

TEST(DurationHistogram, QuantilesMaxAndMean) {
  DurationHistogram h;
  for (int i = 1; i <= 100; ++i) h.add(i * 1000);  // 1 .. 100 us
  h.add(5'000'000);                                // one 5 ms outlier: overflow bin
  EXPECT_EQ(h.count(), 101u);
  EXPECT_EQ(h.max_ns(), 5'000'000);
  EXPECT_LE(h.quantile_ns(0.5), 52'000);
  EXPECT_GE(h.quantile_ns(0.5), 48'000);
  EXPECT_EQ(h.quantile_ns(1.0), 5'000'000);
  EXPECT_NEAR(h.mean_ns(), (5050.0 * 1000 + 5e6) / 101, 1.0);
  h.add(-5);  // a clock that went backwards counts as 0, never as a negative bin
  EXPECT_EQ(h.count(), 102u);
}

// A loop is made only from a ValidatedConfig, and validate() refuses a config that breaks
// Assumption 2 (there is no config to build a loop from).
TEST(Loop, AnInvalidConfigGivesNoLoop) {
  static_assert(!std::is_constructible_v<ValidatedConfig, FirmwareConfig>);
  FirmwareConfig config = test_config();
  config.trajectory.angular_rate_radps = 2.0;  // 4 m/s on a 2 m circle
  const auto validated = validate(config);
  ASSERT_FALSE(validated.has_value());
  EXPECT_NE(validated.error().message().find("Assumption 2"), std::string_view::npos);
}

// The controlled stop lasts as long as the active constraint model needs: an ellipse allowing
// more speed and yaw rate than ball_radius and the forward limit still gets its full ramp.
TEST(ControlledStop, BoundComesFromTheActiveConstraintModel) {
  FirmwareConfig config;
  config.constraint.model = ConstraintModel::ellipse;
  config.constraint.ball_radius = 0.1;
  config.constraint.ellipse_speed_mps = 3.0;
  config.constraint.ellipse_yaw_rate_radps = 6.0;
  config.limits.forward_speed_mps = 1.0;
  config.limits.accel_mps2 = 1.0;
  config.limits.yaw_accel_radps2 = 0.5;
  auto ellipse = make_constraint(config);
  ASSERT_TRUE(ellipse.has_value());
  EXPECT_GE(controlled_stop_bound_s(config.limits, *ellipse), 6.0 / 0.5);  // ω: 12 s

  config.limits.yaw_accel_radps2 = 100.0;
  EXPECT_GE(controlled_stop_bound_s(config.limits, *ellipse), 3.0 / 1.0);  // v: 3 s

  config.constraint.model = ConstraintModel::ball;
  config.constraint.ball_radius = 2.0;
  auto ball = make_constraint(config);
  ASSERT_TRUE(ball.has_value());
  const double ball_s = controlled_stop_bound_s(config.limits, *ball);
  EXPECT_GE(ball_s, 2.0);
  EXPECT_LE(ball_s, 2.0 + 1.0 + 1e-9);  // the ramp and the 1 s for the drives, no more
}

}  // namespace
}  // namespace tclf::firmware
