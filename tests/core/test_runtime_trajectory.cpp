// Run-time references (runtime_trajectory.hpp): the time law of an untimed path (curvature and
// yaw-rate limit, acceleration limits both ways, cruise on a straight, monotone time, continuous
// acceleration, Assumption 2 with margin), every refusal reason on a minimal bad input, the
// continuity check at a join, and the cancel deceleration.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <numbers>
#include <random>
#include <string>
#include <string_view>
#include <type_traits>
#include <vector>

#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/intersection.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"
#include "tclf/core/trajectories/all.hpp"

namespace tclf {
namespace {

constexpr double kPi = std::numbers::pi;

// The wheelchair's E (docs/research/envelope-certificate.md) and U (firmware/deploy).
constexpr ReferenceEnvelope kE{0.1, 1.0, 0.8, 0.5, 0.5};

auto wheelchair_u() {
  return Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>>::make(
             20.0, AsymmetricSpeedConstraint<3>::make(1.667, 0.556, 1.5).value(),
             WheelSpeedConstraint<3>::make({0.496, 0.1325, 12.6}, 16.0).value())
      .value();
}

std::unique_ptr<RuntimeTrajectory> fresh() { return std::make_unique<RuntimeTrajectory>(); }

std::string why(const std::expected<void, ReferenceRefusal>& r) {
  return r ? std::string("accepted")
           : std::string(to_string(r.error().reason)) + ": " + std::string(r.error().message());
}

// A straight run, a quarter circle of radius 2 m, another straight run.
std::vector<PathPoint> l_path() {
  std::vector<PathPoint> p;
  for (int i = 0; i <= 10; ++i) p.push_back({static_cast<double>(i), 0.0});
  for (int i = 1; i <= 10; ++i) {
    const double a = 0.5 * kPi * i / 10.0;
    p.push_back({10.0 + 2.0 * std::sin(a), 2.0 - 2.0 * std::cos(a)});
  }
  for (int i = 1; i <= 5; ++i) p.push_back({12.0, 2.0 + i});
  return p;
}

// A random walk with bounded turns, 1 to 3 m steps.
std::vector<PathPoint> random_path(std::mt19937_64& rng, int points) {
  std::uniform_real_distribution<double> step(1.0, 3.0);
  std::uniform_real_distribution<double> turn(-0.9, 0.9);
  std::vector<PathPoint> p{{0.0, 0.0}};
  double heading = 0.0;
  for (int i = 1; i < points; ++i) {
    heading += turn(rng);
    const double d = step(rng);
    p.push_back({p.back().x_m + d * std::cos(heading), p.back().y_m + d * std::sin(heading)});
  }
  return p;
}

struct Extremes {
  double v_min = 1e9, v_max = -1e9, w_max = 0.0, a_min = 1e9, a_max = -1e9;
  double largest_a_step = 0.0;  // largest change of u̇1r over 1 ms
};

Extremes extremes_of(const RuntimeTrajectory& traj, double dt = 1e-3) {
  Extremes x;
  double previous_a = traj.reference(0.0).u_r_dot(0);
  for (double t = 0.0; t <= traj.duration_s(); t += dt) {
    const Reference<3, 2> r = traj.reference(t);
    x.v_min = std::min(x.v_min, r.u_r(0));
    x.v_max = std::max(x.v_max, r.u_r(0));
    x.w_max = std::max(x.w_max, std::abs(r.u_r(1)));
    x.a_min = std::min(x.a_min, r.u_r_dot(0));
    x.a_max = std::max(x.a_max, r.u_r_dot(0));
    x.largest_a_step = std::max(x.largest_a_step, std::abs(r.u_r_dot(0) - previous_a));
    previous_a = r.u_r_dot(0);
  }
  return x;
}

// --- The time law of an untimed path ---------------------------------------------------------

TEST(PathTimeLaw, StraightPathReachesCruiseAndStartsAndEndsAtVminAtRestAcceleration) {
  auto traj = fresh();
  const std::vector<PathPoint> line{{0.0, 0.0}, {4.0, 0.0}, {10.0, 0.0}};
  PathOptions opt;
  opt.cruise_mps = 0.8;
  ASSERT_TRUE(build_path(line, kE, opt, *traj)) << why(build_path(line, kE, opt, *traj));
  const Extremes x = extremes_of(*traj);
  EXPECT_NEAR(x.v_max, 0.8, 1e-6);
  const Reference<3, 2> start = traj->reference(0.0);
  const Reference<3, 2> end = traj->reference(traj->duration_s());
  EXPECT_NEAR(start.u_r(0), kE.v_min_mps, 1e-9);
  EXPECT_NEAR(end.u_r(0), kE.v_min_mps, 1e-9);
  EXPECT_NEAR(start.u_r_dot(0), 0.0, 1e-9);
  EXPECT_NEAR(end.u_r_dot(0), 0.0, 1e-9);
  EXPECT_NEAR(end.x_d(0), 10.0, 1e-6);
  // It accelerates at the (planned) limit in between: 0.95 · 0.5 m/s².
  EXPECT_NEAR(x.a_max, 0.95 * kE.accel_max_mps2, 1e-3);
  EXPECT_NEAR(x.a_min, -0.95 * kE.decel_max_mps2, 1e-3);
}

TEST(PathTimeLaw, NeverExceedsTheYawRateOrTheAccelerationLimitsAndTimeIsMonotone) {
  std::mt19937_64 rng(7);
  int built = 0;
  for (int run = 0; run < 20; ++run) {
    const std::vector<PathPoint> path = random_path(rng, 12);
    auto traj = fresh();
    PathOptions opt;
    opt.cruise_mps = 0.3 + 0.7 * (run % 5) / 4.0;
    const auto r = build_path(path, kE, opt, *traj);
    if (!r) {
      // A random walk may turn tighter than v_min / yaw_rate_max allows: that is a refusal.
      EXPECT_EQ(r.error().reason, ReferenceReason::curvature_outside_envelope) << why(r);
      continue;
    }
    ++built;
    const Extremes x = extremes_of(*traj);
    EXPECT_LE(x.w_max, kE.yaw_rate_max_radps) << "run " << run;
    EXPECT_LE(x.a_max, kE.accel_max_mps2) << "run " << run;
    EXPECT_GE(x.a_min, -kE.decel_max_mps2) << "run " << run;
    EXPECT_LE(x.v_max, opt.cruise_mps * (1.0 + 1e-6)) << "run " << run;
    EXPECT_GE(x.v_min, kE.v_min_mps * (1.0 - 1e-6)) << "run " << run;
    // Monotone time: the reference moves forward along the path at every step (u1r > 0, and
    // the position advances by about u1r dt).
    Vec<2> previous = traj->reference(0.0).x_d.head<2>();
    for (double t = 0.01; t <= traj->duration_s(); t += 0.01) {
      const Reference<3, 2> ref = traj->reference(t);
      const Vec<2> step = ref.x_d.head<2>() - previous;
      ASSERT_GT(step.dot(Vec<2>(std::cos(ref.x_d(2)), std::sin(ref.x_d(2)))), 0.0) << t;
      previous = ref.x_d.head<2>();
    }
    // Ends where the points end.
    EXPECT_LT((traj->reference(traj->duration_s()).x_d.head<2>() -
               Vec<2>(path.back().x_m, path.back().y_m))
                  .norm(),
              1e-6);
  }
  EXPECT_GE(built, 10);
}

// A replace or append that starts at a faster reference's speed, above its own cruise: the
// law slows to the cruise at the planned deceleration, and stays within E throughout.
TEST(PathTimeLaw, AStartAboveTheCruiseSlowsToItWithinTheDecelerationLimit) {
  auto traj = fresh();
  const std::vector<PathPoint> line{{0.0, 0.0}, {4.0, 0.0}, {10.0, 0.0}};
  PathOptions opt;
  opt.cruise_mps = 0.5;
  opt.start_mps = 0.9;
  ASSERT_TRUE(build_path(line, kE, opt, *traj)) << why(build_path(line, kE, opt, *traj));
  const Extremes x = extremes_of(*traj);
  EXPECT_NEAR(traj->reference(0.0).u_r(0), 0.9, 1e-9);
  EXPECT_NEAR(traj->reference(0.0).u_r_dot(0), 0.0, 1e-9);
  EXPECT_NEAR(x.v_max, 0.9, 1e-6);
  EXPECT_GE(x.a_min, -kE.decel_max_mps2);
  EXPECT_LE(x.a_max, kE.accel_max_mps2);
  // At the cruise once the slow-down is done: (0.9² − 0.5²) / (2 · 0.95 · 0.5) ≈ 0.59 m, plus
  // the blend, well before half way.
  double t = 0.0;
  while (traj->reference(t).x_d(0) < 5.0) t += 0.01;
  EXPECT_NEAR(traj->reference(t).u_r(0), 0.5, 1e-6);
  EXPECT_NEAR(traj->reference(traj->duration_s()).u_r(0), kE.v_min_mps, 1e-9);
  // Above v_max it is still refused.
  opt.start_mps = 1.2;
  const auto r = build_path(line, kE, opt, *fresh());
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::cruise_speed_outside_envelope) << why(r);
}

TEST(PathTimeLaw, TheCurvatureLimitsTheSpeedInATightTurn) {
  // A half circle of radius 0.4 m: v ≤ ω_plan · r = 0.76 · 0.4 = 0.304 m/s there, while the
  // cruise (0.9) is reached on the straights.
  std::vector<PathPoint> p;
  for (int i = 0; i <= 6; ++i) p.push_back({static_cast<double>(i), 0.0});
  for (int i = 1; i < 12; ++i) {
    const double a = kPi * i / 12.0;
    p.push_back({6.0 + 0.4 * std::sin(a), 0.4 - 0.4 * std::cos(a)});
  }
  for (int i = 0; i <= 6; ++i) p.push_back({6.0 - i, 0.8});
  auto traj = fresh();
  PathOptions opt;
  opt.cruise_mps = 0.9;
  ASSERT_TRUE(build_path(p, kE, opt, *traj)) << why(build_path(p, kE, opt, *traj));
  const Extremes x = extremes_of(*traj);
  EXPECT_NEAR(x.v_max, 0.9, 1e-6);
  EXPECT_LE(x.w_max, kE.yaw_rate_max_radps);
  EXPECT_GT(x.w_max, 0.9 * 0.95 * kE.yaw_rate_max_radps);  // the limit binds in the turn
  double v_in_turn = 1e9;
  for (double t = 0.0; t <= traj->duration_s(); t += 1e-3) {
    const Reference<3, 2> r = traj->reference(t);
    if (r.x_d(0) > 6.2) v_in_turn = std::min(v_in_turn, r.u_r(0));
    if (r.x_d(0) > 6.2) {
      EXPECT_LE(r.u_r(0), kE.yaw_rate_max_radps * 0.4 * 1.1) << "too fast in the turn, t = " << t;
    }
  }
  EXPECT_LT(v_in_turn, 0.35);
}

TEST(PathTimeLaw, AccelerationIsContinuousSoTheReferenceInputIsC1) {
  // Assumption 1: u_r is C¹. A law of constant-acceleration pieces (the plain forward/backward
  // passes) jumps u̇1r by the whole limit, 0.475 m/s², at each change; here the blend makes the
  // change per millisecond small.
  auto traj = fresh();
  PathOptions opt;
  opt.cruise_mps = 1.0;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *traj));
  const Extremes x = extremes_of(*traj);
  EXPECT_LT(x.largest_a_step, 0.01) << "u̇1r jumps by " << x.largest_a_step << " in 1 ms";
  // u̇2r too, across the law's knots and the geometry's.
  double largest = 0.0;
  Reference<3, 2> previous = traj->reference(0.0);
  for (double t = 1e-3; t <= traj->duration_s(); t += 1e-3) {
    const Reference<3, 2> r = traj->reference(t);
    largest = std::max(largest, std::abs(r.u_r_dot(1) - previous.u_r_dot(1)));
    previous = r;
  }
  EXPECT_LT(largest, 0.05);
}

