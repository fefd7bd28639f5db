// The loop with run-time references (firmware/reference): a replace accepted while TRACKING
// takes over at the next cycle and the chair follows it to its end; an append takes over only at
// the join, with no stop and no jump of x_d; a cancel slows the chair down along the path so it
// stops short of the end. The requests go through ReferenceService on the loop's channel.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <thread>

#include "loop_harness.hpp"
#include "reference_requests.hpp"
#include "tclf/firmware/reference/reference_service.hpp"

namespace tclf::firmware {
namespace {

using testing::LoopHarness;

std::string why(const ReferenceAnswer& a) {
  return a ? std::string("accepted")
           : std::string(to_string(a.error().reason)) + ": " + std::string(a.error().message());
}

// The chair's position along and across the line from p0 along heading h.
struct LineCoordinates {
  double along_m;
  double across_m;
};
LineCoordinates on_line(const CycleReport& r, double x0, double y0, double h) {
  const double dx = r.pose[0] - x0;
  const double dy = r.pose[1] - y0;
  return {dx * std::cos(h) + dy * std::sin(h), -dx * std::sin(h) + dy * std::cos(h)};
}

class LoopReferenceTest : public ::testing::Test {
 protected:
  LoopReferenceTest()
      : h_(testing::runtime_config()),
        service_(*ReferenceService::create(h_.config(), h_.loop().reference_channel())) {}

  // Two seconds on the configured circle, then a straight path of n points from the chair.
  void replace_while_tracking(int n) {
    ASSERT_TRUE(h_.start_tracking());
    for (int i = 0; i < 200; ++i) h_.tick();
    const CycleReport& r = h_.loop().last_report();
    x0_ = r.pose[0];
    y0_ = r.pose[1];
    h0_ = r.pose[2];
    const auto a = service_.submit(*testing::straight_path(1, 7, x0_, y0_, h0_, n));
    ASSERT_TRUE(a) << why(a);
    const CycleReport first = h_.tick();
    ASSERT_TRUE(first.reference.runtime_active);
    EXPECT_EQ(first.reference.active_id, 7u);
    EXPECT_EQ(first.reference.last_sequence, 1u);
    EXPECT_EQ(first.t_s, 0.0);  // time runs from the swap
    EXPECT_EQ(first.state, ControllerState::tracking);
  }

