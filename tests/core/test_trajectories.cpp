// Trajectories: derivatives against finite differences, flatness (2), the spline's interpolation
// and C² continuity, and validate_reference's accept/reject decisions and messages.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <numbers>
#include <span>
#include <string>
#include <vector>

#include "tclf/core/trajectories/all.hpp"

namespace {

using tclf::Reference;
using tclf::Vec;

constexpr double kDelta = 1e-5;  // central-difference step [s]

template <class Traj>
void expect_derivatives_match(const Traj& traj, double t_s, double tol) {
  const Reference<3, 2> r = traj.reference(t_s);
  const Reference<3, 2> rp = traj.reference(t_s + kDelta);
  const Reference<3, 2> rm = traj.reference(t_s - kDelta);
  const Vec<3> x_d_dot_fd = (rp.x_d - rm.x_d) / (2.0 * kDelta);
  const Vec<3> x_d_ddot_fd = (rp.x_d_dot - rm.x_d_dot) / (2.0 * kDelta);
  const Vec<2> u_r_dot_fd = (rp.u_r - rm.u_r) / (2.0 * kDelta);
  EXPECT_LT((x_d_dot_fd - r.x_d_dot).norm(), tol * (1.0 + r.x_d_dot.norm())) << "t = " << t_s;
  EXPECT_LT((x_d_ddot_fd - r.x_d_ddot).norm(), tol * (1.0 + r.x_d_ddot.norm())) << "t = " << t_s;
  EXPECT_LT((u_r_dot_fd - r.u_r_dot).norm(), tol * (1.0 + r.u_r_dot.norm())) << "t = " << t_s;
}

// ẋ_d = g(x_d) u_r (2) for the unicycle (81).
void expect_flat(const Reference<3, 2>& r, double t_s) {
  const Vec<3> g_u(r.u_r(0) * std::cos(r.x_d(2)), r.u_r(0) * std::sin(r.x_d(2)), r.u_r(1));
  EXPECT_LT((r.x_d_dot - g_u).norm(), 1e-12 * (1.0 + r.x_d_dot.norm())) << "t = " << t_s;
}

template <class Traj>
void expect_heading_continuous(const Traj& traj) {
  double prev = traj.reference(0.0).x_d(2);
  for (double t = 0.001; t <= traj.duration_s(); t += 0.001) {
    const double now = traj.reference(t).x_d(2);
    ASSERT_LT(std::abs(now - prev), 0.05) << "heading jumps at t = " << t;
    prev = now;
  }
}

tclf::LemniscateTrajectory rotated_lemniscate() {
  tclf::LemniscateTrajectory::Params p;
  p.center_x_m = 1.0;
  p.center_y_m = -2.0;
  p.amplitude_m = 3.0;
  p.omega_radps = 0.3;
  p.rotation_rad = 2.5;  // puts the heading range across ±π, where a plain atan2 would jump
  p.duration_s = 2.0 * std::numbers::pi / 0.3;
  return tclf::LemniscateTrajectory(p);
}

// A loop-shaped path whose heading goes past π, so unwrapping matters.
const std::array<tclf::Waypoint, 7> kLoop{{{0.0, 0.0, 0.0},
                                           {2.0, 1.0, 0.0},
                                           {4.0, 2.0, 1.0},
                                           {6.0, 1.0, 2.0},
                                           {8.0, 0.0, 1.0},
                                           {10.0, 1.0, 0.0},
                                           {12.0, 3.0, 0.0}}};

TEST(Circle, MatchesPaperEquation99) {
  const tclf::CircleTrajectory circle;  // r = 2, ω = π/4
  const Reference<3, 2> r0 = circle.reference(0.0);
  EXPECT_NEAR(r0.x_d(0), 0.0, 1e-15);
  EXPECT_NEAR(r0.x_d(1), -2.0, 1e-15);
  EXPECT_NEAR(r0.x_d(2), 0.0, 1e-15);
  EXPECT_NEAR(r0.u_r(0), 2.0 * std::numbers::pi / 4.0, 1e-15);
  EXPECT_NEAR(r0.u_r(1), std::numbers::pi / 4.0, 1e-15);
  EXPECT_DOUBLE_EQ(circle.duration_s(), 20.0);
}

TEST(Circle, DerivativesAndFlatness) {
  const tclf::CircleTrajectory circle;
  for (double t = 0.0; t <= 20.0; t += 0.37) {
    expect_derivatives_match(circle, t, 1e-7);
    expect_flat(circle.reference(t), t);
  }
}

TEST(StraightLine, DerivativesAndFlatness) {
  const tclf::StraightLineTrajectory line({.start_x_m = 1.0,
                                           .start_y_m = 2.0,
                                           .heading_rad = -2.0,
                                           .speed_mps = 0.8,
                                           .duration_s = 10.0});
  for (double t = 0.0; t <= 10.0; t += 0.5) {
    expect_derivatives_match(line, t, 1e-7);
    expect_flat(line.reference(t), t);
  }
  const Reference<3, 2> r = line.reference(10.0);
  EXPECT_NEAR(r.x_d(0), 1.0 + 8.0 * std::cos(-2.0), 1e-12);
  EXPECT_NEAR(r.x_d(1), 2.0 + 8.0 * std::sin(-2.0), 1e-12);
}

TEST(Lemniscate, DerivativesAndFlatness) {
  const tclf::LemniscateTrajectory eight = rotated_lemniscate();
  for (double t = 0.0; t <= eight.duration_s(); t += 0.113) {
    expect_derivatives_match(eight, t, 1e-6);
    expect_flat(eight.reference(t), t);
  }
}

TEST(Lemniscate, SpeedNeverVanishesAndHeadingIsContinuous) {
  const tclf::LemniscateTrajectory eight = rotated_lemniscate();
  const double a_omega = 3.0 * 0.3;
  double min_speed = 1e9;
  double max_speed = 0.0;
  for (double t = 0.0; t <= eight.duration_s(); t += 0.001) {
    min_speed = std::min(min_speed, eight.reference(t).u_r(0));
    max_speed = std::max(max_speed, eight.reference(t).u_r(0));
  }
  EXPECT_NEAR(min_speed, a_omega * std::sqrt(7.0) / 4.0, 1e-6);  // see lemniscate.hpp
  EXPECT_NEAR(max_speed, a_omega * std::sqrt(2.0), 1e-6);
  expect_heading_continuous(eight);
  // A figure eight turns one way and then back: the heading returns to its start after a lap.
  EXPECT_NEAR(eight.reference(eight.duration_s()).x_d(2), eight.reference(0.0).x_d(2), 1e-9);
}

TEST(WaypointSpline, PassesThroughWaypointsAndIsC2) {
  const auto spline = tclf::WaypointSplineTrajectory::make(kLoop);
  ASSERT_TRUE(spline.has_value()) << spline.error().message();
  EXPECT_DOUBLE_EQ(spline->duration_s(), 12.0);
  for (const tclf::Waypoint& w : kLoop) {
    const Reference<3, 2> r = spline->reference(w.t_s);
    EXPECT_NEAR(r.x_d(0), w.x_m, 1e-12) << "t = " << w.t_s;
    EXPECT_NEAR(r.x_d(1), w.y_m, 1e-12) << "t = " << w.t_s;
  }
  constexpr double kEps = 1e-9;
  for (std::size_t i = 1; i + 1 < kLoop.size(); ++i) {
    const Reference<3, 2> left = spline->reference(kLoop[i].t_s - kEps);
    const Reference<3, 2> right = spline->reference(kLoop[i].t_s + kEps);
    EXPECT_LT((left.x_d - right.x_d).norm(), 1e-7) << "knot " << i;
    EXPECT_LT((left.x_d_dot - right.x_d_dot).norm(), 1e-7) << "knot " << i;  // includes u2r
    EXPECT_LT((left.x_d_ddot.head<2>() - right.x_d_ddot.head<2>()).norm(), 1e-7) << "knot " << i;
  }
  // End conditions p̈ = 0 at both ends.
  EXPECT_LT(spline->reference(0.0).x_d_ddot.head<2>().norm(), 1e-12);
  EXPECT_LT(spline->reference(12.0).x_d_ddot.head<2>().norm(), 1e-12);
}

// Assumption 1 wants u_r C¹: u̇_r (and ẍ3d = u̇2r) must not jump at the knots, nor where the
// spline hands over to its straight continuations. u̇_r holds p⃛, which a cubic spline makes
// piecewise constant: there it jumps by up to 1.4 (rad/s²) at kLoop's knots.
TEST(WaypointSpline, ReferenceInputIsC1AcrossTheKnotsAndEnds) {
  const std::array<tclf::Waypoint, 6> uneven{{{0.0, 0.0, 0.0},
                                              {0.7, 0.6, 0.1},
                                              {2.9, 2.0, 1.5},
                                              {3.6, 2.2, 2.2},
                                              {6.5, 0.5, 3.0},
                                              {7.0, 0.0, 3.1}}};
  for (const auto& waypoints :
       {std::span<const tclf::Waypoint>(kLoop), std::span<const tclf::Waypoint>(uneven)}) {
    const auto spline = tclf::WaypointSplineTrajectory::make(waypoints);
    ASSERT_TRUE(spline.has_value()) << spline.error().message();
    constexpr double kEps = 1e-9;
    double largest_jump = 0.0;
    for (const tclf::Waypoint& w : waypoints) {
      const Reference<3, 2> left = spline->reference(w.t_s - kEps);
      const Reference<3, 2> right = spline->reference(w.t_s + kEps);
      const double jump = (left.u_r_dot - right.u_r_dot).norm();
      largest_jump = std::max(largest_jump, jump);
      EXPECT_LT(jump, 1e-6) << "u_r_dot jumps at t = " << w.t_s;
      EXPECT_LT(std::abs(left.x_d_ddot(2) - right.x_d_ddot(2)), 1e-6) << "t = " << w.t_s;
    }
    // The same at the sample level a controller sees: a 1 ms step changes u̇_r by O(1 ms).
    for (const tclf::Waypoint& w : waypoints) {
      const Reference<3, 2> before = spline->reference(w.t_s - 5e-4);
      const Reference<3, 2> after = spline->reference(w.t_s + 5e-4);
      EXPECT_LT((before.u_r_dot - after.u_r_dot).norm(), 0.02) << "t = " << w.t_s;
    }
    EXPECT_LT(largest_jump, 1e-6);
  }
}

TEST(WaypointSpline, DerivativesFlatnessAndUnwrappedHeading) {
  const auto spline = tclf::WaypointSplineTrajectory::make(kLoop);
  ASSERT_TRUE(spline.has_value()) << spline.error().message();
  // The knots included (u_r is C² there); the ends are only C¹ in u_r (p⁗ drops to 0 on the
  // straight continuation), where a central difference is O(δ) off.
  for (double t = 0.1; t < 11.95; t += 0.1) {
    expect_derivatives_match(*spline, t, 1e-6);
    expect_flat(spline->reference(t), t);
  }
  expect_heading_continuous(*spline);
  // The loop turns the chair through more than a half turn and back: unwrapping matters.
  double max_heading = -1e9;
  for (double t = 0.0; t <= 12.0; t += 0.01) {
    max_heading = std::max(max_heading, spline->reference(t).x_d(2));
  }
  EXPECT_GT(max_heading, std::numbers::pi);
}

TEST(WaypointSpline, ExtrapolatesStraightPastTheEnds) {
  const auto spline = tclf::WaypointSplineTrajectory::make(kLoop);
  ASSERT_TRUE(spline.has_value());
  const Reference<3, 2> end = spline->reference(12.0);
  const Reference<3, 2> after = spline->reference(13.0);
  EXPECT_LT((after.x_d.head<2>() - end.x_d.head<2>() - end.x_d_dot.head<2>()).norm(), 1e-12);
  EXPECT_NEAR(after.x_d(2), end.x_d(2), 1e-12);
  expect_flat(after, 13.0);
}

TEST(WaypointSpline, RejectsBadWaypointsWithAReason) {
  const std::array<tclf::Waypoint, 1> one{{{0.0, 0.0, 0.0}}};
  auto r = tclf::WaypointSplineTrajectory::make(one);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(std::string(r.error().message()).find("2 to 64 waypoints, got 1"), std::string::npos);

  const std::array<tclf::Waypoint, 3> backwards{
      {{0.0, 0.0, 0.0}, {2.0, 1.0, 0.0}, {2.0, 2.0, 0.0}}};
  r = tclf::WaypointSplineTrajectory::make(backwards);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(std::string(r.error().message()).find("waypoint 2 at t = 2.000 s"), std::string::npos)
      << r.error().message();

  const std::array<tclf::Waypoint, 2> late{{{1.0, 0.0, 0.0}, {2.0, 1.0, 0.0}}};
  r = tclf::WaypointSplineTrajectory::make(late);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(std::string(r.error().message()).find("t = 0 s"), std::string::npos);

  const std::array<tclf::Waypoint, 2> nan{{{0.0, 0.0, 0.0}, {2.0, std::nan(""), 0.0}}};
  r = tclf::WaypointSplineTrajectory::make(nan);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(std::string(r.error().message()).find("waypoint 1 is not finite"), std::string::npos);

  const std::array<tclf::Waypoint, 3> parked{{{0.0, 1.0, 1.0}, {2.0, 1.0, 1.0}, {4.0, 1.0, 1.0}}};
  r = tclf::WaypointSplineTrajectory::make(parked);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(std::string(r.error().message()).find("heading is undefined"), std::string::npos);

  std::vector<tclf::Waypoint> too_many(65);
  for (std::size_t i = 0; i < too_many.size(); ++i) {
    too_many[i] = {static_cast<double>(i), static_cast<double>(i), 0.0};
  }
  r = tclf::WaypointSplineTrajectory::make(too_many);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, tclf::ErrorCode::invalid_argument);
}

