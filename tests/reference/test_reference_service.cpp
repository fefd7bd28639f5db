// ReferenceService (reference_service.hpp) against a stand-in for the loop (a ReferenceSwitch
// polled and published by hand): each start-mode rule refuses with its reason, the accepted
// references reach the loop's side with the right ticket, and what no longer applies at the
// hand-off is dropped as superseded.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <numbers>
#include <string>

#include "tclf/firmware/reference/reference_service.hpp"

namespace tclf::firmware {
namespace {

constexpr double kPi = std::numbers::pi;

FirmwareConfig runtime_config() {
  FirmwareConfig config;
  config.envelope.mode = EnvelopeMode::uncertified;
  return config;
}

std::string why(const ReferenceAnswer& a) {
  return a ? std::string("accepted")
           : std::string(to_string(a.error().reason)) + ": " + std::string(a.error().message());
}

// n points 1 m apart from (x, y) along heading h.
std::unique_ptr<ReferenceRequest> straight(std::uint32_t sequence, double x, double y, double h,
                                           int n = 8, StartMode mode = StartMode::replace) {
  auto rq = std::make_unique<ReferenceRequest>();
  rq->kind = RequestKind::path;
  rq->mode = mode;
  rq->sequence = sequence;
  rq->trajectory_id = 100 + sequence;
  rq->cruise_mps = 0.5;
  rq->count = static_cast<std::size_t>(n);
  for (int i = 0; i < n; ++i) rq->points_path[i] = {x + i * std::cos(h), y + i * std::sin(h)};
  return rq;
}

std::unique_ptr<ReferenceRequest> cancel(std::uint32_t sequence) {
  auto rq = std::make_unique<ReferenceRequest>();
  rq->kind = RequestKind::cancel;
  rq->mode = StartMode::cancel;
  rq->sequence = sequence;
  return rq;
}

class ReferenceServiceTest : public ::testing::Test {
 protected:
  explicit ReferenceServiceTest(const FirmwareConfig& config = runtime_config())
      : channel_(std::make_unique<ReferenceChannel>()),
        switch_(*channel_),
        service_(std::make_unique<ReferenceService>(*ReferenceService::create(config, *channel_))) {
    loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0});
  }

  // One loop cycle: take and switch, then publish the snapshot.
  ReferenceSwitch::Change loop(ControllerState state, double t_s, std::array<double, 3> pose) {
    const bool running = state == ControllerState::tracking || state == ControllerState::stopping;
    const ReferenceSwitch::Change change = switch_.poll(state, running, t_s);
    LoopSnapshot s;
    s.state = state;
    s.pose = pose;
    s.t_s = t_s;
    s.duration_s = duration();
    switch_.publish(s);
    return change;
  }
  double duration() const {
    return switch_.active() != nullptr ? switch_.active()->duration_s() : 20.0;  // the circle
  }
  ReferenceAnswer submit(const std::unique_ptr<ReferenceRequest>& rq) {
    return service_->submit(*rq);
  }
  // A replace from the chair at the origin, accepted and active while TRACKING.
  void track_a_runtime_reference() {
    loop(ControllerState::tracking, 1.0, {0.0, 0.0, 0.0});
    ASSERT_TRUE(submit(straight(1, 0.0, 0.0, 0.0)));
    ASSERT_TRUE(loop(ControllerState::tracking, 1.01, {0.005, 0.0, 0.0}).changed);
    ASSERT_NE(switch_.active(), nullptr);
  }
  void expect_refused(const ReferenceAnswer& a, ReferenceReason reason) {
    ASSERT_FALSE(a) << "accepted, expected " << to_string(reason);
    EXPECT_EQ(a.error().reason, reason) << why(a);
    EXPECT_GT(a.error().message().size(), 20u);
    EXPECT_EQ(switch_.status(0.0, 0.0).last_refusal, reason);
  }

  std::unique_ptr<ReferenceChannel> channel_;
  ReferenceSwitch switch_;
  std::unique_ptr<ReferenceService> service_;
};

TEST(ReferenceServiceOff, EnvelopeOffAcceptsNothing) {
  auto channel = std::make_unique<ReferenceChannel>();
  auto service = *ReferenceService::create(FirmwareConfig{}, *channel);  // mode = "off"
  const auto a = service.submit(*straight(1, 0.0, 0.0, 0.0));
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().reason, ReferenceReason::envelope_off) << why(a);
  EXPECT_FALSE(channel->references.pending());
}

