#pragma once
// The two scenarios every method is compared on, built once here so the benchmark, the comparison
// run and the region estimate use the same numbers.
//   paper:      Sec. 6.3: circle (99) r = 2 m, ω = π/4 rad/s, ‖u‖ <= β = 6 (82),
//               e(0) = (−3, −2, π/3), 20 s; the constants are tclf/paper/sec63.hpp's.
//   wheelchair: firmware/deploy/wheelchair.toml, through the firmware's start-up as far as
//               validate() (tclf::firmware::bootstrap), which builds the trajectory and U with the
//               firmware's own make_trajectory / make_constraint: the lemniscate, U = asymmetric
//               speed limits ∩ wheel-speed p-norm (κ of build.hpp), Q and C of [controller], e(0)
//               from [trajectory] initial_pose.
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <numbers>

#include "tclf/bench/nmpc_problem.hpp"
#include "tclf/core/angle.hpp"
#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/intersection.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/core/trajectories/circle.hpp"
#include "tclf/core/trajectories/lemniscate.hpp"
#include "tclf/firmware/bootstrap.hpp"
#include "tclf/firmware/build.hpp"
#include "tclf/firmware/config.hpp"
#include "tclf/paper/sec63.hpp"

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
  double kappa = firmware::kWheelchairKappa;  // the firmware's (build.hpp), not a copy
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
  CircleTrajectory trajectory{CircleTrajectory::Params{
      paper::kCircleRadius_m, paper::kCircleOmega_radps, paper::kDuration_s}};
  PaperConstraint constraint{paper::kBeta};
  UnicycleTclf tclf{};
  ProposedParams params{.c_gain = paper::kCGain};
  Vec<3> e0{paper::kE0[0], paper::kE0[1], paper::kE0[2]};
  double duration_s = paper::kDuration_s;
  double period_s = paper::kCirclePeriod_s;  // 2π/ω
  double norm_beta = paper::kBeta;
  [[nodiscard]] NmpcConstraint nmpc_constraint() const { return nmpc_ball(constraint.beta); }
};

// firmware/deploy/wheelchair.toml through the firmware's start-up as far as validate() (once; a
// bad file ends the program with the firmware's message): the config and the trajectory and U
// validation built.
inline const firmware::ValidatedConfig& deploy_wheelchair() {
  static const firmware::ValidatedConfig validated = [] {
    firmware::StartupRequest request;
    request.config_path = TCLF_DEPLOY_DIR "/wheelchair.toml";
    request.use = firmware::ConfigUse::library;
    request.through = firmware::StartupStage::validated;
    const firmware::Startup startup = firmware::bootstrap(request);
    if (!startup.ok() ||
        startup.config->config().trajectory.type != firmware::TrajectoryType::lemniscate ||
        startup.config->config().constraint.model != firmware::ConstraintModel::wheelchair) {
      std::fprintf(stderr, "tclf bench: %s\n",
                   startup.ok() ? "firmware/deploy/wheelchair.toml: the wheelchair scenario needs "
                                  "trajectory.type = \"lemniscate\" and constraint.model = "
                                  "\"wheelchair\""
                                : startup.message().c_str());
      std::abort();
    }
    return *startup.config;
  }();
  return validated;
}

[[nodiscard]] inline WheelchairLimits wheelchair_limits_of(const firmware::FirmwareConfig& c) {
  WheelchairLimits limits;
  limits.forward_speed_mps = c.limits.forward_speed_mps;
  limits.reverse_speed_mps = c.limits.reverse_speed_mps;
  limits.yaw_rate_radps = c.limits.yaw_rate_radps;
  limits.wheel_speed_radps = c.limits.wheel_speed_radps;
  limits.wheel_radius_m = c.chair.wheel_radius_m;
  limits.track_m = c.chair.track_m;
  limits.p_norm = c.constraint.p_norm;
  limits.kappa = firmware::kWheelchairKappa;
  return limits;
}

// e(0) = x(0) − x_d(0) for the configured start pose (heading wrapped).
[[nodiscard]] inline Vec<3> initial_error_of(const firmware::ValidatedConfig& c) {
  const Vec<3> x_d = firmware::reference_at(c.trajectory(), 0.0).x_d;
  const auto& pose = c.config().trajectory.initial_pose;
  return {pose[0] - x_d(0), pose[1] - x_d(1), wrap_angle(pose[2] - x_d(2))};
}

struct WheelchairScenario {
  const firmware::ValidatedConfig& validated = deploy_wheelchair();
  const firmware::FirmwareConfig& config = validated.config();
  LemniscateTrajectory trajectory = std::get<LemniscateTrajectory>(validated.trajectory());
  WheelchairLimits limits = wheelchair_limits_of(config);
  WheelchairConstraint constraint = std::get<firmware::WheelchairU>(validated.constraint());
  UnicycleTclf tclf{firmware::tclf_params_of(config.controller)};
  ProposedParams params = firmware::proposed_params_of(config.controller);
  Vec<3> e0 = initial_error_of(validated);
  double duration_s = config.trajectory.duration_s;
  double period_s = 2.0 * std::numbers::pi / config.trajectory.angular_rate_radps;  // one lap
  [[nodiscard]] NmpcConstraint nmpc_constraint() const { return nmpc_wheelchair(limits); }
};

}  // namespace tclf::bench
