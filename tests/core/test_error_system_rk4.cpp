// Error system (3)–(5), TCLF helpers and the RK4 integrator.
#include <gtest/gtest.h>

#include <cmath>

#include "tclf/core/all.hpp"
#include "test_systems.hpp"

namespace tclf {
namespace {

// ẋ1 = x2, ẋ2 = −x1 + u: a harmonic oscillator around (u, 0), solvable exactly.
struct Oscillator {
  static constexpr int N = 2;
  static constexpr int M = 1;
  [[nodiscard]] Vec<2> f(const Vec<2>& x) const { return Vec<2>(x(1), -x(0)); }
  [[nodiscard]] Mat<2, 1> g(const Vec<2>& /*x*/) const { return Mat<2, 1>(0.0, 1.0); }
};
static_assert(InputAffineSystem<Oscillator>);

Vec<2> oscillator_exact(const Vec<2>& x0, double u, double t) {
  const Vec<2> d = x0 - Vec<2>(u, 0.0);
  return Vec<2>(u, 0.0) +
         Vec<2>(std::cos(t) * d(0) + std::sin(t) * d(1), -std::sin(t) * d(0) + std::cos(t) * d(1));
}

double integration_error(double dt) {
  const Oscillator sys;
  Vec<2> x(1.0, 0.5);
  const Vec<1> u(0.3);
  const double t_end = 2.0;
  const int steps = static_cast<int>(std::lround(t_end / dt));
  for (int k = 0; k < steps; ++k) {
    x = rk4_step(sys, x, u, dt);
  }
  return (x - oscillator_exact(Vec<2>(1.0, 0.5), 0.3, t_end)).norm();
}

TEST(Rk4, FourthOrderAgainstExactSolution) {
  const double e1 = integration_error(0.1);
  const double e2 = integration_error(0.05);
  const double e3 = integration_error(0.025);
  EXPECT_LT(e1, 1e-5);
  // Halving dt divides the global error by 2^4 = 16.
  EXPECT_NEAR(std::log2(e1 / e2), 4.0, 0.1);
  EXPECT_NEAR(std::log2(e2 / e3), 4.0, 0.1);
}

// Unicycle-like drift-free system: holding u constant, RK4 is exact for the heading.
struct Turning {
  static constexpr int N = 3;
  static constexpr int M = 2;
  [[nodiscard]] Vec<3> f(const Vec<3>& /*x*/) const { return Vec<3>::Zero(); }
  [[nodiscard]] Mat<3, 2> g(const Vec<3>& x) const {
    Mat<3, 2> m;
    m << std::cos(x(2)), 0.0, std::sin(x(2)), 0.0, 0.0, 1.0;
    return m;
  }
};

TEST(ErrorSystem, MatchesDefinition) {
  // f̃ = f(e + x_d) − f(x_d) + [g(e + x_d) − g(x_d)] u_r (4), g̃ = g(e + x_d) (5).
  const Turning sys;
  Reference<3, 2> ref;
  ref.x_d = Vec<3>(1.0, 2.0, 0.3);
  ref.u_r = Vec<2>(0.8, 0.2);
  const Vec<3> e(0.1, -0.2, 0.5);
  const Vec<3> expected_f(0.8 * (std::cos(0.8) - std::cos(0.3)),
                          0.8 * (std::sin(0.8) - std::sin(0.3)), 0.0);  // (84)
  EXPECT_NEAR((f_tilde(sys, ref, e) - expected_f).norm(), 0.0, 1e-15);
  EXPECT_EQ(g_tilde(sys, ref, e), sys.g(Vec<3>(e + ref.x_d)));
  // ė = ẋ − ẋ_d along the true dynamics, for any ũ.
  const Vec<2> u_tilde(0.3, -0.4);
  const Vec<3> x = e + ref.x_d;
  const Vec<3> x_dot = state_derivative(sys, x, Vec<2>(ref.u_r + u_tilde));
  const Vec<3> x_d_dot = state_derivative(sys, ref.x_d, ref.u_r);
  EXPECT_NEAR((f_tilde(sys, ref, e) + g_tilde(sys, ref, e) * u_tilde - (x_dot - x_d_dot)).norm(),
              0.0, 1e-15);
  EXPECT_EQ(tracking_error(x, ref), Vec<3>(x - ref.x_d));
}

TEST(Tclf, ValuesFromGradientGiveTheTimeDerivative) {
  // V̇ = ω1 + L_g̃V·ũ equals the finite-difference derivative of V along the error dynamics.
  const testing::HalfSquareTclf<2> tclf;
  const auto ref = testing::make_reference(tclf.sys, Vec<2>(0.3, -0.2), Vec<2>(0.5, 0.1));
  const Vec<2> e(0.4, 0.7);
  const Vec<2> u_tilde(-0.2, 0.3);
  const auto values = tclf.evaluate(0.0, e, ref);
  const Vec<2> e_dot = f_tilde(tclf.sys, ref, e) + g_tilde(tclf.sys, ref, e) * u_tilde;
  const double h = 1e-6;
  const double fd =
      (0.5 * Vec<2>(e + h * e_dot).squaredNorm() - 0.5 * Vec<2>(e - h * e_dot).squaredNorm()) /
      (2.0 * h);
  EXPECT_NEAR(V_dot(values, u_tilde), fd, 1e-8);
  EXPECT_NEAR(values.omega1, 0.5 * e.squaredNorm(), 1e-15);  // a‖e‖² with a = 0.5
  static_assert(TrackingClf<testing::HalfSquareTclf<2>>);
}

}  // namespace
}  // namespace tclf
