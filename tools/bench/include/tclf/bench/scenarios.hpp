#pragma once
// The two scenarios every method is compared on, built once here so the benchmark, the comparison
// run and the region estimate use the same numbers.
//   paper:      Sec. 6.3: circle (99) r = 2 m, ω = π/4 rad/s, ‖u‖ <= β = 6 (82), e(0) = (3, 2,
//   π/3),
//               20 s (see /work/shared/paper/NOTES.md).
//   wheelchair: lemniscate of Gerono, a = 2 m, one lap in 40 s, WHILL Model CR class limits
//               (firmware/config defaults): AsymmetricSpeedConstraint (1.667 m/s forward,
//               0.556 m/s reverse, 1.5 rad/s) ∩ WheelSpeedConstraint (12.6 rad/s, r_w = 0.1325 m,
//               track 0.496 m, p = 16), log-sum-exp κ = 20; e(0) = (0.6, −0.4, 0.5), 40 s.
#include <cmath>
#include <numbers>

#include "tclf/bench/nmpc_problem.hpp"
#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/intersection.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/core/trajectories/circle.hpp"
#include "tclf/core/trajectories/lemniscate.hpp"

namespace tclf::bench {

using PaperConstraint = BallConstraint<3, 2>;
using WheelchairConstraint = Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>>;

// The ball without its closed form, so ProposedController takes the generic KKT solver: the same
// set, for timing the solver against (97) and checking that both give the same answer.
struct BallWithoutClosedForm {
  static constexpr int N = 3;
  static constexpr int M = 2;
  PaperConstraint ball;
  [[nodiscard]] double G(const Vec<3>& x, const Vec<2>& u) const { return ball.G(x, u); }
  [[nodiscard]] Vec<2> grad_u(const Vec<3>& x, const Vec<2>& u) const { return ball.grad_u(x, u); }
  [[nodiscard]] Mat<2, 2> hessian_u(const Vec<3>& x, const Vec<2>& u) const {
    return ball.hessian_u(x, u);
  }
};

struct WheelchairLimits {
  double forward_speed_mps = 1.667;
  double reverse_speed_mps = 0.556;
  double yaw_rate_radps = 1.5;
  double wheel_speed_radps = 12.6;
  double wheel_radius_m = 0.1325;
  double track_m = 0.496;
  double p_norm = 16.0;
  double kappa = 20.0;
};

[[nodiscard]] inline WheelchairConstraint make_wheelchair_constraint(
    const WheelchairLimits& limits = {}) {
  AsymmetricSpeedConstraint<3> speed{limits.forward_speed_mps, limits.reverse_speed_mps,
                                     limits.yaw_rate_radps};
  DifferentialDriveGeometry geometry{limits.track_m, limits.wheel_radius_m,
                                     limits.wheel_speed_radps};
  WheelSpeedConstraint<3> wheels{geometry, limits.p_norm};
  return WheelchairConstraint(limits.kappa, speed, wheels);
}

[[nodiscard]] inline NmpcConstraint nmpc_ball(double beta) {
  NmpcConstraint c;
  c.kind = NmpcConstraint::Kind::ball;
  c.ball = PaperConstraint{beta};
  return c;
}

[[nodiscard]] inline NmpcConstraint nmpc_wheelchair(const WheelchairLimits& limits = {}) {
  NmpcConstraint c;
  c.kind = NmpcConstraint::Kind::wheelchair;
  const WheelchairConstraint w = make_wheelchair_constraint(limits);
  c.speed = std::get<0>(w.members);
  c.wheels = std::get<1>(w.members);
  c.kappa = w.kappa;
  return c;
}

// Radius of the largest ball ‖u‖ <= β_in inside U (searched over 3600 directions from u = 0):
// the norm-constrained controller (102)–(103) needs a ball, and this is the best one inside U.
template <ConvexConstraint C>
[[nodiscard]] double inscribed_ball_radius(const C& constraint, double search_radius) {
  double radius = search_radius;
  const Vec<3> x = Vec<3>::Zero();
  for (int i = 0; i < 3600; ++i) {
    const double angle = 2.0 * std::numbers::pi * i / 3600.0;
    const Vec<2> dir(search_radius * std::cos(angle), search_radius * std::sin(angle));
    const SegmentPoint<2> p = feasible_on_segment(constraint, x, Vec<2>::Zero(), dir);
    radius = std::min(radius, p.s * search_radius);
  }
  return radius;
}

struct PaperScenario {
  CircleTrajectory trajectory{};
  PaperConstraint constraint{6.0};
  UnicycleTclf tclf{};
  ProposedParams params{};
  Vec<3> e0{3.0, 2.0, std::numbers::pi / 3.0};
  double duration_s = 20.0;
  double period_s = 8.0;  // 2π/ω
  double norm_beta = 6.0;
  [[nodiscard]] NmpcConstraint nmpc_constraint() const { return nmpc_ball(constraint.beta); }
};

struct WheelchairScenario {
  LemniscateTrajectory trajectory{
      LemniscateTrajectory::Params{0.0, 0.0, 2.0, 2.0 * std::numbers::pi / 40.0, 0.0, 40.0}};
  WheelchairLimits limits{};
  WheelchairConstraint constraint = make_wheelchair_constraint();
  UnicycleTclf tclf{};
  ProposedParams params{};
  Vec<3> e0{0.6, -0.4, 0.5};
  double duration_s = 40.0;
  double period_s = 40.0;
  [[nodiscard]] NmpcConstraint nmpc_constraint() const { return nmpc_wheelchair(limits); }
};

}  // namespace tclf::bench