// A ball ‖u‖² ≤ β² (82), local to this test so it exercises only the validator.
struct TestBall {
  double beta = 6.0;
  [[nodiscard]] double G(const Vec<3>& /*x*/, const Vec<2>& u) const {
    return u.squaredNorm() - beta * beta;
  }
};

// Straight line along +x whose speed changes linearly: v(t) = v0 + a t.
struct RampLine {
  double v0_mps = 1.0;
  double accel_mps2 = -0.1;
  double duration = 10.0;
  [[nodiscard]] Reference<3, 2> reference(double t) const {
    Reference<3, 2> r;
    const double v = v0_mps + accel_mps2 * t;
    r.x_d << v0_mps * t + 0.5 * accel_mps2 * t * t, 0.0, 0.0;
    r.x_d_dot << v, 0.0, 0.0;
    r.x_d_ddot << accel_mps2, 0.0, 0.0;
    r.u_r << v, 0.0;
    r.u_r_dot << accel_mps2, 0.0;
    return r;
  }
  [[nodiscard]] double duration_s() const { return duration; }
};

std::string message_of(const std::expected<void, tclf::Error>& r) {
  return r.has_value() ? std::string("(accepted)") : std::string(r.error().message());
}

TEST(ValidateReference, AcceptsThePaperCircleAndGoodPaths) {
  EXPECT_TRUE(tclf::validate_reference(tclf::CircleTrajectory{}, TestBall{6.0}, 0.05, 0.05, 0.01));
  EXPECT_TRUE(tclf::validate_reference(rotated_lemniscate(), TestBall{2.0}, 0.05, 0.05, 0.01));
  const auto spline = tclf::WaypointSplineTrajectory::make(kLoop);
  ASSERT_TRUE(spline.has_value());
  const auto r = tclf::validate_reference(*spline, TestBall{3.0}, 0.05, 0.05, 0.01);
  EXPECT_TRUE(r.has_value()) << message_of(r);
}