TEST(PathTimeLaw, DerivativesMatchFiniteDifferencesAndTheModel) {
  auto traj = fresh();
  PathOptions opt;
  opt.cruise_mps = 0.7;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *traj));
  constexpr double kDelta = 1e-5;
  for (double t = 0.05; t < traj->duration_s(); t += 0.173) {
    const Reference<3, 2> r = traj->reference(t);
    const Reference<3, 2> rp = traj->reference(t + kDelta);
    const Reference<3, 2> rm = traj->reference(t - kDelta);
    EXPECT_LT(((rp.x_d - rm.x_d) / (2 * kDelta) - r.x_d_dot).norm(), 1e-6) << t;
    EXPECT_LT(((rp.x_d_dot - rm.x_d_dot) / (2 * kDelta) - r.x_d_ddot).norm(), 1e-5) << t;
    EXPECT_LT(((rp.u_r - rm.u_r) / (2 * kDelta) - r.u_r_dot).norm(), 1e-5) << t;
    // (2): ẋ_d = g(x_d) u_r.
    const Vec<3> g_u(r.u_r(0) * std::cos(r.x_d(2)), r.u_r(0) * std::sin(r.x_d(2)), r.u_r(1));
    EXPECT_LT((r.x_d_dot - g_u).norm(), 1e-12) << t;
  }
}