TEST_F(ReferenceServiceTest, MalformedStaleAndOversizedRequestsAreRefused) {
  auto rq = straight(1, 0.0, 0.0, 0.0);
  rq->mode = StartMode::cancel;  // a path with mode cancel
  expect_refused(submit(rq), ReferenceReason::malformed_request);
  auto c = cancel(2);
  c->mode = StartMode::append;
  expect_refused(submit(c), ReferenceReason::malformed_request);
  rq = straight(3, 0.0, 0.0, 0.0);
  rq->count = kMaxReferencePoints + 1;
  expect_refused(submit(rq), ReferenceReason::too_many_points);
  ASSERT_TRUE(submit(straight(4, 0.0, 0.0, 0.0)));
  // The same sequence again (a replay), and an older one.
  const auto replay = submit(straight(4, 0.0, 0.0, 0.0));
  ASSERT_FALSE(replay);
  EXPECT_EQ(replay.error().reason, ReferenceReason::stale_sequence) << why(replay);
  EXPECT_FALSE(submit(straight(2, 0.0, 0.0, 0.0)));
  EXPECT_EQ(switch_.status(0.0, 0.0).last_sequence, 4u);
}

TEST_F(ReferenceServiceTest, CoreBuilderRefusalsPassThroughWithTheirReasons) {
  auto timed = std::make_unique<ReferenceRequest>();
  timed->sequence = 1;
  timed->count = 3;
  timed->points_timed[0] = {0.0, 0.0, 0.0};
  timed->points_timed[1] = {2.0, 1.0, 0.0};
  timed->points_timed[2] = {2.0, 2.0, 0.0};  // the same time twice
  expect_refused(submit(timed), ReferenceReason::time_not_increasing);
  auto fast = straight(2, 0.0, 0.0, 0.0);
  fast->cruise_mps = 1.5;  // above v_max = 1 m/s of E
  expect_refused(submit(fast), ReferenceReason::cruise_speed_outside_envelope);
  EXPECT_FALSE(channel_->references.pending());
}

TEST_F(ReferenceServiceTest, ReplaceWhileTrackingMustStartAtTheChair) {
  loop(ControllerState::tracking, 1.0, {0.0, 0.0, 0.0});
  expect_refused(submit(straight(1, 0.5, 0.0, 0.0)), ReferenceReason::replace_too_far);
  expect_refused(submit(straight(2, 0.0, 0.0, kPi / 2)), ReferenceReason::replace_heading);
  const auto ok = submit(straight(3, 0.05, 0.0, 0.1));
  ASSERT_TRUE(ok) << why(ok);
  EXPECT_TRUE(channel_->references.pending());
  const ReferenceSwitch::Change change = loop(ControllerState::tracking, 1.01, {0.0, 0.0, 0.0});
  EXPECT_TRUE(change.changed);
  EXPECT_EQ(change.mode, StartMode::replace);
  ASSERT_NE(switch_.active(), nullptr);
  const ReferenceStatus st = switch_.status(0.0, switch_.active()->duration_s());
  EXPECT_TRUE(st.runtime_active);
  EXPECT_EQ(st.active_id, 103u);
  EXPECT_EQ(st.last_sequence, 3u);
  EXPECT_EQ(st.last_refusal, ReferenceReason::replace_heading);  // the newest refusal
  EXPECT_NEAR(switch_.active()->reference(0.0).x_d(0), 0.05, 1e-9);
}

// The status counts the changes of the active reference the loop made, not the publications it
// took: one dropped at the hand-off (superseded) is not a swap.
TEST_F(ReferenceServiceTest, SwapsCountTheReferencesThatTookOverNotTheDroppedOnes) {
  EXPECT_EQ(switch_.status(0.0, 20.0).swaps, 0u);
  ASSERT_TRUE(submit(straight(1, 5.0, 5.0, 1.0)));  // checked in IDLE, taken while TRACKING
  EXPECT_FALSE(loop(ControllerState::tracking, 0.0, {0.0, 0.0, 0.0}).changed);
  EXPECT_EQ(switch_.status(0.0, 20.0).swaps, 0u);
  ASSERT_TRUE(submit(straight(2, 0.0, 0.0, 0.0)));
  EXPECT_TRUE(loop(ControllerState::tracking, 0.01, {0.0, 0.0, 0.0}).changed);
  EXPECT_EQ(switch_.status(0.0, 20.0).swaps, 1u);
  loop(ControllerState::tracking, 0.02, {0.01, 0.0, 0.0});
  ASSERT_TRUE(submit(straight(3, 0.01, 0.0, 0.0)));
  EXPECT_TRUE(loop(ControllerState::tracking, 0.03, {0.01, 0.0, 0.0}).changed);
  EXPECT_EQ(switch_.status(0.0, 20.0).swaps, 2u);
}

