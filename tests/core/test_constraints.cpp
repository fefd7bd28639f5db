// Constraint types: G and grad_u against finite differences, analytic Hessians, closed forms
// against the generic solver, inner approximations inside the true sets, parameter checks.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tclf/core/all.hpp"
#include "test_scale.hpp"
#include "test_systems.hpp"

namespace tclf {
namespace {

using testing::random_interior;
using testing::random_unit;

const int kSamples = test::scaled(2000, 100);
// Points of the two uniform sweeps (the EXPECT_GT bounds below are fractions of it).
const int kSweep = test::scaled(100000, 5000);

template <class C>
void expect_gradient_matches_finite_differences(const C& con, const Vec<C::N>& x,
                                                std::mt19937_64& rng, double box) {
  std::uniform_real_distribution<double> uniform(-box, box);
  for (int sample = 0; sample < kSamples; ++sample) {
    Vec<C::M> u;
    for (int i = 0; i < C::M; ++i) {
      u(i) = uniform(rng);
    }
    if (u.norm() < 1e-3 * box) {
      continue;  // the p-norm has its only kink at 0
    }
    const Vec<C::M> grad = con.grad_u(x, u);
    for (int i = 0; i < C::M; ++i) {
      const double h = 1e-6 * std::max(1.0, std::abs(u(i)));
      Vec<C::M> up = u;
      Vec<C::M> down = u;
      up(i) += h;
      down(i) -= h;
      const double fd = (con.G(x, up) - con.G(x, down)) / (2.0 * h);
      ASSERT_NEAR(grad(i), fd, 1e-5 * std::max(1.0, std::abs(fd))) << "u = " << u.transpose();
    }
    if constexpr (HasAnalyticHessian<C>) {
      const Mat<C::M, C::M> hess = con.hessian_u(x, u);
      for (int j = 0; j < C::M; ++j) {
        const double h = 1e-6 * std::max(1.0, std::abs(u(j)));
        Vec<C::M> up = u;
        Vec<C::M> down = u;
        up(j) += h;
        down(j) -= h;
        const Vec<C::M> fd = (con.grad_u(x, up) - con.grad_u(x, down)) / (2.0 * h);
        for (int i = 0; i < C::M; ++i) {
          ASSERT_NEAR(hess(i, j), fd(i), 1e-4 * std::max(1.0, std::abs(fd(i))))
              << "u = " << u.transpose();
        }
      }
    }
  }
}

// Closed form and generic KKT solver agree on the optimal value (and the point, where the set
// is not nearly flat).
template <class C>
void expect_closed_form_matches_generic(const C& con, const Vec<C::N>& x, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> log_scale(-3.0, 3.0);
  for (int sample = 0; sample < kSamples; ++sample) {
    const Vec<C::M> u_r = random_interior(con, x, rng);
    const Vec<C::M> c = std::pow(10.0, log_scale(rng)) * random_unit<C::M>(rng);
    const auto closed = minimizing_input(con, x, u_r, c);
    const auto generic = minimizing_input_generic(con, x, u_r, c);
    ASSERT_EQ(closed.status, SolverStatus::closed_form);
    const double reference = -c.dot(closed.k_bar);  // > 0 by Lemma 6
    ASSERT_GT(reference, 0.0);
    ASSERT_NEAR(c.dot(generic.k_bar), c.dot(closed.k_bar), 1e-9 * reference)
        << "u_r = " << u_r.transpose() << " c = " << c.transpose();
  }
}

TEST(BallConstraint, GradientAndClosedForm) {
  std::mt19937_64 rng(1);
  const auto ball = BallConstraint<2, 2>::make(6.0).value();
  const Vec<2> x = Vec<2>::Zero();
  expect_gradient_matches_finite_differences(ball, x, rng, 8.0);
  expect_closed_form_matches_generic(ball, x, rng);
  // (43): −β c/‖c‖.
  const Vec<2> u = ball.minimize_linear(x, Vec<2>(3.0, 4.0));
  EXPECT_NEAR(u(0), -3.6, 1e-15);
  EXPECT_NEAR(u(1), -4.8, 1e-15);
  const auto ball3 = BallConstraint<3, 3>::make(2.0).value();
  expect_gradient_matches_finite_differences(ball3, Vec<3>::Zero(), rng, 3.0);
  expect_closed_form_matches_generic(ball3, Vec<3>::Zero(), rng);
}

TEST(ShiftedBallConstraint, GradientAndClosedForm) {
  std::mt19937_64 rng(2);
  const auto ball = ShiftedBallConstraint<2, 2>::make(Vec<2>(1.0, -0.5), 2.0).value();
  const Vec<2> x = Vec<2>::Zero();
  expect_gradient_matches_finite_differences(ball, x, rng, 4.0);
  expect_closed_form_matches_generic(ball, x, rng);
  const auto ball3 = ShiftedBallConstraint<3, 3>::make(Vec<3>(0.3, 0.2, -0.4), 1.0).value();
  expect_closed_form_matches_generic(ball3, Vec<3>::Zero(), rng);
}

TEST(ShiftedBallConstraint, RejectsCentreOutsideBall) {
  const auto bad = ShiftedBallConstraint<2, 2>::make(Vec<2>(3.0, 0.0), 2.0);
  ASSERT_FALSE(bad.has_value());
  EXPECT_EQ(bad.error().code, ErrorCode::assumption_violated);
  EXPECT_NE(bad.error().message().find("H2"), std::string_view::npos);
  EXPECT_FALSE((BallConstraint<2, 2>::make(-1.0).has_value()));
  EXPECT_FALSE((BallConstraint<2, 2>::make(std::nan("")).has_value()));
}

TEST(EllipseConstraint, GradientAndClosedForm) {
  std::mt19937_64 rng(3);
  const auto ellipse = EllipseConstraint<3>::make(1.2, 0.8).value();
  const Vec<3> x = Vec<3>::Zero();
  expect_gradient_matches_finite_differences(ellipse, x, rng, 2.0);
  expect_closed_form_matches_generic(ellipse, x, rng);
  EXPECT_NEAR(ellipse.G(x, Vec<2>(1.2, 0.0)), 0.0, 1e-15);
  EXPECT_NEAR(ellipse.G(x, Vec<2>(0.0, -0.8)), 0.0, 1e-15);
  // Pure forward demand: the minimiser drives straight at full speed.
  const Vec<2> u = ellipse.minimize_linear(x, Vec<2>(-1.0, 0.0));
  EXPECT_NEAR(u(0), 1.2, 1e-15);
  EXPECT_NEAR(u(1), 0.0, 1e-15);
  EXPECT_FALSE(EllipseConstraint<3>::make(1.0, 0.0).has_value());
}

TEST(AsymmetricSpeedConstraint, LimitsAndSigns) {
  std::mt19937_64 rng(4);
  const auto asym = AsymmetricSpeedConstraint<3>::make(1.6, 0.5, 1.0).value();
  const Vec<3> x = Vec<3>::Zero();
  EXPECT_DOUBLE_EQ(asym.b(), 0.55);
  EXPECT_DOUBLE_EQ(asym.half_width(), 1.05);
  // The ω = 0 section is exactly [−v_rev, v_fwd].
  EXPECT_NEAR(asym.G(x, Vec<2>(1.6, 0.0)), 0.0, 1e-15);
  EXPECT_NEAR(asym.G(x, Vec<2>(-0.5, 0.0)), 0.0, 1e-15);
  EXPECT_GT(asym.G(x, Vec<2>(1.61, 0.0)), 0.0);
  EXPECT_GT(asym.G(x, Vec<2>(-0.51, 0.0)), 0.0);
  EXPECT_LT(asym.G(x, Vec<2>::Zero()), 0.0);  // (H2)
  // Forward and reverse demands reach the two limits.
  const Vec<2> fwd = asym.minimize_linear(x, Vec<2>(-1.0, 0.0));
  const Vec<2> rev = asym.minimize_linear(x, Vec<2>(1.0, 0.0));
  EXPECT_NEAR(fwd(0), 1.6, 1e-14);
  EXPECT_NEAR(rev(0), -0.5, 1e-14);
  expect_gradient_matches_finite_differences(asym, x, rng, 2.0);
  expect_closed_form_matches_generic(asym, x, rng);
  const auto bad = AsymmetricSpeedConstraint<3>::make(1.0, -0.2, 1.0);
  ASSERT_FALSE(bad.has_value());
  EXPECT_NE(bad.error().message().find("v_rev"), std::string_view::npos);
}

TEST(SpeedScheduledConstraint, LimitDependsOnState) {
  std::mt19937_64 rng(5);
  const auto zone = SpeedScheduledConstraint<3>::make(Vec<2>(2.0, 1.0), 0.5, 1.5, 0.3, 1.0).value();
  const Vec<3> at_zone(2.0, 1.0, 0.0);
  const Vec<3> far(20.0, 1.0, 0.0);
  EXPECT_NEAR(zone.v_max_mps(at_zone), 0.3, 1e-15);
  EXPECT_NEAR(zone.v_max_mps(far), 1.5, 1e-12);
  EXPECT_GT(zone.G(at_zone, Vec<2>(0.5, 0.0)), 0.0);
  EXPECT_LT(zone.G(far, Vec<2>(0.5, 0.0)), 0.0);
  std::uniform_real_distribution<double> position(0.0, 4.0);
  for (int i = 0; i < 20; ++i) {
    const Vec<3> x(position(rng), position(rng), 0.0);
    expect_gradient_matches_finite_differences(zone, x, rng, 2.0);
  }
  expect_closed_form_matches_generic(zone, Vec<3>(2.2, 1.1, 0.0), rng);
  // Continuity in x (H1): the limit changes smoothly.
  EXPECT_NEAR(zone.v_max_mps(Vec<3>(2.0 + 1e-7, 1.0, 0.0)), 0.3, 1e-9);
  EXPECT_FALSE(SpeedScheduledConstraint<3>::make(Vec<2>::Zero(), 1.0, 0.3, 1.5, 1.0).has_value());
}

DifferentialDriveGeometry wheelchair() { return {0.5, 0.135, 12.0}; }

TEST(WheelSpeedConstraint, GradientHessianAndClosedForm) {
  std::mt19937_64 rng(6);
  for (double p : {2.0, 4.0, 16.0}) {
    const auto wheel = WheelSpeedConstraint<3>::make(wheelchair(), p).value();
    const Vec<3> x = Vec<3>::Zero();
    expect_gradient_matches_finite_differences(wheel, x, rng, 3.0);
    expect_closed_form_matches_generic(wheel, x, rng);
  }
}

TEST(WheelSpeedConstraint, InsideTheDiamondWithTheDocumentedLoss) {
  std::mt19937_64 rng(7);
  const auto wheel = WheelSpeedConstraint<3>::make(wheelchair(), 16.0).value();
  const WheelSpeedDiamond<3> diamond{wheelchair()};
  const Vec<3> x = Vec<3>::Zero();
  const double s = wheelchair().rim_speed_max_mps();
  const double omega_edge = s / (0.5 * wheelchair().track_width_m);
  std::uniform_real_distribution<double> v(-1.2 * s, 1.2 * s);
  std::uniform_real_distribution<double> w(-1.2 * omega_edge, 1.2 * omega_edge);
  int inside = 0;
  for (int i = 0; i < kSweep; ++i) {
    const Vec<2> u(v(rng), w(rng));
    if (wheel.G(x, u) <= 0.0) {
      ++inside;
      ASSERT_LE(diamond.G(x, u), 0.0) << u.transpose();
    }
  }
  EXPECT_GT(inside, kSweep / 10);
  // Straight driving and turning on the spot: 2^(−1/p) of the true limit.
  const double factor = std::pow(2.0, -1.0 / 16.0);
  EXPECT_NEAR(factor, 0.958, 1e-3);
  EXPECT_NEAR(wheel.G(x, Vec<2>(factor * s, 0.0)), 0.0, 1e-14);
  EXPECT_NEAR(wheel.G(x, Vec<2>(0.0, factor * omega_edge)), 0.0, 1e-14);
  EXPECT_NEAR(diamond.G(x, Vec<2>(s, 0.0)), 0.0, 1e-15);
  // One wheel at its limit, the other at rest: exact there.
  EXPECT_NEAR(wheel.G(x, Vec<2>(0.5 * s, 0.5 * omega_edge)), 0.0, 1e-14);
  // Overflow safety.
  EXPECT_TRUE(std::isfinite(wheel.G(x, Vec<2>(1e300, -1e300))));
  EXPECT_FALSE(WheelSpeedConstraint<3>::make(wheelchair(), 1.5).has_value());
  EXPECT_FALSE(WheelSpeedConstraint<3>::make({0.5, 0.0, 1.0}).has_value());
}

TEST(Intersection, InsideEveryMemberAndSmooth) {
  std::mt19937_64 rng(8);
  const auto asym = AsymmetricSpeedConstraint<3>::make(1.6, 0.5, 1.2).value();
  const auto wheel = WheelSpeedConstraint<3>::make(wheelchair(), 16.0).value();
  const auto zone = SpeedScheduledConstraint<3>::make(Vec<2>(1.0, 0.0), 1.0, 2.0, 0.4, 2.0).value();
  const auto both = Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>,
                                 SpeedScheduledConstraint<3>>::make(20.0, asym, wheel, zone)
                        .value();
  EXPECT_NEAR(both.max_conservatism(), std::log(3.0) / 20.0, 1e-15);
  std::uniform_real_distribution<double> v(-2.0, 2.0);
  std::uniform_real_distribution<double> w(-7.0, 7.0);
  std::uniform_real_distribution<double> pos(-1.0, 3.0);
  int inside = 0;
  for (int i = 0; i < kSweep; ++i) {
    const Vec<3> x(pos(rng), pos(rng), 0.0);
    const Vec<2> u(v(rng), w(rng));
    const double g = both.G(x, u);
    const double g_max = std::max({asym.G(x, u), wheel.G(x, u), zone.G(x, u)});
    ASSERT_GE(g, g_max - 1e-15);
    ASSERT_LE(g, g_max + both.max_conservatism() + 1e-15);
    if (g <= 0.0) {
      ++inside;
      ASSERT_LE(asym.G(x, u), 0.0);
      ASSERT_LE(wheel.G(x, u), 0.0);
      ASSERT_LE(zone.G(x, u), 0.0);
    }
  }
  EXPECT_GT(inside, kSweep / 20);
  expect_gradient_matches_finite_differences(both, Vec<3>(0.7, 0.2, 0.0), rng, 2.0);
  EXPECT_FALSE(HasClosedFormMinimizer<decltype(both)>);
  EXPECT_FALSE((Intersection<EllipseConstraint<3>, EllipseConstraint<3>>::make(
                    0.0, EllipseConstraint<3>{}, EllipseConstraint<3>{})
                    .has_value()));
}

TEST(TransformedConstraint, ShiftsByTheReference) {
  // (27): G̃(t,e,ũ) = G(e + x_d, ũ + u_r).
  const auto zone = SpeedScheduledConstraint<3>::make(Vec<2>(1.0, 0.0), 1.0, 2.0, 0.4, 2.0).value();
  Reference<3, 2> ref;
  ref.x_d = Vec<3>(0.5, 0.1, 0.3);
  ref.u_r = Vec<2>(0.2, -0.1);
  const Vec<3> e(0.3, -0.2, 0.1);
  const Vec<2> u_tilde(0.4, 0.3);
  const double expected = zone.G(Vec<3>(e + ref.x_d), Vec<2>(u_tilde + ref.u_r));
  EXPECT_EQ(G_tilde(zone, ref, e, u_tilde), expected);
  EXPECT_EQ(transformed(zone, ref, e).G(u_tilde), expected);
  EXPECT_EQ(grad_u_tilde(zone, ref, e, u_tilde),
            zone.grad_u(Vec<3>(e + ref.x_d), Vec<2>(u_tilde + ref.u_r)));
  EXPECT_LT(G_tilde(zone, ref, e, Vec<2>::Zero()), 0.0);  // (H2'): ũ = 0 is interior
}

}  // namespace
}  // namespace tclf