TEST(PathTimeLaw, SatisfiesAssumptionTwoWithTheMarginInsideTheWheelchairLimits) {
  const auto u = wheelchair_u();
  ASSERT_TRUE(check_envelope_inside(kE, u));
  auto traj = fresh();
  PathOptions opt;
  opt.cruise_mps = 1.0;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *traj));
  const auto r = check_in_envelope(*traj, kE, u);
  EXPECT_TRUE(r) << why(r);
  double worst = -1e9;
  for (double t = 0.0; t <= traj->duration_s(); t += 1e-3) {
    const Reference<3, 2> ref = traj->reference(t);
    worst = std::max(worst, u.G(ref.x_d, ref.u_r));
  }
  EXPECT_LE(worst, -kEnvelopeMarginG);
}

TEST(RuntimeTrajectory, IsAFixedSizeValueThatCopiesWithoutTheHeap) {
  static_assert(std::is_trivially_copyable_v<RuntimeTrajectory>);
  static_assert(sizeof(RuntimeTrajectory) <= 80 * 1024);
  auto a = fresh();
  ASSERT_TRUE(build_path(l_path(), kE, PathOptions{}, *a));
  auto b = fresh();
  *b = *a;  // the hand-over into a buffer
  for (double t = 0.0; t <= a->duration_s(); t += 0.5) {
    EXPECT_EQ(a->reference(t).x_d, b->reference(t).x_d);
  }
  // An empty reference is NaN: the controller's non-finite check stops the chair.
  EXPECT_FALSE(RuntimeTrajectory{}.reference(0.0).u_r.allFinite());
}

