// Each stage of the control cycle on its own (loop_stages.hpp): read, update and write, with
// typed inputs built by hand instead of a whole loop.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <optional>
#include <ostream>

#include "loop_harness.hpp"
#include "tclf/firmware/loop_stages.hpp"
#include "tclf/hal/simulated_clock.hpp"
#include "tclf/hal/virtual_can.hpp"

namespace tclf::firmware {
namespace {

using testing::kMs;
using testing::test_config;

// Fresh, healthy drive inputs whose wheels stand at `angle_rad` (a sample every call).
drive::DriveInputs standing_drive(hal::TimeNs now_ns, bool ready, double angle_rad = 0.0) {
  drive::DriveInputs d;
  d.position = {true, true, false, 0};
  d.status = {true, true, false, 0};
  d.ready = ready;
  d.sample_count = 1;
  d.samples[0] = {{angle_rad, angle_rad}, now_ns};
  return d;
}

// The update stage of a config built in code, through validate() and build().
UpdateStage create_stage(const FirmwareConfig& config) {
  const auto validated = validate(config);
  EXPECT_TRUE(validated.has_value()) << validated.error().message();
  const auto plant = build(*validated);
  EXPECT_TRUE(plant.has_value()) << plant.error().message();
  return UpdateStage::create(*validated, *plant, /*challenge_seed=*/7);
}

class UpdateStageTest : public ::testing::Test {
 protected:
  UpdateStageTest() : stage_(create_stage(test_config())) {}

  // Healthy inputs of the next cycle; an enable carries the current challenge.
  LoopInputs inputs(bool ready, bool enable = false) const {
    LoopInputs in;
    in.now_ns = now_ns_;
    in.drive = standing_drive(now_ns_, ready);
    in.supervisor.enable = enable;
    in.supervisor.enable_challenge = stage_.state_machine().challenge();
    in.supervisor.challenge_used = enable;
    in.supervisor_stream = {true, true, false, 0};
    return in;
  }
  // update(), then after_write() with what the write stage found (by default: the command sent
  // as computed).
  UpdateOutput cycle(const LoopInputs& in, const std::optional<WriteOutput>& write = {},
                     FaultSet loop_faults = {}) {
    UpdateOutput out = stage_.update(in, loop_faults);
    WriteOutput sent;
    sent.u_sent = out.u_cmd;
    stage_.after_write(write.value_or(sent), out);
    now_ns_ += 10 * kMs;
    return out;
  }
  UpdateOutput step(bool ready, bool enable = false) { return cycle(inputs(ready, enable)); }

