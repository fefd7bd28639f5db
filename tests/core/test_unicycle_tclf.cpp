// The wheeled robot of Sec. 6: the TCLF (87)–(93) against finite differences of V along the true
// dynamics, the decrease V̇ ≤ −Q the proposed controller achieves inside W, and the places where
// V vanishes.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/core/tclf.hpp"
#include "tclf/core/trajectories/circle.hpp"
#include "tclf/core/trajectories/lemniscate.hpp"

namespace {

using tclf::Reference;
using tclf::Vec;

constexpr double kPi = std::numbers::pi;

struct Sample {
  double t_s;
  Vec<3> e;
  Vec<2> u_tilde;
};

Sample random_sample(std::mt19937_64& rng, double t_max_s) {
  std::uniform_real_distribution<double> time(0.0, t_max_s);
  std::uniform_real_distribution<double> pos(-3.0, 3.0);
  std::uniform_real_distribution<double> head(-kPi, kPi);
  std::uniform_real_distribution<double> input(-3.0, 3.0);
  return {time(rng), Vec<3>(pos(rng), pos(rng), head(rng)), Vec<2>(input(rng), input(rng))};
}

// e after s seconds of the true dynamics ẋ = g(x)(ũ + u_r(t)) (81) with ũ held, e = x − x_d(t):
// the robot is integrated in its own coordinates (classical RK4 with the time-varying input),
// the reference is read from the trajectory.
template <class Traj>
Vec<3> error_after(const Traj& traj, const Sample& p, double s) {
  constexpr int kSubsteps = 4;
  const tclf::Unicycle robot;
  const auto x_dot = [&](double t, const Vec<3>& x) -> Vec<3> {
    return robot.g(x) * (p.u_tilde + traj.reference(t).u_r);
  };
  Vec<3> x = p.e + traj.reference(p.t_s).x_d;
  const double h = s / kSubsteps;
  for (int i = 0; i < kSubsteps; ++i) {
    const double t = p.t_s + h * i;
    const Vec<3> k1 = x_dot(t, x);
    const Vec<3> k2 = x_dot(t + 0.5 * h, x + 0.5 * h * k1);
    const Vec<3> k3 = x_dot(t + 0.5 * h, x + 0.5 * h * k2);
    const Vec<3> k4 = x_dot(t + h, x + h * k3);
    x += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
  }
  return x - traj.reference(p.t_s + s).x_d;
}

template <class Traj>
void check_omega1_and_LgV_against_finite_differences(const Traj& traj, std::uint64_t seed) {
  const tclf::UnicycleTclf tclf_v;
  std::mt19937_64 rng(seed);
  constexpr double kStep = 1e-4;
  double worst = 0.0;
  for (int i = 0; i < 1000; ++i) {
    const Sample p = random_sample(rng, 30.0);
    const Reference<3, 2> ref = traj.reference(p.t_s);
    const tclf::TclfValues<2> v = tclf_v.evaluate(p.t_s, p.e, ref);
    const double v_plus =
        tclf::UnicycleTclf::V(error_after(traj, p, kStep), traj.reference(p.t_s + kStep));
    const double v_minus =
        tclf::UnicycleTclf::V(error_after(traj, p, -kStep), traj.reference(p.t_s - kStep));
    const double fd = (v_plus - v_minus) / (2.0 * kStep);
    const double analytic = tclf::V_dot(v, p.u_tilde);  // ω1 + L_g̃V·ũ
    const double scale = std::abs(v.omega1) + std::abs(v.LgV.dot(p.u_tilde)) + 1.0;
    const double rel = std::abs(fd - analytic) / scale;
    worst = std::max(worst, rel);
    ASSERT_LT(rel, 1e-6) << "t = " << p.t_s << " e = " << p.e.transpose()
                         << " ũ = " << p.u_tilde.transpose() << " fd = " << fd
                         << " ω1 + LgV·ũ = " << analytic;
    EXPECT_NEAR(v.V, tclf::UnicycleTclf::V(p.e, ref), 1e-12 * (1.0 + v.V));
  }
  ::testing::Test::RecordProperty("worst_relative_error", std::to_string(worst));
}

tclf::LemniscateTrajectory test_lemniscate() {
  return tclf::LemniscateTrajectory(
      {.amplitude_m = 2.5, .omega_radps = 0.35, .rotation_rad = 0.7, .duration_s = 40.0});
}

TEST(UnicycleTclf, DerivativeMatchesFiniteDifferencesOnCircle) {
  check_omega1_and_LgV_against_finite_differences(tclf::CircleTrajectory{}, 1);
}

TEST(UnicycleTclf, DerivativeMatchesFiniteDifferencesOnLemniscate) {
  check_omega1_and_LgV_against_finite_differences(test_lemniscate(), 2);
}

// The same ω1 and L_g̃V from the generic formulas (8), (12) with a numerical gradient of V: checks
// the closed forms of (89)–(93) a second, independent way.
TEST(UnicycleTclf, MatchesGenericLieDerivatives) {
  const tclf::UnicycleTclf tclf_v;
  const tclf::Unicycle robot;
  const tclf::LemniscateTrajectory traj = test_lemniscate();
  std::mt19937_64 rng(3);
  constexpr double kStep = 1e-6;
  for (int i = 0; i < 200; ++i) {
    const Sample p = random_sample(rng, 30.0);
    const Reference<3, 2> ref = traj.reference(p.t_s);
    Vec<3> dV_de;
    for (int k = 0; k < 3; ++k) {
      Vec<3> d = Vec<3>::Zero();
      d(k) = kStep;
      dV_de(k) = (tclf::UnicycleTclf::V(p.e + d, ref) - tclf::UnicycleTclf::V(p.e - d, ref)) /
                 (2.0 * kStep);
    }
    const double dV_dt = (tclf::UnicycleTclf::V(p.e, traj.reference(p.t_s + kStep)) -
                          tclf::UnicycleTclf::V(p.e, traj.reference(p.t_s - kStep))) /
                         (2.0 * kStep);
    const double V = tclf::UnicycleTclf::V(p.e, ref);
    const tclf::TclfValues<2> generic =
        tclf::tclf_values_from_gradient(robot, ref, p.e, V, dV_dt, dV_de);
    const tclf::TclfValues<2> closed = tclf_v.evaluate(p.t_s, p.e, ref);
    const double scale = 1.0 + std::abs(closed.omega1) + closed.LgV.norm();
    EXPECT_NEAR(closed.omega1, generic.omega1, 1e-6 * scale);
    EXPECT_LT((closed.LgV - generic.LgV).norm(), 1e-6 * scale);
  }
}

// Inside W (ω1 + L_g̃V·k̄ < −Q with k̄ the ball minimizer (97)) the proposed controller (64)
// decreases V at least at rate Q, and its command stays in the ball (82).
template <class Traj>
void check_decrease_inside_W(const Traj& traj, std::uint64_t seed) {
  constexpr double kBeta = 6.0;
  const tclf::UnicycleTclf tclf_v;
  const tclf::BallConstraint<3, 2> ball{kBeta};
  const tclf::ProposedController controller(tclf_v, ball, tclf::ProposedParams{.c_gain = 1.0});
  std::mt19937_64 rng(seed);
  int inside_w = 0;
  for (int i = 0; i < 5000; ++i) {
    const Sample p = random_sample(rng, 30.0);
    const Reference<3, 2> ref = traj.reference(p.t_s);
    const tclf::TclfValues<2> v = tclf_v.evaluate(p.t_s, p.e, ref);
    const double lgv_norm = v.LgV.norm();
    if (!(lgv_norm > 1e-9)) {
      continue;
    }
    const Vec<2> k_bar = -kBeta * v.LgV / lgv_norm - ref.u_r;  // (97)
    const double Q = tclf_v.Q(p.e);
    if (!(v.omega1 + v.LgV.dot(k_bar) < -Q)) {
      continue;  // outside W (Definition 4): the paper promises nothing here
    }
    ++inside_w;
    const Vec<3> x = p.e + ref.x_d;
    const auto out = controller.compute(p.t_s, x, ref);
    const double v_dot = v.omega1 + v.LgV.dot(out.u_tilde);
    ASSERT_LE(v_dot, -Q + 1e-9 * (1.0 + std::abs(Q)))
        << "t = " << p.t_s << " e = " << p.e.transpose();
    ASSERT_LE(out.u.norm(), kBeta * (1.0 + 1e-12)) << "t = " << p.t_s;
    EXPECT_LT((out.u - (out.u_tilde + ref.u_r)).norm(), 1e-12);
  }
  EXPECT_GT(inside_w, 1000) << "too few samples inside W to mean anything";
}

TEST(UnicycleTclf, ProposedControllerDecreasesVInsideWOnCircle) {
  check_decrease_inside_W(tclf::CircleTrajectory{}, 4);
}

TEST(UnicycleTclf, ProposedControllerDecreasesVInsideWOnLemniscate) {
  check_decrease_inside_W(test_lemniscate(), 5);
}

TEST(UnicycleTclf, NonNegativeAndZeroAtZero) {
  const tclf::UnicycleTclf tclf_v;
  const tclf::CircleTrajectory circle;
  std::mt19937_64 rng(6);
  for (int i = 0; i < 1000; ++i) {
    const Sample p = random_sample(rng, 30.0);
    EXPECT_GE(tclf::UnicycleTclf::V(p.e, circle.reference(p.t_s)), 0.0);
    EXPECT_GE(tclf_v.Q(p.e), 0.0);
  }
  const Reference<3, 2> ref = circle.reference(1.3);
  const tclf::TclfValues<2> at_zero = tclf_v.evaluate(1.3, Vec<3>::Zero(), ref);
  EXPECT_NEAR(at_zero.V, 0.0, 1e-15);  // h(t, 0) = 0 up to rounding
  EXPECT_NEAR(at_zero.omega1, 0.0, 1e-15);
  EXPECT_LT(at_zero.LgV.norm(), 1e-15);
  EXPECT_EQ(tclf_v.Q(Vec<3>::Zero()), 0.0);
  // Q of (100): 0.25 (e1² + e2² + 0.25 sin² e3).
  const Vec<3> e(1.0, -2.0, 0.5);
  EXPECT_NEAR(tclf_v.Q(e), 0.25 * (1.0 + 4.0 + 0.25 * std::sin(0.5) * std::sin(0.5)), 1e-15);
}

// Reverse-tracking hazard: on the path but facing backwards, V = Q = 0 and L_g̃V = 0, so the
// controller sees "no error" and commands u = u_r, driving the wrong way with the path. Starts
// with |e3| near π must be rejected or re-planned outside the controller.
TEST(UnicycleTclf, VanishesWhenFacingBackwardsOnThePath) {
  const tclf::UnicycleTclf tclf_v;
  const tclf::CircleTrajectory circle;
  for (const double t : {0.0, 2.5, 7.0}) {
    const tclf::TclfValues<2> v = tclf_v.evaluate(t, Vec<3>(0.0, 0.0, kPi), circle.reference(t));
    EXPECT_NEAR(v.V, 0.0, 1e-12);
    EXPECT_LT(v.LgV.norm(), 1e-12);
    EXPECT_NEAR(tclf_v.Q(Vec<3>(0.0, 0.0, kPi)), 0.0, 1e-12);
  }
}

// V ≤ V̄ (Remark 11) wherever |u1r(t)| ≤ sup |u1r|, and V̄(0) = 0.
TEST(UnicycleTclf, VBarBoundsVFromAbove) {
  const tclf::LemniscateTrajectory traj = test_lemniscate();
  const double u1r_sup = 2.5 * 0.35 * std::sqrt(2.0);  // a Ω sqrt(2)
  std::mt19937_64 rng(7);
  for (int i = 0; i < 5000; ++i) {
    const Sample p = random_sample(rng, 30.0);
    const double V = tclf::UnicycleTclf::V(p.e, traj.reference(p.t_s));
    ASSERT_LE(V, tclf::unicycle_v_bar(p.e, u1r_sup) * (1.0 + 1e-12)) << "e = " << p.e.transpose();
  }
  EXPECT_EQ(tclf::unicycle_v_bar(Vec<3>::Zero(), u1r_sup), 0.0);
}

TEST(Unicycle, KinematicsOf81) {
  const tclf::Unicycle robot;
  const Vec<3> x(1.0, 2.0, 0.3);
  EXPECT_EQ(robot.f(x), Vec<3>::Zero());
  const Vec<3> x_dot = tclf::state_derivative(robot, x, Vec<2>(2.0, -0.5));
  EXPECT_NEAR(x_dot(0), 2.0 * std::cos(0.3), 1e-15);
  EXPECT_NEAR(x_dot(1), 2.0 * std::sin(0.3), 1e-15);
  EXPECT_NEAR(x_dot(2), -0.5, 1e-15);
}

}  // namespace