// --- Timed references ------------------------------------------------------------------------

std::vector<TimedWaypoint> timed_arc() {
  // A gentle S at about 0.5 m/s, timed by hand.
  return {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {4.0, 2.0, 0.3}, {6.0, 3.0, 0.9}, {8.0, 4.0, 1.2}};
}

TEST(TimedReference, PassesThroughItsPointsInsideTheEnvelope) {
  auto traj = fresh();
  const auto points = timed_arc();
  ASSERT_TRUE(build_timed(points, kE, TimedOptions{}, *traj))
      << why(build_timed(points, kE, TimedOptions{}, *traj));
  EXPECT_EQ(traj->kind(), RuntimeTrajectory::Kind::timed);
  EXPECT_DOUBLE_EQ(traj->duration_s(), 8.0);
  for (const TimedWaypoint& p : points) {
    EXPECT_NEAR(traj->reference(p.t_s).x_d(0), p.x_m, 1e-12);
    EXPECT_NEAR(traj->reference(p.t_s).x_d(1), p.y_m, 1e-12);
  }
}

TEST(TimedReference, HeadingsThatMatchTheTravelAreAcceptedOthersRefused) {
  auto traj = fresh();
  std::vector<TimedWaypoint> points = timed_arc();
  ASSERT_TRUE(build_timed(points, kE, TimedOptions{}, *traj));
  const double travel = traj->reference(4.0).x_d(2);
  points[2].has_heading = true;
  points[2].heading_rad = travel + 0.1;  // within the 0.2 rad tolerance
  EXPECT_TRUE(build_timed(points, kE, TimedOptions{}, *traj));
  points[2].heading_rad = travel + 0.5;
  const auto r = build_timed(points, kE, TimedOptions{}, *traj);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::heading_inconsistent) << why(r);
  EXPECT_NE(r.error().message().find("point 2"), std::string_view::npos) << why(r);
  EXPECT_TRUE(traj->empty());  // nothing half-built is left behind
}