TEST_F(ReferenceServiceTest, ReplaceInIdleMayStartAnywhereButAppliesOnlyWhileIdle) {
  const auto far = submit(straight(1, 5.0, 5.0, 1.0));
  ASSERT_TRUE(far) << why(far);
  // Enabled before the loop took it: the distance rule was not checked, so it is dropped.
  EXPECT_FALSE(loop(ControllerState::tracking, 0.0, {0.0, 0.0, 0.0}).changed);
  EXPECT_EQ(switch_.active(), nullptr);
  const ReferenceStatus st = switch_.status(0.0, 20.0);
  EXPECT_EQ(st.last_refusal, ReferenceReason::superseded);
  EXPECT_EQ(st.last_refusal_sequence, 1u);
  // Still IDLE when the loop takes it: it becomes the reference of the next enable.
  loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0});
  ASSERT_TRUE(submit(straight(2, 5.0, 5.0, 1.0)));
  EXPECT_TRUE(loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0}).changed);
  EXPECT_NE(switch_.active(), nullptr);
}

class CertifiedReferenceServiceTest : public ReferenceServiceTest {
 protected:
  static FirmwareConfig certified() {
    FirmwareConfig config = runtime_config();
    config.envelope.mode = EnvelopeMode::certified;
    config.envelope.alpha_max = 0.01;
    return config;
  }
  CertifiedReferenceServiceTest() : ReferenceServiceTest(certified()) {}
};

TEST_F(CertifiedReferenceServiceTest, ReplaceOutsideTheCertifiedRegionIsRefused) {
  loop(ControllerState::tracking, 1.0, {0.0, 0.0, 0.0});
  // 0.1 m to the side: within replace_distance_m, but V(e) = 1.5·0.01 + ... > alpha_max.
  expect_refused(submit(straight(1, 0.0, 0.1, 0.0)), ReferenceReason::replace_outside_region);
  EXPECT_TRUE(submit(straight(2, 0.0, 0.01, 0.0)));
}

TEST_F(ReferenceServiceTest, AppendNeedsTrackingAndMustJoinTheCurrentEnd) {
  expect_refused(submit(straight(0, 0.0, 0.0, 0.0, 8, StartMode::append)),
                 ReferenceReason::not_tracking);
  track_a_runtime_reference();
  const double end_s = switch_.active()->duration_s();
  const Reference<3, 2> end = switch_.active()->reference(end_s);
  const double h = end.x_d(2);
  expect_refused(submit(straight(2, end.x_d(0) + 0.1, end.x_d(1), h, 6, StartMode::append)),
                 ReferenceReason::join_position);
  expect_refused(submit(straight(3, end.x_d(0), end.x_d(1), h + 0.3, 6, StartMode::append)),
                 ReferenceReason::join_heading);
  const auto ok = submit(straight(4, end.x_d(0), end.x_d(1), h, 6, StartMode::append));
  ASSERT_TRUE(ok) << why(ok);
  EXPECT_FALSE(loop(ControllerState::tracking, 2.0, {1.0, 0.0, 0.0}).changed);  // staged
  EXPECT_TRUE(switch_.status(2.0, end_s).staged);
  expect_refused(submit(straight(5, end.x_d(0), end.x_d(1), h, 6, StartMode::append)),
                 ReferenceReason::busy);
  EXPECT_FALSE(loop(ControllerState::tracking, end_s - 0.01, {7.0, 0.0, 0.0}).changed);
  const ReferenceSwitch::Change change = loop(ControllerState::tracking, end_s + 0.004, {7, 0, 0});
  ASSERT_TRUE(change.changed);
  EXPECT_EQ(change.mode, StartMode::append);
  EXPECT_DOUBLE_EQ(change.start_at_s, end_s);  // time continues from the join
  EXPECT_EQ(switch_.status(0.0, 1.0).active_id, 104u);
}

TEST_F(ReferenceServiceTest, AppendTooCloseToTheEndIsRefused) {
  track_a_runtime_reference();
  const double end_s = switch_.active()->duration_s();
  const Reference<3, 2> end = switch_.active()->reference(end_s);
  loop(ControllerState::tracking, end_s - 0.05, {7.0, 0.0, 0.0});
  expect_refused(submit(straight(2, end.x_d(0), end.x_d(1), end.x_d(2), 6, StartMode::append)),
                 ReferenceReason::time_outside_reference);
}