  LoopHarness h_;
  ReferenceService service_;
  double x0_ = 0.0;
  double y0_ = 0.0;
  double h0_ = 0.0;
};

TEST_F(LoopReferenceTest, AReplaceWhileTrackingIsFollowedToItsEnd) {
  replace_while_tracking(12);  // 11 m
  double max_across_m = 0.0;
  double last_t_s = 0.0;
  CycleReport r;
  for (int i = 0; i < 6000; ++i) {
    r = h_.tick();
    if (r.state != ControllerState::tracking) break;
    max_across_m = std::max(max_across_m, std::abs(on_line(r, x0_, y0_, h0_).across_m));
    EXPECT_GE(r.t_s, last_t_s);
    last_t_s = r.t_s;
  }
  EXPECT_EQ(r.state, ControllerState::stopping);  // the reference ended: a controlled stop
  EXPECT_EQ(r.reasons & fault_bit::trajectory_end, fault_bit::trajectory_end);
  EXPECT_LT(max_across_m, 0.05) << "the chair left the new line";
  EXPECT_NEAR(on_line(r, x0_, y0_, h0_).along_m, 11.0, 0.1);
  EXPECT_LE(h_.drive().max_g, 0.0);
}

TEST_F(LoopReferenceTest, AnAppendTakesOverAtTheJoinWithoutAStopOrAJump) {
  replace_while_tracking(6);  // 5 m
  const double xe = x0_ + 5.0 * std::cos(h0_);
  const double ye = y0_ + 5.0 * std::sin(h0_);
  const auto a = service_.submit(*testing::straight_path(2, 8, xe, ye, h0_, 6, StartMode::append));
  ASSERT_TRUE(a) << why(a);
  CycleReport r = h_.tick();
  EXPECT_TRUE(r.reference.staged);
  EXPECT_EQ(r.reference.active_id, 7u);  // still the first until the join
  double last_xd = r.pose[0] - r.error[0];
  double last_yd = r.pose[1] - r.error[1];
  double max_step_m = 0.0;
  bool joined = false;
  for (int i = 0; i < 6000; ++i) {
    r = h_.tick();
    if (r.state != ControllerState::tracking) break;
    const double xd = r.pose[0] - r.error[0];
    const double yd = r.pose[1] - r.error[1];
    max_step_m = std::max(max_step_m, std::hypot(xd - last_xd, yd - last_yd));
    last_xd = xd;
    last_yd = yd;
    if (!joined && r.reference.active_id == 8u) {
      joined = true;
      EXPECT_LT(r.t_s, 0.011);  // the second's clock starts at the join
      EXPECT_NEAR(on_line(r, x0_, y0_, h0_).along_m, 5.0, 0.05);
    }
  }
  EXPECT_TRUE(joined);
  // x_d moves at most v_max of E (1 m/s) times the period: no jump at the join.
  EXPECT_LT(max_step_m, 0.0101);
  EXPECT_EQ(r.state, ControllerState::stopping);
  EXPECT_NEAR(on_line(r, x0_, y0_, h0_).along_m, 10.0, 0.1);
}

// A slower path replacing a faster one while moving starts at the running speed and slows to
// its own cruise along the path, instead of being refused for a start above its cruise.
TEST_F(LoopReferenceTest, ASlowerReplaceWhileMovingSlowsDownAlongItsPath) {
  replace_while_tracking(12);
  for (int i = 0; i < 600; ++i) h_.tick();  // cruising at 0.5 m/s
  CycleReport r = h_.loop().last_report();
  auto slower = testing::straight_path(2, 9, r.pose[0], r.pose[1], r.pose[2], 5);
  slower->cruise_mps = 0.3;
  const auto a = service_.submit(*slower);
  ASSERT_TRUE(a) << why(a);
  r = h_.tick();
  EXPECT_EQ(r.reference.active_id, 9u);
  EXPECT_EQ(r.state, ControllerState::tracking);
  double max_error_m = 0.0;
  for (int i = 0; i < 400; ++i) {  // 4 s: the slow-down (0.5 → 0.3 m/s) and 0.3 m/s after it
    r = h_.tick();
    ASSERT_EQ(r.state, ControllerState::tracking);
    max_error_m = std::max(max_error_m, std::hypot(r.error[0], r.error[1]));
  }
  EXPECT_NEAR(r.command[0], 0.3, 0.02);  // the speed sent, at the new cruise
  EXPECT_LT(max_error_m, 0.05);
}

TEST_F(LoopReferenceTest, ACancelStopsTheChairShortOfThePathEnd) {
  replace_while_tracking(12);
  for (int i = 0; i < 600; ++i) h_.tick();  // cruising at 0.5 m/s
  const double along_at_cancel = on_line(h_.loop().last_report(), x0_, y0_, h0_).along_m;
  const auto a = service_.submit(*testing::cancel_request(2));
  ASSERT_TRUE(a) << why(a);
  CycleReport r;
  for (int i = 0; i < 3000; ++i) {
    r = h_.tick();
    if (r.state == ControllerState::idle) break;
  }
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_EQ(r.reference.active_id, 7u);  // the cancelled reference keeps its id
  const double along_m = on_line(r, x0_, y0_, h0_).along_m;
  // From 0.5 m/s to v_min at E's deceleration (0.5 m/s²): 0.24 m, plus the lead (0.1 s), the
  // acceleration blend (smoothing_m) and the tracking lag: well short of the 11 m end.
  EXPECT_GT(along_m, along_at_cancel + 0.25);
  EXPECT_LT(along_m, along_at_cancel + 1.0);
}

TEST_F(LoopReferenceTest, AReplaceInIdleIsTheReferenceOfTheNextEnable) {
  for (int i = 0; i < 20; ++i) h_.tick();
  const auto& p = h_.config().trajectory.initial_pose;  // where the odometry starts at enable
  const auto a = service_.submit(*testing::straight_path(1, 5, p[0], p[1], p[2], 6));
  ASSERT_TRUE(a) << why(a);
  CycleReport r = h_.tick();
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_TRUE(r.reference.runtime_active);
  EXPECT_EQ(r.reference.active_id, 5u);
  EXPECT_EQ(r.t_s, 0.0);
  ASSERT_TRUE(h_.start_tracking());
  r = h_.loop().last_report();
  EXPECT_EQ(r.reference.active_id, 5u);
  EXPECT_LT(r.t_s, 0.011);  // time runs from the enable
  double max_across_m = 0.0;
  for (int i = 0; i < 6000 && r.state != ControllerState::idle; ++i) {
    r = h_.tick();
    max_across_m = std::max(max_across_m, std::abs(on_line(r, p[0], p[1], p[2]).across_m));
  }
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_LT(max_across_m, 0.02);
  EXPECT_NEAR(on_line(r, p[0], p[1], p[2]).along_m, 5.0, 0.1);
}

// A second leg planned from where the first left the chair: the enable keeps the odometry (the
// map frame of a run-time reference), so the chair starts on the new path, not back at
// [trajectory] initial_pose with the path 5 m away.
TEST_F(LoopReferenceTest, AnEnableOnARuntimeReferenceStartsWhereTheChairIs) {
  for (int i = 0; i < 20; ++i) h_.tick();
  const auto& p = h_.config().trajectory.initial_pose;
  ASSERT_TRUE(service_.submit(*testing::straight_path(1, 5, p[0], p[1], p[2], 6)));
  h_.tick();
  ASSERT_TRUE(h_.start_tracking());
  CycleReport r = h_.loop().last_report();
  for (int i = 0; i < 6000 && r.state != ControllerState::idle; ++i) r = h_.tick();
  ASSERT_EQ(r.state, ControllerState::idle);
  const CycleReport end = r;
  ASSERT_GT(on_line(end, p[0], p[1], p[2]).along_m, 4.5);

  const auto a =
      service_.submit(*testing::straight_path(2, 6, end.pose[0], end.pose[1], end.pose[2], 4));
  ASSERT_TRUE(a) << why(a);
  h_.tick();
  ASSERT_TRUE(h_.start_tracking());
  r = h_.tick();  // the first cycle after the one that entered TRACKING
  EXPECT_EQ(r.reference.active_id, 6u);
  EXPECT_NEAR(r.pose[0], end.pose[0], 5e-3);
  EXPECT_NEAR(r.pose[1], end.pose[1], 5e-3);
  EXPECT_NEAR(r.pose[2], end.pose[2], 5e-3);
  double max_error_m = 0.0;
  for (int i = 0; i < 6000 && r.state != ControllerState::idle; ++i) {
    r = h_.tick();
    max_error_m = std::max(max_error_m, std::hypot(r.error[0], r.error[1]));
  }
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_LT(max_error_m, 0.05);
  EXPECT_NEAR(on_line(r, end.pose[0], end.pose[1], end.pose[2]).along_m, 3.0, 0.1);
}

// On a run-time reference W is the envelope's, {V <= alpha_max(E)}: [safety] alpha_max certifies
// the configured trajectory only. Here it is set so large that only alpha_max(E) can report.
TEST(LoopReferenceRegion, OnARuntimeReferenceTheEnvelopesLevelDecidesOutsideW) {
  FirmwareConfig config = testing::runtime_config();
  config.envelope.mode = EnvelopeMode::certified;
  config.envelope.alpha_max = 0.05;
  config.safety.alpha_max = 1e3;
  config.safety.max_error_norm = 100.0;
  LoopHarness h(config);
  auto service = ReferenceService::create(h.config(), h.loop().reference_channel());
  ASSERT_TRUE(service) << service.error().message();
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 300; ++i) h.tick();
  CycleReport r = h.loop().last_report();
  ASSERT_EQ(r.status & status_bit::outside_certified_region, 0u);
  const auto a = service->submit(*testing::straight_path(1, 7, r.pose[0], r.pose[1], r.pose[2], 8));
  ASSERT_TRUE(a) << why(a);
  r = h.tick();
  ASSERT_TRUE(r.reference.runtime_active);
  EXPECT_EQ(r.status & status_bit::outside_certified_region, 0u) << "V " << r.lyapunov_v;
  // Something turns the chair behind the controller's back: V grows past alpha_max(E).
  h.drive().extra_yaw_radps = 0.8;
  bool outside = false;
  for (int i = 0; i < 150 && !outside; ++i) {
    r = h.tick();
    outside = r.lyapunov_v > config.envelope.alpha_max;
  }
  ASSERT_TRUE(outside) << "V " << r.lyapunov_v;
  EXPECT_NE(r.status & status_bit::outside_certified_region, 0u) << "V " << r.lyapunov_v;
}

TEST_F(LoopReferenceTest, AReplaceFarFromTheChairIsRefusedAndTheLoopKeepsItsReference) {
  ASSERT_TRUE(h_.start_tracking());
  for (int i = 0; i < 100; ++i) h_.tick();
  const CycleReport& r = h_.loop().last_report();
  const auto a = service_.submit(*testing::straight_path(1, 9, r.pose[0] + 1.0, r.pose[1], 0.0, 6));
  ASSERT_FALSE(a);
  EXPECT_EQ(a.error().reason, ReferenceReason::replace_too_far) << why(a);
  const CycleReport next = h_.tick();
  EXPECT_FALSE(next.reference.runtime_active);
  EXPECT_EQ(next.reference.last_refusal, ReferenceReason::replace_too_far);
  EXPECT_EQ(next.reference.last_refusal_sequence, 1u);
  EXPECT_EQ(next.state, ControllerState::tracking);
}

// The service on its own thread, as the transport will run it, submitting as fast as it can
// while the loop cycles: every cycle's reference is the start of one accepted request (line k
// starts at (0, k)), never a mix, and the ids only increase.
TEST_F(LoopReferenceTest, AServiceOnAnotherThreadHandsOverWhileTheLoopCycles) {
  std::atomic<bool> stop{false};
  std::atomic<std::uint32_t> accepted{0};
  std::thread transport([&] {
    auto rq = testing::straight_path(0, 0, 0.0, 0.0, 0.0, 16);
    for (std::uint32_t k = 1; !stop.load(); ++k) {
      rq->sequence = k;
      rq->trajectory_id = k;
      for (std::size_t i = 0; i < rq->count; ++i) {
        rq->points_path[i] = {static_cast<double>(i), static_cast<double>(k)};
      }
      if (service_.submit(*rq)) accepted.fetch_add(1);
    }
  });
  std::uint32_t last_id = 0;
  int mixed = 0;
  // Until 20 requests went through (each takes the service milliseconds, a cycle microseconds).
  for (int i = 0; i < 2'000'000 && accepted.load() < 20; ++i) {
    const CycleReport r = h_.tick();  // IDLE: x_d = p_d(0) of the active reference
    if (!r.reference.runtime_active) continue;
    const double xd = r.pose[0] - r.error[0];
    const double yd = r.pose[1] - r.error[1];
    mixed += std::abs(xd) > 1e-9 || std::abs(yd - r.reference.active_id) > 1e-9 ? 1 : 0;
    EXPECT_GE(r.reference.active_id, last_id);
    last_id = r.reference.active_id;
  }
  stop.store(true);
  transport.join();
  EXPECT_EQ(mixed, 0) << "a cycle's reference was not the start of the request it reports";
  EXPECT_GE(accepted.load(), 20u);
  EXPECT_GT(last_id, 10u);
}

}  // namespace
}  // namespace tclf::firmware