// --- Every refusal reason on a minimal bad input ---------------------------------------------

struct TimedCase {
  const char* what;
  std::vector<TimedWaypoint> points;
  ReferenceReason reason;
};

TEST(Refusals, TimedRequestsEachWithItsReason) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<TimedWaypoint> many;
  for (int i = 0; i < 513; ++i) many.push_back({1.0 * i, 0.5 * i, 0.0});
  TimedWaypoint nan_heading{2.0, 1.0, 0.0};
  nan_heading.has_heading = true;
  nan_heading.heading_rad = nan;
  const std::vector<TimedCase> cases{
      {"no points", {}, ReferenceReason::empty},
      {"one point", {{0.0, 0.0, 0.0}}, ReferenceReason::too_few_points},
      {"513 points", many, ReferenceReason::too_many_points},
      {"NaN x", {{0.0, 0.0, 0.0}, {2.0, nan, 0.0}}, ReferenceReason::non_finite},
      {"Inf t", {{0.0, 0.0, 0.0}, {inf, 1.0, 0.0}}, ReferenceReason::non_finite},
      {"NaN heading", {{0.0, 0.0, 0.0}, nan_heading}, ReferenceReason::non_finite},
      {"time goes back",
       {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {1.0, 2.0, 0.0}},
       ReferenceReason::time_not_increasing},
      {"duplicate time",
       {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {2.0, 2.0, 0.0}},
       ReferenceReason::time_not_increasing},
      {"starts at 1 s",
       {{1.0, 0.0, 0.0}, {3.0, 1.0, 0.0}},
       ReferenceReason::time_not_starting_at_zero},
      {"stands still",
       {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {4.0, 1.0, 0.0}},
       ReferenceReason::zero_length},
      {"reverses", {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {4.0, 0.0, 0.01}}, ReferenceReason::reverses},
      {"loops between two points",
       {{0.0, 0.0, 0.0}, {1.0, -0.06, -0.85}, {2.0, 0.08, -0.58}, {3.0, -0.74, -0.47}},
       ReferenceReason::turn_too_sharp},
      {"too fast", {{0.0, 0.0, 0.0}, {1.0, 2.0, 0.0}}, ReferenceReason::speed_above_envelope},
      {"too slow", {{0.0, 0.0, 0.0}, {100.0, 1.0, 0.0}}, ReferenceReason::speed_below_envelope},
      {"turns too fast",
       {{0.0, 0.0, 0.0}, {1.0, 0.9, 0.0}, {2.0, 1.6, 0.6}, {3.0, 1.7, 1.5}},
       ReferenceReason::yaw_rate_outside_envelope},
      {"brakes too hard",
       {{0.0, 0.0, 0.0}, {1.0, 0.9, 0.0}, {2.0, 1.8, 0.0}, {3.0, 2.2, 0.0}, {4.0, 2.5, 0.0}},
       ReferenceReason::accel_outside_envelope},
  };
  for (const TimedCase& c : cases) {
    auto traj = fresh();
    const auto r = build_timed(c.points, kE, TimedOptions{}, *traj);
    ASSERT_FALSE(r) << c.what;
    EXPECT_EQ(r.error().reason, c.reason) << c.what << " -> " << why(r);
    EXPECT_FALSE(r.error().message().empty()) << c.what;
    EXPECT_TRUE(traj->empty()) << c.what;
  }
}