  UpdateStage stage_;
  hal::TimeNs now_ns_ = 1000 * kMs;
};

TEST_F(UpdateStageTest, EnableStartsTrackingWithACommandInsideU) {
  (void)step(true);
  const UpdateOutput first = step(true, /*enable=*/true);
  EXPECT_TRUE(first.entered_tracking);
  EXPECT_TRUE(first.drive.enable);
  EXPECT_FALSE(first.drive.quick_stop);
  bool moved = false;
  for (int k = 0; k < 50; ++k) {
    const UpdateOutput out = step(true);
    ASSERT_EQ(out.state, ControllerState::tracking);
    EXPECT_LE(constraint_value(stage_.constraint(), out.x, out.u_cmd), 0.0);
    moved = moved || out.u_cmd.norm() > 0.05;
  }
  EXPECT_TRUE(moved) << "the controller never commanded motion";
}

// A drive that needs an enable sequence (CiA 402, ODrive) follows only once ready: until then the
// command is 0 and the trajectory clock stays at 0, so the chair does not start behind the path.
TEST_F(UpdateStageTest, TrackingWaitsForTheDrivesToBeReady) {
  (void)step(false);
  const UpdateOutput first = step(false, /*enable=*/true);
  ASSERT_TRUE(first.entered_tracking);
  for (int k = 0; k < 30; ++k) {  // 300 ms of an enable sequence
    const UpdateOutput out = step(false);
    ASSERT_EQ(out.state, ControllerState::tracking);
    EXPECT_TRUE(out.drive.enable) << "the profile needs enable to run its sequence";
    EXPECT_EQ(out.t_s, 0.0) << "the trajectory clock ran while the drives were not ready";
    EXPECT_EQ(out.u_cmd.norm(), 0.0) << "a command while the drives were not ready";
  }
  (void)step(true);
  const UpdateOutput running = step(true);
  EXPECT_NEAR(running.t_s, 0.01, 1e-9) << "tracking starts from t = 0 once ready";
  EXPECT_GT(running.u_raw.norm(), 0.0);
}

// The odometry's sample period is the profile's: CiA 402 drives sample 0x6064 at each SYNC. With
// SYNC every 50 ms (loop 10 ms) and one TPDO received 40 ms late, the next one comes 10 ms after
// it with 50 ms of motion at 80 % of the wheel-speed limit: real motion, which a bound from the
// 10 ms WheelOdometry period rejects as a glitch.
TEST(UpdateStageFacts, OdometryFollowsTheCia402SyncPeriod) {
  FirmwareConfig config = test_config();
  config.drive.profile = DriveProfileType::cia402;
  config.drive.sync_period_ms = 50;
  UpdateStage stage = create_stage(config);

  const double wheel_radps = 0.8 * config.limits.wheel_speed_radps;
  const hal::TimeNs t0_ns = 1000 * kMs;
  // {sampled at, received at} [ms after t0].
  const std::array<std::array<hal::TimeNs, 2>, 5> tpdos{
      {{0, 0}, {50, 50}, {100, 100}, {150, 190}, {200, 200}}};
  for (const auto& [sampled_ms, received_ms] : tpdos) {
    LoopInputs in;
    in.now_ns = t0_ns + received_ms * kMs;
    in.drive = standing_drive(in.now_ns, /*ready=*/false,
                              wheel_radps * static_cast<double>(sampled_ms) * 1e-3);
    in.supervisor_stream = {true, true, false, 0};
    (void)stage.update(in, FaultSet{});
  }
  EXPECT_EQ(stage.odometry().rejected_count(), 0U)
      << "a 50 ms step received 10 ms after the previous one was taken for a glitch";
  // Never over less than one SYNC period: the late pair gives the true speed, not 5 times it.
  EXPECT_NEAR(stage.odometry().left_wheel_radps(), wheel_radps, 1e-6);
}

TEST_F(UpdateStageTest, FaultAsksForTheDrivesQuickStop) {
  (void)step(true);
  (void)step(true, /*enable=*/true);
  WriteOutput failed;
  failed.check_failed = true;
  (void)cycle(inputs(true), failed);
  const UpdateOutput out = step(true);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_TRUE(out.drive.quick_stop);
  EXPECT_FALSE(out.drive.estop) << "not an e-stop: no drive e-stop (ODrive Estop)";
  EXPECT_FALSE(out.drive.enable);
  EXPECT_EQ(out.u_cmd.norm(), 0.0);
  LoopInputs estop = inputs(true);
  estop.supervisor.estop = true;
  EXPECT_TRUE(cycle(estop).drive.estop);
}

// What the write stage found belongs to the cycle it happened in: a shrunk command shows in that
// cycle's status word (and only in it), a failed command check is FAULT in that cycle's output
// (state, reasons, the new challenge), and what the drives apply is the limiter's next start.
TEST_F(UpdateStageTest, AfterWriteMakesTheWritesEffectsPartOfThatCycle) {
  (void)step(true);
  (void)step(true, /*enable=*/true);
  for (int k = 0; k < 5; ++k) (void)step(true);
  WriteOutput shrunk;
  shrunk.u_sent = Vec<2>(0.05, 0.0);
  shrunk.shrunk = true;
  const UpdateOutput first = cycle(inputs(true), shrunk);
  EXPECT_EQ(first.state, ControllerState::tracking);
  EXPECT_NE(first.status & status_bit::command_shrunk, 0U);
  EXPECT_EQ(stage_.u_prev(), shrunk.u_sent);
  EXPECT_EQ(step(true).status & status_bit::command_shrunk, 0U) << "a status of one cycle";

  const std::uint16_t challenge = stage_.state_machine().challenge();
  WriteOutput failed;
  failed.check_failed = true;
  const UpdateOutput out = cycle(inputs(true), failed);
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_EQ(out.reasons, fault_bit::command_check);
  EXPECT_NE(out.challenge, challenge);
  EXPECT_EQ(out.challenge, stage_.state_machine().challenge());
  EXPECT_EQ(stage_.u_prev(), Vec<2>::Zero());
}

// The faults raised outside the update stage (the loop's overruns, a send error) react this
// cycle; an enable that does not carry the current challenge is refused as stale.
TEST_F(UpdateStageTest, LoopFaultsAndAStaleEnableReachTheStateMachine) {
  (void)step(true);
  LoopInputs stale = inputs(true, /*enable=*/true);
  stale.supervisor.enable_challenge ^= 1U;
  const UpdateOutput refused = cycle(stale);
  EXPECT_EQ(refused.state, ControllerState::idle);
  EXPECT_NE(refused.status & status_bit::enable_rejected, 0U);
  (void)step(true);
  ASSERT_EQ(step(true, /*enable=*/true).state, ControllerState::tracking);
  const UpdateOutput out = cycle(inputs(true), {}, FaultSet{FaultId::overruns});
  EXPECT_EQ(out.state, ControllerState::fault);
  EXPECT_EQ(out.reasons, fault_bit::overruns);
}

TEST(LoopFaults, OverrunsFaultAfterOverrunsToFaultInARow) {
  EXPECT_FALSE(overruns_fault(19, 20));
  EXPECT_TRUE(overruns_fault(20, 20));
  EXPECT_TRUE(overruns_fault(21, 20));
  EXPECT_FALSE(overruns_fault(0, 1));
  EXPECT_TRUE(overruns_fault(1, 1));
}

// While TRACKING, |e3| beyond the threshold for the hold time (1 s at 10 ms cycles) raises
// reverse_tracking; a brief excursion, or another state, starts the hold over.
TEST(ReverseTracking, HeadingHeldNearPiForTheHoldTime) {
  constexpr double kNearPi = 3.0;
  ReverseTrackingMonitor m(2.6, 1000 * kMs);
  hal::TimeNs t = 0;
  for (int k = 0; k < 100; ++k, t += 10 * kMs) {
    ASSERT_FALSE(m.held(true, t, k % 2 == 0 ? kNearPi : -kNearPi)) << k;
  }
  EXPECT_TRUE(m.held(true, t, kNearPi));
  t += 10 * kMs;
  EXPECT_FALSE(m.held(true, t, 0.5)) << "back below the threshold";
  for (int k = 0; k < 100; ++k, t += 10 * kMs) ASSERT_FALSE(m.held(true, t, kNearPi)) << k;
  EXPECT_FALSE(m.held(false, t, kNearPi)) << "not TRACKING";
  t += 10 * kMs;
  EXPECT_FALSE(m.held(true, t, kNearPi));
  EXPECT_FALSE(m.held(true, t + 10 * kMs, std::nan(""))) << "a NaN e3 is not reverse";
}

class BusStageTest : public ::testing::Test {
 protected:
  BusStageTest()
      : bus_(clock_, hal::VirtualCanConfig{}),
        controller_(*bus_.attach()),
        peer_(*bus_.attach()),
        config_(test_config()),
        profile_(*drive::make_drive_profile(config_)),
        out_(*controller_, clock_, stats_) {}