TEST(ValidateReference, RejectsTooSlowWithTheTime) {
  // v(t) = 1 − 0.1 t drops below γ = 0.5055 m/s first at the sample t = 4.95 s.
  const auto r = tclf::validate_reference(RampLine{}, TestBall{6.0}, 0.5055, 0.05, 0.01);
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().code, tclf::ErrorCode::assumption_violated);
  EXPECT_NE(message_of(r).find("at t = 4.95 s the reference speed 0.505 m/s is below gamma"),
            std::string::npos)
      << message_of(r);
}

TEST(ValidateReference, RejectsLeavingUWithTheTime) {
  // v(t) = 0.5 + 0.1 t with β = 1.5, margin 0.05: G ≤ −0.05 needs v ≤ 1.48324, i.e. t ≤ 9.832 s.
  const RampLine ramp{.v0_mps = 0.5, .accel_mps2 = 0.1, .duration = 12.0};
  const auto r = tclf::validate_reference(ramp, TestBall{1.5}, 0.05, 0.05, 0.01);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(message_of(r).find("at t = 9.84 s u_r = (1.48, 0) is not inside U with margin 0.05"),
            std::string::npos)
      << message_of(r);
}

TEST(ValidateReference, RejectsReverseCircleAndInconsistentHeading) {
  const tclf::CircleTrajectory clockwise({.radius_m = 2.0, .omega_radps = -0.5, .duration_s = 5});
  auto r = tclf::validate_reference(clockwise, TestBall{6.0}, 0.05, 0.05, 0.01);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(message_of(r).find("at t = 0.00 s the reference speed -1 m/s"), std::string::npos)
      << message_of(r);

  struct Crab : RampLine {  // moves along +x while "facing" +y: violates (2)
    [[nodiscard]] Reference<3, 2> reference(double t) const {
      Reference<3, 2> ref = RampLine::reference(t);
      ref.x_d(2) = std::numbers::pi / 2.0;
      return ref;
    }
  };
  r = tclf::validate_reference(Crab{}, TestBall{6.0}, 0.05, 0.05, 0.01);
  ASSERT_FALSE(r.has_value());
  EXPECT_NE(message_of(r).find("at t = 0.00 s the reference is inconsistent"), std::string::npos)
      << message_of(r);
}

TEST(ValidateReference, RejectsBadArguments) {
  EXPECT_FALSE(tclf::validate_reference(tclf::CircleTrajectory{}, TestBall{}, 0.05, 0.05, 0.0));
  EXPECT_FALSE(tclf::validate_reference(tclf::CircleTrajectory{}, TestBall{}, 0.0, 0.05, 0.01));
  EXPECT_FALSE(tclf::validate_reference(tclf::CircleTrajectory{}, TestBall{}, 0.05, -1.0, 0.01));
}

}  // namespace