struct PathCase {
  const char* what;
  std::vector<PathPoint> points;
  double cruise_mps;
  double start_mps;
  ReferenceReason reason;
};

TEST(Refusals, UntimedPathsEachWithItsReason) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  std::vector<PathPoint> many;
  for (int i = 0; i < 513; ++i) many.push_back({0.5 * i, 0.0});
  const std::vector<PathCase> cases{
      {"no points", {}, 0.5, 0.0, ReferenceReason::empty},
      {"one point", {{1.0, 1.0}}, 0.5, 0.0, ReferenceReason::too_few_points},
      {"513 points", many, 0.5, 0.0, ReferenceReason::too_many_points},
      {"NaN", {{0.0, 0.0}, {nan, 1.0}}, 0.5, 0.0, ReferenceReason::non_finite},
      {"NaN cruise", {{0.0, 0.0}, {1.0, 0.0}}, nan, 0.0, ReferenceReason::non_finite},
      {"zero length", {{1.0, 1.0}, {1.0, 1.0}}, 0.5, 0.0, ReferenceReason::zero_length},
      {"repeated point",
       {{0.0, 0.0}, {1.0, 0.0}, {1.0, 0.0}, {2.0, 0.0}},
       0.5,
       0.0,
       ReferenceReason::zero_length},
      {"reverses", {{0.0, 0.0}, {2.0, 0.0}, {0.0, 0.05}}, 0.5, 0.0, ReferenceReason::reverses},
      {"cruise above v_max",
       {{0.0, 0.0}, {5.0, 0.0}},
       1.5,
       0.0,
       ReferenceReason::cruise_speed_outside_envelope},
      {"cruise below v_min",
       {{0.0, 0.0}, {5.0, 0.0}},
       0.05,
       0.0,
       ReferenceReason::cruise_speed_outside_envelope},
      {"a 10 cm corner",
       {{0.0, 0.0}, {0.1, 0.0}, {0.1, 0.1}},
       0.5,
       0.0,
       ReferenceReason::curvature_outside_envelope},
      {"too short to slow down",
       {{0.0, 0.0}, {0.2, 0.0}},
       1.0,
       1.0,
       ReferenceReason::path_too_short},
  };
  for (const PathCase& c : cases) {
    auto traj = fresh();
    PathOptions opt;
    opt.cruise_mps = c.cruise_mps;
    opt.start_mps = c.start_mps;
    const auto r = build_path(c.points, kE, opt, *traj);
    ASSERT_FALSE(r) << c.what;
    EXPECT_EQ(r.error().reason, c.reason) << c.what << " -> " << why(r);
    EXPECT_TRUE(traj->empty()) << c.what;
  }
}

TEST(Refusals, TheEnvelopeItselfAndUWhereEIsNotInside) {
  auto traj = fresh();
  ReferenceEnvelope upside_down = kE;
  upside_down.v_min_mps = 1.2;
  auto r = build_path(l_path(), upside_down, PathOptions{}, *traj);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::envelope_invalid) << why(r);
  // E reaching past U: refused by the start-up check, and a reference inside E but outside a
  // narrower U is refused by the check against U.
  const auto narrow = EllipseConstraint<3>::make(0.6, 1.5).value();
  r = check_envelope_inside(kE, narrow);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::envelope_invalid) << why(r);
  PathOptions opt;
  opt.cruise_mps = 0.9;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *traj));
  r = check_in_envelope(*traj, kE, narrow);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::outside_input_set) << why(r);
}

// A reference whose heading is not its direction of travel: (2) fails.
struct Crabbing {
  [[nodiscard]] Reference<3, 2> reference(double t) const {
    Reference<3, 2> r;
    r.x_d << 0.5 * t, 0.0, 0.3;
    r.x_d_dot << 0.5, 0.0, 0.0;
    r.u_r << 0.5, 0.0;
    return r;
  }
  [[nodiscard]] double duration_s() const { return 2.0; }
};