  std::vector<hal::CanFrame> drain_peer() {
    std::vector<hal::CanFrame> frames;
    hal::CanFrame frame;
    while (peer_->receive(frame, 0).ok()) frames.push_back(frame);
    return frames;
  }

  hal::SimulatedClock clock_{1'000 * kMs};
  hal::VirtualCanBus bus_;
  hal::VirtualCanEndpoint* controller_;
  hal::VirtualCanEndpoint* peer_;
  FirmwareConfig config_;
  LoopStats stats_{};
  drive::DriveProfileVariant profile_;
  BusWriter out_;
};

// What the drive will apply is checked, not what was computed: a command at the edge of U whose
// quantised wheel speeds fall outside is shrunk until the decoded frame is inside.
TEST_F(BusStageTest, WriteChecksTheDecodedFrameAgainstU) {
  const WriteStage writer(config_);
  auto constraint = make_constraint(config_);
  ASSERT_TRUE(constraint.has_value());
  UpdateOutput cmd;
  cmd.state = ControllerState::tracking;
  cmd.drive.enable = true;
  // The read stage configures the profile in the first cycle; the write stage follows it.
  std::visit([&](drive::DriveProfile auto& p) { configure_if_unconfigured(p, clock_.now_ns()); },
             profile_);
  // Full forward speed: G = 0 up to rounding, so quantisation can land outside.
  for (const double scale : {1.0, 0.99999, 1.00001}) {
    cmd.u_cmd = Vec<2>(config_.limits.forward_speed_mps * scale, 0.3);
    const WriteOutput w = writer.write(cmd, *constraint, clock_.now_ns(), profile_, out_);
    ASSERT_FALSE(w.check_failed);
    const auto frames = drain_peer();
    ASSERT_EQ(frames.size(), 1u);
    const auto decoded = protocol::decode_drive_command(frames[0]);
    ASSERT_TRUE(decoded.has_value());
    const Vec<2> u = body_velocity_from(
        geometry_of(config_), {decoded->msg.left_wheel_radps, decoded->msg.right_wheel_radps});
    EXPECT_LE(constraint_value(*constraint, cmd.x, u), 0.0) << scale;
    EXPECT_NEAR(u(0), w.u_sent(0), 1e-12);
    EXPECT_TRUE(decoded->msg.enable);
  }
}

TEST_F(BusStageTest, ReadSplitsDriveFramesFromSupervisorFrames) {
  ReadStage reader(config_, *controller_, stats_);
  const std::uint16_t challenge = 0x1234;
  protocol::SupervisorCommand enable;
  enable.action = protocol::SupervisorAction::enable;
  enable.challenge = challenge;
  ASSERT_TRUE(peer_->send(protocol::encode(protocol::WheelOdometry{100, 200}, 0)).ok());
  ASSERT_TRUE(peer_->send(protocol::encode(enable, 0)).ok());
  hal::CanFrame corrupted = protocol::encode(enable, 1);
  corrupted.data[0] ^= 0xFFU;  // the CRC byte
  ASSERT_TRUE(peer_->send(corrupted).ok());

  const LoopInputs in = reader.read(clock_.now_ns(), challenge, profile_);
  EXPECT_TRUE(in.supervisor.enable);
  EXPECT_EQ(in.supervisor.enable_challenge, challenge);
  EXPECT_EQ(in.drive.sample_count, 1u) << "the odometry frame went to the drive profile";
  EXPECT_EQ(stats_.frames_received, 3u);
  EXPECT_EQ(stats_.decode_errors, 1u) << "the corrupted supervisor frame";
  EXPECT_EQ(stats_.e2e_wrong_crc, 1u);
  EXPECT_TRUE(in.bus_ok);
}

}  // namespace
}  // namespace tclf::firmware

namespace tclf::protocol {
// gtest prints an E2EStatus by name.
inline void PrintTo(E2EStatus status, std::ostream* os) { *os << to_string(status); }
}  // namespace tclf::protocol

namespace tclf::firmware {
namespace {

// The SupervisorCommand stream with the rules the read stage gives it. It is sent on events, so a
// counter jump (more than the 2 steps tolerated) is a bad frame whatever the gap before it, and
// e2e_max_bad_in_row (5) of them in a row trip the stream, as docs/protocol.md says.
class SupervisorStream : public ::testing::TestWithParam<int> {};

TEST_P(SupervisorStream, CounterJumpIsABadFrameWhateverTheGapAndFiveInARowTrip) {
  const hal::TimeNs gap_ns = GetParam() * kMs;
  const FirmwareConfig config;
  ASSERT_EQ(config.safety.e2e_max_bad_in_row, 5);
  protocol::StreamHealth h(ReadStage::supervisor_stream_config(config));
  hal::TimeNs now = 1000 * kMs;
  std::uint8_t counter = 0;
  ASSERT_EQ(h.on_frame(counter, now), protocol::E2EStatus::ok);
  for (int k = 0; k < 5; ++k) {
    EXPECT_FALSE(h.poll(now).tripped) << k;
    counter = static_cast<std::uint8_t>((counter + 4) % 15);  // three frames missing
    now += gap_ns;
    EXPECT_EQ(h.on_frame(counter, now), protocol::E2EStatus::wrong_sequence) << "jump " << k;
  }
  EXPECT_TRUE(h.poll(now).tripped);
}

TEST_P(SupervisorStream, NextCounterIsUsableWhateverTheGap) {
  const hal::TimeNs gap_ns = GetParam() * kMs;
  protocol::StreamHealth h(ReadStage::supervisor_stream_config(FirmwareConfig{}));
  protocol::AliveCounter sender;
  hal::TimeNs now = 1000 * kMs;
  for (int k = 0; k < 20; ++k) {
    EXPECT_TRUE(protocol::is_usable(h.on_frame(sender.next(), now += gap_ns))) << k;
  }
  const protocol::StreamHealthSnapshot snap = h.poll(now + gap_ns);
  EXPECT_FALSE(snap.tripped);
  EXPECT_TRUE(snap.healthy);  // no timeout: silence between events is normal
}

INSTANTIATE_TEST_SUITE_P(GapsMs, SupervisorStream, ::testing::Values(6, 40, 91, 6'000, 12'000));

TEST(SupervisorStream, ReadStageUsesTheEventConfig) {
  FirmwareConfig config;
  config.safety.e2e_max_bad_in_row = 7;
  hal::SimulatedClock clock;
  hal::VirtualCanBus bus(clock, hal::VirtualCanConfig{});
  auto endpoint = bus.attach();
  ASSERT_TRUE(endpoint.has_value());
  LoopStats stats;
  const ReadStage stage(config, **endpoint, stats);
  const protocol::StreamHealthConfig& used = stage.supervisor_health().config();
  EXPECT_EQ(used.e2e.timeout_ns, INT64_MAX);
  EXPECT_EQ(used.e2e.bad_to_fault, 7);
  EXPECT_EQ(used.window_frames, config.safety.e2e_window_frames);
}

}  // namespace
}  // namespace tclf::firmware