TEST_F(ReferenceServiceTest, CancelNeedsARunTimeReferenceWhileTracking) {
  expect_refused(submit(cancel(1)), ReferenceReason::not_tracking);
  loop(ControllerState::tracking, 1.0, {0.0, -2.0, 0.0});
  expect_refused(submit(cancel(2)), ReferenceReason::not_runtime_reference);
}

TEST_F(ReferenceServiceTest, CancelDeceleratesAlongTheCurrentPathFromTheLead) {
  track_a_runtime_reference();
  const RuntimeTrajectory& current = *switch_.active();
  const double full_s = current.duration_s();
  loop(ControllerState::tracking, 5.0, {2.0, 0.0, 0.0});
  const auto ok = submit(cancel(2));
  ASSERT_TRUE(ok) << why(ok);
  EXPECT_FALSE(loop(ControllerState::tracking, 5.05, {2.0, 0.0, 0.0}).changed);
  const ReferenceSwitch::Change change = loop(ControllerState::tracking, 5.1, {2.0, 0.0, 0.0});
  ASSERT_TRUE(change.changed);
  EXPECT_EQ(change.mode, StartMode::cancel);
  EXPECT_NEAR(change.start_at_s, 5.1, 1e-12);  // [envelope] handover_lead_ms = 100
  const RuntimeTrajectory& stop = *switch_.active();
  EXPECT_LT(stop.duration_s(), full_s - 5.1);
  EXPECT_NEAR(stop.reference(stop.duration_s()).u_r(0), 0.1, 1e-6);  // v_min, then the stop
}

TEST_F(ReferenceServiceTest, BusyUntilTheLoopHasTakenThePreviousOne) {
  ASSERT_TRUE(submit(straight(1, 0.0, 0.0, 0.0)));
  expect_refused(submit(straight(2, 0.0, 0.0, 0.0)), ReferenceReason::busy);
  loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0});
  EXPECT_TRUE(submit(straight(3, 0.0, 0.0, 0.0)));
}

TEST_F(ReferenceServiceTest, AServiceRestartedOnARunningLoopIsNotBusyForever) {
  ASSERT_TRUE(submit(straight(1, 0.0, 0.0, 0.0)));
  loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0});
  service_.reset();  // the transport goes away; a new one starts on the same channel
  service_ =
      std::make_unique<ReferenceService>(*ReferenceService::create(runtime_config(), *channel_));
  const auto a = submit(straight(1, 0.0, 0.0, 0.0));
  EXPECT_TRUE(a) << why(a);
}

TEST_F(ReferenceServiceTest, TheLoopDropsWhatWasCheckedAgainstAnotherReference) {
  track_a_runtime_reference();
  // A publication checked against an older generation (the checks no longer hold).
  ReferenceSlot& slot = channel_->references.back();
  slot.trajectory = *switch_.active();
  slot.ticket.sequence = 9;
  slot.ticket.base_generation = switch_.generation() - 1;
  channel_->references.publish();
  EXPECT_FALSE(loop(ControllerState::tracking, 2.0, {1.0, 0.0, 0.0}).changed);
  const ReferenceStatus st = switch_.status(2.0, 10.0);
  EXPECT_EQ(st.last_refusal, ReferenceReason::superseded);
  EXPECT_EQ(st.last_refusal_sequence, 9u);
  EXPECT_EQ(st.active_id, 101u);
}

TEST_F(ReferenceServiceTest, AWaitingAppendIsDroppedWhenTheRunEnds) {
  track_a_runtime_reference();
  const double end_s = switch_.active()->duration_s();
  const Reference<3, 2> end = switch_.active()->reference(end_s);
  ASSERT_TRUE(submit(straight(2, end.x_d(0), end.x_d(1), end.x_d(2), 6, StartMode::append)));
  EXPECT_FALSE(loop(ControllerState::fault, 2.0, {1.0, 0.0, 0.0}).changed);  // an e-stop, say
  const ReferenceStatus st = switch_.status(0.0, end_s);
  EXPECT_FALSE(st.staged);
  EXPECT_EQ(st.last_refusal, ReferenceReason::superseded);
  EXPECT_EQ(st.last_refusal_sequence, 2u);
  EXPECT_EQ(st.active_id, 101u);
}