TEST(Refusals, AReferenceInconsistentWithTheModel) {
  const auto r = check_in_envelope(Crabbing{}, kE);
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::reference_inconsistent) << why(r);
}

TEST(Refusals, EveryReasonHasAStableValueAndAUniqueName) {
  // The values go on the bus: these must never change.
  EXPECT_EQ(static_cast<int>(ReferenceReason::ok), 0);
  EXPECT_EQ(static_cast<int>(ReferenceReason::non_finite), 4);
  EXPECT_EQ(static_cast<int>(ReferenceReason::speed_above_envelope), 21);
  EXPECT_EQ(static_cast<int>(ReferenceReason::join_position), 40);
  EXPECT_EQ(static_cast<int>(ReferenceReason::replace_too_far), 61);
  EXPECT_EQ(static_cast<int>(ReferenceReason::busy), 65);
  for (std::size_t i = 0; i < kReferenceReasons.size(); ++i) {
    for (std::size_t j = i + 1; j < kReferenceReasons.size(); ++j) {
      EXPECT_NE(kReferenceReasons[i].reason, kReferenceReasons[j].reason) << i << " " << j;
      EXPECT_STRNE(kReferenceReasons[i].name, kReferenceReasons[j].name);
    }
    // What to do about it: the status decoders print it next to the name.
    EXPECT_GT(std::string_view(kReferenceReasons[i].action).size(), 20U)
        << kReferenceReasons[i].name;
    if (i > 0) {
      EXPECT_LT(kReferenceReasons[i - 1].reason, kReferenceReasons[i].reason);
    }
  }
  EXPECT_STREQ(to_string(ReferenceReason::curvature_outside_envelope),
               "curvature_outside_envelope");
  EXPECT_STREQ(to_string(static_cast<ReferenceReason>(200)), "unknown");
}

// --- Joins (append) --------------------------------------------------------------------------

