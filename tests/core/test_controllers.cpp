// Controllers on small test systems (tests/core/test_systems.hpp): the proposed controller's
// command is admissible everywhere (also far outside W), μ in [0, 1], V̇ <= −Q where the
// condition of Definition 4 holds; the Sontag formula; scaled Sontag lands in U; the
// norm-constrained controller keeps ‖u‖ <= β; bad input gives a stop command.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "tclf/core/all.hpp"
#include "test_scale.hpp"
#include "test_systems.hpp"

namespace tclf {
namespace {

using testing::DriftIntegrator;
using testing::HalfSquareTclf;
using testing::make_reference;
using testing::random_interior;
using testing::random_unit;

const int kCases = test::scaled(20000, 200);

// Random state at a random distance from the reference, from 1e-4 up to 1e4 (far outside W).
template <int K>
Vec<K> random_error(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> log_distance(-4.0, 4.0);
  return std::pow(10.0, log_distance(rng)) * random_unit<K>(rng);
}

template <class C, int K>
void check_proposed(const C& con, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  const HalfSquareTclf<K> tclf;
  const ProposedController controller(tclf, con);
  static_assert(Controller<decltype(controller)>);
  int inside_w_condition = 0;
  for (int i = 0; i < kCases; ++i) {
    std::uniform_real_distribution<double> pos(-2.0, 2.0);
    Vec<K> x_d;
    for (int j = 0; j < K; ++j) {
      x_d(j) = pos(rng);
    }
    const Vec<K> u_r = random_interior(con, x_d, rng, 0.8);  // Assumption 2
    const Reference<K, K> ref = make_reference(tclf.sys, x_d, u_r);
    const Vec<K> e = random_error<K>(rng);
    const Vec<K> x = x_d + e;
    const auto out = controller.compute(0.0, x, ref);

    ASSERT_LE(con.G(x, out.u), 0.0) << "case " << i << " e = " << e.transpose();
    ASSERT_GE(out.diag.mu, 0.0);
    ASSERT_LE(out.diag.mu, 1.0);
    ASSERT_EQ(out.u_tilde, Vec<K>(out.u - u_r));

    const TclfValues<K> values = tclf.evaluate(0.0, e, ref);
    const double Q = tclf.Q(e);
    const auto k = minimizing_input(con, x, u_r, values.LgV);
    if (values.omega1 + values.LgV.dot(k.k_bar) < -Q) {  // e in W's condition (Definition 4)
      ++inside_w_condition;
      const double v_dot = V_dot(values, out.u_tilde);
      const double scale = std::abs(values.omega1) + Q + std::abs(values.LgV.dot(k.k_bar));
      ASSERT_LE(v_dot, -Q + 1e-12 * scale) << "case " << i;  // Lemma 12
    }
  }
  EXPECT_GT(inside_w_condition, kCases / 10);
}

TEST(ProposedController, AdmissibleEverywhereClosedForm2D) {
  check_proposed<EllipseConstraint<2>, 2>(EllipseConstraint<2>::make(1.5, 0.7).value(), 1);
}

TEST(ProposedController, AdmissibleEverywhereGenericSolver2D) {
  const auto limits = Intersection<AsymmetricSpeedConstraint<2>, WheelSpeedConstraint<2>>::make(
                          20.0, AsymmetricSpeedConstraint<2>::make(1.6, 0.4, 3.0).value(),
                          WheelSpeedConstraint<2>::make({0.5, 0.135, 12.0}, 16.0).value())
                          .value();
  check_proposed<decltype(limits), 2>(limits, 2);
}

TEST(ProposedController, AdmissibleEverywhere3D) {
  check_proposed<BallConstraint<3, 3>, 3>(BallConstraint<3, 3>::make(2.0).value(), 3);
  check_proposed<testing::Ellipsoid3, 3>(testing::Ellipsoid3{}, 4);
}

TEST(ProposedController, ScalingFunctionMatchesPaper) {
  // μ = (P + |P| + C)/(2 + C) (62) with P from (63), C = ‖L_g̃V‖², clamped to [0, 1].
  const HalfSquareTclf<2> tclf;
  const auto ball = BallConstraint<2, 2>::make(2.0).value();
  const ProposedController controller(tclf, ball);
  const auto ref = make_reference(tclf.sys, Vec<2>(0.1, 0.2), Vec<2>(0.3, -0.1));
  const Vec<2> e(0.4, -0.3);
  const auto out = controller.compute(0.0, Vec<2>(ref.x_d + e), ref);
  const auto values = tclf.evaluate(0.0, e, ref);
  const Vec<2> k_bar = -2.0 * values.LgV.normalized() - ref.u_r;  // (97)
  const double P = (values.omega1 + tclf.Q(e)) / (-values.LgV.dot(k_bar));
  const double C = values.LgV.squaredNorm();
  const double mu = (P + std::abs(P) + C) / (2.0 + C);
  ASSERT_LT(mu, 1.0);
  EXPECT_NEAR(out.diag.P, P, 1e-12);
  EXPECT_NEAR(out.diag.mu, mu, 1e-12);
  EXPECT_NEAR((out.u_tilde - mu * k_bar).norm(), 0.0, 1e-12);
  EXPECT_EQ(out.diag.solver_status, SolverStatus::closed_form);
  // c_gain scales C.
  const ProposedController doubled(tclf, ball, ProposedParams{.c_gain = 2.0});
  const double mu2 = (P + std::abs(P) + 2.0 * C) / (2.0 + 2.0 * C);
  EXPECT_NEAR(doubled.compute(0.0, Vec<2>(ref.x_d + e), ref).diag.mu, mu2, 1e-12);
}

TEST(ProposedController, OnTheReferenceCommandsTheReference) {
  const HalfSquareTclf<2> tclf;
  const ProposedController controller(tclf, EllipseConstraint<2>::make(1.0, 1.0).value());
  const auto ref = make_reference(tclf.sys, Vec<2>(0.5, 0.5), Vec<2>(0.3, 0.2));
  const auto out = controller.compute(0.0, ref.x_d, ref);  // e = 0: L_g̃V = 0
  EXPECT_EQ(out.u, ref.u_r);
  EXPECT_EQ(out.diag.mu, 0.0);
  EXPECT_EQ(out.diag.solver_status, SolverStatus::zero_gradient);
}

TEST(ProposedController, NonFiniteInputGivesStop) {
  const HalfSquareTclf<2> tclf;
  const auto ellipse = EllipseConstraint<2>::make(1.0, 1.0).value();
  const ProposedController controller(tclf, ellipse);
  auto ref = make_reference(tclf.sys, Vec<2>(0.5, 0.5), Vec<2>(0.3, 0.2));
  const double nan = std::nan("");
  EXPECT_EQ(controller.compute(0.0, Vec<2>(nan, 0.0), ref).u, Vec<2>::Zero());
  EXPECT_EQ(controller.compute(INFINITY, Vec<2>(0.0, 0.0), ref).u, Vec<2>::Zero());
  ref.u_r(1) = nan;
  const auto out = controller.compute(0.0, Vec<2>(0.0, 0.0), ref);
  EXPECT_EQ(out.u, Vec<2>::Zero());
  EXPECT_LE(ellipse.G(Vec<2>::Zero(), out.u), 0.0);  // (H2)
}

TEST(ProposedController, ReferenceOutsideUStillAdmissible) {
  // Assumption 2 broken by a bad plan: the command is still pulled into U.
  const HalfSquareTclf<2> tclf;
  const auto ellipse = EllipseConstraint<2>::make(1.0, 1.0).value();
  const ProposedController controller(tclf, ellipse);
  const auto ref = make_reference(tclf.sys, Vec<2>(0.5, 0.5), Vec<2>(3.0, 0.0));
  for (const Vec<2>& x : {Vec<2>(0.5, 0.5), Vec<2>(0.7, 0.1), Vec<2>(-4.0, 3.0)}) {
    const auto out = controller.compute(0.0, x, ref);
    EXPECT_LE(ellipse.G(x, out.u), 0.0);
  }
}

TEST(SontagController, MatchesFormula) {
  std::mt19937_64 rng(5);
  const HalfSquareTclf<3> tclf;
  const SontagController controller(tclf);
  for (int i = 0; i < 1000; ++i) {
    const auto ref = make_reference(tclf.sys, random_unit<3>(rng), random_unit<3>(rng));
    const Vec<3> e = random_error<3>(rng);
    const auto out = controller.compute(0.0, Vec<3>(ref.x_d + e), ref);
    const auto values = tclf.evaluate(0.0, e, ref);
    const double l2 = values.LgV.squaredNorm();
    const double p1 =
        (values.omega1 + std::sqrt(values.omega1 * values.omega1 + l2 * l2)) / l2;  // (11)
    const Vec<3> expected = -p1 * values.LgV;                                       // (10)
    ASSERT_NEAR((out.u_tilde - expected).norm(), 0.0, 1e-12 * expected.norm());
    // Sontag's formula gives V̇ = −√(ω1² + ‖L_g̃V‖⁴).
    ASSERT_NEAR(V_dot(values, out.u_tilde), -std::hypot(values.omega1, l2),
                1e-10 * std::hypot(values.omega1, l2));
  }
  // ω1 < 0 with tiny L_g̃V: the stable form avoids cancellation.
  EXPECT_NEAR(detail::sontag_p1(-1.0, 1e-9), 1e-9 / 2.0, 1e-22);
  EXPECT_EQ(detail::sontag_p1(1.0, 0.0), 0.0);
}

TEST(ScaledSontagController, LandsInU) {
  std::mt19937_64 rng(6);
  const HalfSquareTclf<2> tclf;
  const auto ellipse = EllipseConstraint<2>::make(1.0, 0.6).value();
  const ScaledSontagController controller(tclf, ellipse);
  const SontagController sontag(tclf);
  int scaled = 0;
  for (int i = 0; i < kCases; ++i) {
    const Vec<2> x_d = random_unit<2>(rng);
    const auto ref = make_reference(tclf.sys, x_d, random_interior(ellipse, x_d, rng, 0.8));
    const Vec<2> x = x_d + random_error<2>(rng);
    const auto out = controller.compute(0.0, x, ref);
    const auto raw = sontag.compute(0.0, x, ref);
    ASSERT_LE(ellipse.G(x, out.u), 0.0);
    ASSERT_GE(out.diag.mu, 0.0);
    ASSERT_LE(out.diag.mu, 1.0);
    if (ellipse.G(x, raw.u) <= 0.0) {
      ASSERT_EQ(out.u, raw.u);  // untouched when already admissible
    } else {
      ++scaled;
      ASSERT_GT(ellipse.G(x, Vec<2>(ref.u_r + 1.001 * out.u_tilde)), 0.0);  // on the boundary
    }
  }
  EXPECT_GT(scaled, kCases / 10);
}

TEST(NormConstrainedController, KeepsBetaAndMatchesPaper) {
  std::mt19937_64 rng(7);
  const HalfSquareTclf<2> tclf;
  const double beta = 2.0;
  const NormConstrainedController controller(tclf, beta);
  for (int i = 0; i < kCases; ++i) {
    const auto ref =
        make_reference(tclf.sys, random_unit<2>(rng), Vec<2>(1.5 * random_unit<2>(rng)));
    const Vec<2> e = random_error<2>(rng);
    const auto out = controller.compute(0.0, Vec<2>(ref.x_d + e), ref);
    ASSERT_LE(out.u.squaredNorm(), beta * beta);
    ASSERT_GE(out.diag.mu, 0.0);
    ASSERT_LE(out.diag.mu, 1.0);
    // (102)–(103).
    const auto values = tclf.evaluate(0.0, e, ref);
    const double margin = beta - ref.u_r.norm();
    const double P2 = (values.omega1 + tclf.Q(e)) / (margin * values.LgV.norm());
    const double C = values.LgV.squaredNorm();
    const double mu2 = std::clamp((P2 + std::abs(P2) + C) / (2.0 + C), 0.0, 1.0);
    const Vec<2> expected = -mu2 * margin * values.LgV.normalized();
    ASSERT_NEAR((out.u_tilde - expected).norm(), 0.0, 1e-9 * std::max(1.0, expected.norm()));
  }
}

TEST(ProposedController, ClosedLoopConvergesInsideTheLimits) {
  // From inside W, tracking a moving reference of ẋ = a x + u under the ellipse.
  HalfSquareTclf<2> tclf;
  tclf.q = 0.5;  // V̇ <= −Q = −V inside W (Lemma 12)
  const auto ellipse = EllipseConstraint<2>::make(1.5, 1.5).value();
  const ProposedController controller(tclf, ellipse);
  const DriftIntegrator<2> sys;
  // x_d(t) = (cos t, sin t)·0.5: u_r = ẋ_d − a x_d.
  auto reference = [&](double t) {
    Reference<2, 2> ref;
    ref.x_d = 0.5 * Vec<2>(std::cos(t), std::sin(t));
    ref.x_d_dot = 0.5 * Vec<2>(-std::sin(t), std::cos(t));
    ref.u_r = ref.x_d_dot - sys.a * ref.x_d;
    return ref;
  };
  Vec<2> x(1.2, -0.3);
  const double dt = 1e-3;
  double v_start = 0.0;
  for (int k = 0; k < 10000; ++k) {
    const double t = k * dt;
    const auto ref = reference(t);
    const auto out = controller.compute(t, x, ref);
    ASSERT_LE(ellipse.G(x, out.u), 0.0);
    if (k == 0) {
      v_start = out.diag.V;
    }
    x = rk4_step(sys, x, out.u, dt);
  }
  const Vec<2> e_end = x - reference(10.0).x_d;
  // V(10) <= V(0) e^(−10) if the whole run stays in W; allow for the sampling.
  EXPECT_LT(0.5 * e_end.squaredNorm(), 1.1 * std::exp(-10.0) * v_start);
}

}  // namespace
}  // namespace tclf