TEST_F(ReferenceServiceTest, ACancelReplacesAWaitingAppend) {
  track_a_runtime_reference();
  const double end_s = switch_.active()->duration_s();
  const Reference<3, 2> end = switch_.active()->reference(end_s);
  ASSERT_TRUE(submit(straight(2, end.x_d(0), end.x_d(1), end.x_d(2), 6, StartMode::append)));
  loop(ControllerState::tracking, 2.0, {1.0, 0.0, 0.0});
  const auto ok = submit(cancel(3));
  ASSERT_TRUE(ok) << why(ok);
  loop(ControllerState::tracking, 2.01, {1.0, 0.0, 0.0});
  EXPECT_EQ(switch_.status(0.0, 0.0).last_refusal, ReferenceReason::superseded);
  EXPECT_EQ(switch_.status(0.0, 0.0).last_refusal_sequence, 2u);
  const ReferenceSwitch::Change change = loop(ControllerState::tracking, 2.2, {1.0, 0.0, 0.0});
  ASSERT_TRUE(change.changed);
  EXPECT_EQ(change.mode, StartMode::cancel);
}

// A planner streams legs at one cruise speed: each leg ends at it (end_mps = cruise) and the next
// starts from the current end speed, which the time law and the curved geometry give back only
// to rounding. The next leg at the same cruise is accepted, not refused as starting above it.
TEST_F(ReferenceServiceTest, LegsStreamedAtOneCruiseSpeedJoin) {
  loop(ControllerState::tracking, 1.0, {0.0, 0.0, 0.0});
  auto leg = std::make_unique<ReferenceRequest>();
  leg->kind = RequestKind::path;
  leg->sequence = 1;
  leg->trajectory_id = 1;
  leg->cruise_mps = 0.6;
  leg->end_mps = 0.6;
  const std::array<PathPoint, 8> turn{{{0.0, 0.0},
                                       {0.5, 0.0},
                                       {1.0, 0.0},
                                       {1.5, 0.1},
                                       {1.9, 0.5},
                                       {2.0, 1.0},
                                       {2.0, 1.5},
                                       {2.0, 2.0}}};
  leg->count = turn.size();
  std::copy(turn.begin(), turn.end(), leg->points_path.begin());
  ASSERT_TRUE(submit(leg)) << why(submit(leg));
  ASSERT_TRUE(loop(ControllerState::tracking, 1.01, {0.0, 0.0, 0.0}).changed);
  loop(ControllerState::tracking, 2.0, {1.0, 0.0, 0.0});
  // The next leg: straight on from (2, 2) up, at the same cruise.
  auto next = straight(2, 2.0, 2.0, kPi / 2.0, 4, StartMode::append);
  next->cruise_mps = 0.6;
  next->end_mps = 0.6;
  const auto a = submit(next);
  EXPECT_TRUE(a) << why(a);
}

// A replay is not an answer: refused to its sender and counted with its sequence in the status,
// while the status keeps the last real answer's sequence and the last real refusal (a replay of
// the active reference's number must not read as "request N refused").
TEST_F(ReferenceServiceTest, AReplayIsCountedWithoutOverwritingTheLastAnswer) {
  auto fast = straight(1, 0.0, 0.0, 0.0);
  fast->cruise_mps = 1.5;  // above v_max of E
  expect_refused(submit(fast), ReferenceReason::cruise_speed_outside_envelope);
  ASSERT_TRUE(submit(straight(2, 0.0, 0.0, 0.0)));
  loop(ControllerState::idle, 0.0, {0.0, 0.0, 0.0});
  const auto replay = submit(straight(2, 0.0, 0.0, 0.0));
  ASSERT_FALSE(replay);
  EXPECT_EQ(replay.error().reason, ReferenceReason::stale_sequence) << why(replay);
  const auto older = submit(straight(1, 0.0, 0.0, 0.0));
  ASSERT_FALSE(older);
  EXPECT_EQ(older.error().reason, ReferenceReason::stale_sequence) << why(older);
  const ReferenceStatus st = switch_.status(0.0, 0.0);
  EXPECT_EQ(st.stale_requests, 2u);
  EXPECT_EQ(st.last_stale_sequence, 1u);
  EXPECT_EQ(st.last_sequence, 2u);  // the accepted one
  EXPECT_EQ(st.last_refusal, ReferenceReason::cruise_speed_outside_envelope);
  EXPECT_EQ(st.last_refusal_sequence, 1u);
  EXPECT_EQ(st.active_id, 102u);
  // A new number is an answer again.
  ASSERT_TRUE(submit(straight(3, 0.0, 0.0, 0.0)));
  EXPECT_EQ(switch_.status(0.0, 0.0).last_sequence, 3u);
  EXPECT_EQ(switch_.status(0.0, 0.0).stale_requests, 2u);
}

}  // namespace
}  // namespace tclf::firmware