TEST(Join, APathStartingWhereTheCurrentEndsJoinsC1AndAShiftedOneIsRefused) {
  auto first = fresh();
  PathOptions opt;
  opt.cruise_mps = 0.8;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *first));
  const double t_end = first->duration_s();
  const Reference<3, 2> end = first->reference(t_end);
  const auto continuation = [&](double dx, double turn) {
    std::vector<PathPoint> p;
    const double h = end.x_d(2) + turn;
    for (int i = 0; i <= 6; ++i) {
      p.push_back({end.x_d(0) + dx + i * std::cos(h), end.x_d(1) + i * std::sin(h)});
    }
    return p;
  };
  auto next = fresh();
  PathOptions next_opt = opt;
  next_opt.start_mps = end.u_r(0);  // the current end speed
  ASSERT_TRUE(build_path(continuation(0.0, 0.0), kE, next_opt, *next))
      << why(build_path(continuation(0.0, 0.0), kE, next_opt, *next));
  const auto ok = check_join(*first, t_end, *next, JoinTolerances{});
  EXPECT_TRUE(ok) << why(ok);
  // Both ends straight at zero acceleration: u_r and u̇_r agree across the join.
  const Reference<3, 2> b = next->reference(0.0);
  EXPECT_LT((b.u_r - end.u_r).norm(), 1e-9);
  EXPECT_LT((b.u_r_dot - end.u_r_dot).norm(), 1e-6);

  ASSERT_TRUE(build_path(continuation(0.05, 0.0), kE, next_opt, *next));
  auto r = check_join(*first, t_end, *next, JoinTolerances{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::join_position) << why(r);

  ASSERT_TRUE(build_path(continuation(0.0, 0.2), kE, next_opt, *next));
  r = check_join(*first, t_end, *next, JoinTolerances{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::join_heading) << why(r);

  next_opt.start_mps = 0.5;
  ASSERT_TRUE(build_path(continuation(0.0, 0.0), kE, next_opt, *next));
  r = check_join(*first, t_end, *next, JoinTolerances{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::join_input) << why(r);

  r = check_join(*first, t_end + 1.0, *next, JoinTolerances{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::time_outside_reference) << why(r);
}

// --- Cancel ----------------------------------------------------------------------------------

// Distance from p to the path of traj (dense samples of its whole reference).
double distance_to_path(const RuntimeTrajectory& traj, const Vec<2>& p) {
  double best = 1e9;
  for (double t = 0.0; t <= traj.duration_s(); t += 2e-3) {
    best = std::min(best, (traj.reference(t).x_d.head<2>() - p).norm());
  }
  return best;
}

void expect_cancel_decelerates_along_the_path(const RuntimeTrajectory& original, double t0) {
  auto cancel = fresh();
  *cancel = original;
  const auto r = decelerate_to_stop(*cancel, t0, kE, CancelOptions{});
  ASSERT_TRUE(r) << why(r);
  const Reference<3, 2> a = original.reference(t0);
  const Reference<3, 2> b = cancel->reference(0.0);
  EXPECT_LT((a.x_d - b.x_d).norm(), 1e-9);
  EXPECT_LT((a.u_r - b.u_r).norm(), 1e-9);
  const Extremes x = extremes_of(*cancel);
  EXPECT_GE(x.a_min, -kE.decel_max_mps2);
  EXPECT_LE(x.a_max, 1e-9);  // never speeds up
  const double v0 = a.u_r(0);
  if (v0 > 0.5) {
    EXPECT_LT(x.a_min, -0.9 * 0.95 * kE.decel_max_mps2);  // at the limit
  }
  const Reference<3, 2> end = cancel->reference(cancel->duration_s());
  EXPECT_NEAR(end.u_r(0), kE.v_min_mps, 1e-6);
  EXPECT_NEAR(end.u_r_dot(0), 0.0, 1e-6);
  // Slowing at d from v0 takes (v0² − v_min²)/(2 d) of path, plus about the blend width.
  const double d = 0.95 * kE.decel_max_mps2;
  double travelled = 0.0;
  Vec<2> previous = b.x_d.head<2>();
  for (double t = 0.0; t <= cancel->duration_s(); t += 2e-3) {
    const Reference<3, 2> now = cancel->reference(t);
    travelled += (now.x_d.head<2>() - previous).norm();
    previous = now.x_d.head<2>();
    if (std::fmod(t, 0.2) < 2e-3) {
      EXPECT_LT(distance_to_path(original, now.x_d.head<2>()), 2e-3) << "left the path, t = " << t;
    }
  }
  EXPECT_LT(travelled, (v0 * v0 - 0.01) / (2.0 * d) + 0.35);
}

TEST(Cancel, DeceleratesAlongTheSamePathAtTheLimitToVmin) {
  auto path = fresh();
  PathOptions opt;
  opt.cruise_mps = 0.9;
  ASSERT_TRUE(build_path(l_path(), kE, opt, *path));
  for (const double t0 : {6.0, 13.5, 0.0, 1.2}) {  // cruising, in the turn, at the start
    SCOPED_TRACE(t0);
    expect_cancel_decelerates_along_the_path(*path, t0);
  }
  auto timed = fresh();
  ASSERT_TRUE(build_timed(timed_arc(), kE, TimedOptions{}, *timed));
  SCOPED_TRACE("timed");
  expect_cancel_decelerates_along_the_path(*timed, 3.0);
}

TEST(Cancel, RefusesATimeOutsideTheReferenceAndASpeedBelowVmin) {
  auto path = fresh();
  ASSERT_TRUE(build_path(l_path(), kE, PathOptions{}, *path));
  const double end = path->duration_s();
  auto r = decelerate_to_stop(*path, end + 0.5, kE, CancelOptions{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::time_outside_reference) << why(r);
  // Built for v_min = 0.1 m/s, cancelled with an envelope whose v_min is 0.2 m/s: the end of
  // the path runs at 0.1 m/s, below it.
  ReferenceEnvelope faster = kE;
  faster.v_min_mps = 0.2;
  r = decelerate_to_stop(*path, end, faster, CancelOptions{});
  ASSERT_FALSE(r);
  EXPECT_EQ(r.error().reason, ReferenceReason::cancel_infeasible) << why(r);
  EXPECT_EQ(path->duration_s(), end);  // unchanged
}

}  // namespace
}  // namespace tclf
