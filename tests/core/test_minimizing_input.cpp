// The minimizing input (Definition 3) against independent references on random cases:
//  M = 2: a search of the boundary by angle around u_r (coarse grid, then golden section), the
//         radial distance by bisection; M = 3: the KKT conditions (40)–(41) plus random
//         admissible competitors.
// Every result must satisfy G(x, u_r + k̄) <= 0 exactly (no tolerance), converged or not.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>
#include <random>

#include "tclf/core/all.hpp"
#include "test_scale.hpp"
#include "test_systems.hpp"

namespace tclf {
namespace {

using testing::radial_boundary;
using testing::random_interior;
using testing::random_unit;

const int kInputCases = test::scaled(10000, 100);

// Boundary point of U(x) in direction θ from the interior point u0 (admissible end).
template <class C>
Vec<2> boundary_at_angle(const C& con, const Vec<C::N>& x, const Vec<2>& u0, double theta) {
  return radial_boundary(con, x, u0, Vec<2>(std::cos(theta), std::sin(theta)));
}

// Independent reference for M = 2: minimise c·p(θ) over the boundary p(θ) by a 16-point grid,
// then golden section on the two neighbouring cells (the function is unimodal on the circle for
// a strictly convex set, so the minimum lies there), refined to 1e-10 rad: the value error is
// then O(1e-20), far below rounding. The radius is found by bisection to 1e-13 relative.
template <class C>
Vec<2> reference_minimizer(const C& con, const Vec<C::N>& x, const Vec<2>& u0, const Vec<2>& c) {
  constexpr int kGrid = 16;
  constexpr double kStep = 2.0 * std::numbers::pi / kGrid;
  auto value = [&](double theta) { return c.dot(boundary_at_angle(con, x, u0, theta)); };
  int best = 0;
  double best_value = value(0.0);
  for (int i = 1; i < kGrid; ++i) {
    const double v = value(i * kStep);
    if (v < best_value) {
      best_value = v;
      best = i;
    }
  }
  const double inv_phi = (std::sqrt(5.0) - 1.0) / 2.0;
  double a = (best - 1) * kStep;
  double b = (best + 1) * kStep;
  double x1 = b - inv_phi * (b - a);
  double x2 = a + inv_phi * (b - a);
  double f1 = value(x1);
  double f2 = value(x2);
  while (b - a > 1e-10) {
    if (f1 < f2) {
      b = x2;
      x2 = x1;
      f2 = f1;
      x1 = b - inv_phi * (b - a);
      f1 = value(x1);
    } else {
      a = x1;
      x1 = x2;
      f1 = f2;
      x2 = a + inv_phi * (b - a);
      f2 = value(x2);
    }
  }
  Vec<2> p = boundary_at_angle(con, x, u0, 0.5 * (a + b));
  // Keep the best point ever seen on the grid too (guards the golden section's last step).
  const Vec<2> grid_point = boundary_at_angle(con, x, u0, best * kStep);
  return c.dot(grid_point) < c.dot(p) ? grid_point : p;
}

struct Case2 {
  Vec<3> x;
  Vec<2> u_r;
  Vec<2> c;
};

template <class C, class StateSampler>
void check_against_angle_search(const C& con, StateSampler sample_x, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> log_scale(-3.0, 3.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  int generic_not_converged = 0;
  double worst_closed = 0.0;
  double worst_generic = 0.0;
  for (int i = 0; i < kInputCases; ++i) {
    const Vec<3> x = sample_x(rng);
    // u_r anywhere inside, including very close to the boundary.
    const double fraction = unit(rng) < 0.1 ? 0.999 : 0.95 * unit(rng);
    const Vec<2> u_r = fraction * radial_boundary(con, x, Vec<2>::Zero(), random_unit<2>(rng));
    const Vec<2> c = std::pow(10.0, log_scale(rng)) * random_unit<2>(rng);

    const Vec<2> u_ref = reference_minimizer(con, x, u_r, c);
    const double ref_descent = -c.dot(Vec<2>(u_ref - u_r));  // −L_g̃V·k̄ > 0 (Lemma 6)
    ASSERT_GT(ref_descent, 0.0);

    const auto result = minimizing_input(con, x, u_r, c);
    const auto generic = minimizing_input_generic(con, x, u_r, c);
    // Zero violations: G <= 0 exactly on the vector the controller would add.
    ASSERT_LE(con.G(x, Vec<2>(u_r + result.k_bar)), 0.0) << "case " << i;
    ASSERT_LE(con.G(x, Vec<2>(u_r + generic.k_bar)), 0.0) << "case " << i;

    const double err_closed = std::abs(c.dot(result.k_bar) + ref_descent) / ref_descent;
    const double err_generic = std::abs(c.dot(generic.k_bar) + ref_descent) / ref_descent;
    worst_closed = std::max(worst_closed, err_closed);
    worst_generic = std::max(worst_generic, err_generic);
    ASSERT_LE(err_closed, 1e-9) << "case " << i << " u_r = " << u_r.transpose()
                                << " c = " << c.transpose();
    ASSERT_LE(err_generic, 1e-9) << "case " << i << " u_r = " << u_r.transpose()
                                 << " c = " << c.transpose();
    if (generic.status != SolverStatus::converged) {
      ++generic_not_converged;
    }
  }
  ::testing::Test::RecordProperty("worst_relative_error_default", std::to_string(worst_closed));
  ::testing::Test::RecordProperty("worst_relative_error_generic", std::to_string(worst_generic));
  // Not converged to 1e-12 is allowed (the result is still optimal to 1e-9 above), but rare.
  EXPECT_LE(generic_not_converged, kInputCases / 100);
}

Vec<3> origin(std::mt19937_64& /*rng*/) { return Vec<3>::Zero(); }

DifferentialDriveGeometry chair_geometry() { return {0.5, 0.135, 12.0}; }

TEST(MinimizingInputM2, Ball) {
  check_against_angle_search(BallConstraint<3, 2>::make(6.0).value(), origin, 11);
}

TEST(MinimizingInputM2, ShiftedBall) {
  check_against_angle_search(ShiftedBallConstraint<3, 2>::make(Vec<2>(0.8, -0.4), 1.5).value(),
                             origin, 12);
}

TEST(MinimizingInputM2, Ellipse) {
  check_against_angle_search(EllipseConstraint<3>::make(1.6, 0.6).value(), origin, 13);
}

TEST(MinimizingInputM2, AsymmetricSpeed) {
  check_against_angle_search(AsymmetricSpeedConstraint<3>::make(1.6, 0.4, 1.0).value(), origin, 14);
}

TEST(MinimizingInputM2, WheelSpeedPNorm) {
  check_against_angle_search(WheelSpeedConstraint<3>::make(chair_geometry(), 16.0).value(), origin,
                             15);
}

TEST(MinimizingInputM2, SpeedScheduled) {
  const auto zone = SpeedScheduledConstraint<3>::make(Vec<2>(1.0, 1.0), 0.8, 1.6, 0.3, 1.2).value();
  check_against_angle_search(
      zone,
      [](std::mt19937_64& rng) {
        std::uniform_real_distribution<double> pos(-1.0, 3.0);
        return Vec<3>(pos(rng), pos(rng), 0.0);
      },
      16);
}

TEST(MinimizingInputM2, IntersectionOfWheelchairLimits) {
  const auto limits = Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>>::make(
                          20.0, AsymmetricSpeedConstraint<3>::make(1.6, 0.4, 3.0).value(),
                          WheelSpeedConstraint<3>::make(chair_geometry(), 16.0).value())
                          .value();
  check_against_angle_search(limits, origin, 17);
}

// M = 3: KKT (40)–(41) at the result, and no admissible competitor does better.
template <class C>
void check_kkt_and_competitors(const C& con, std::uint64_t seed) {
  constexpr int M = C::M;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> log_scale(-3.0, 3.0);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const Vec<C::N> x = Vec<C::N>::Zero();
  for (int i = 0; i < kInputCases; ++i) {
    const Vec<M> u_r = random_interior(con, x, rng, 0.99);
    const Vec<M> c = std::pow(10.0, log_scale(rng)) * random_unit<M>(rng);
    for (const auto& result :
         {minimizing_input(con, x, u_r, c), minimizing_input_generic(con, x, u_r, c)}) {
      const Vec<M> u = u_r + result.k_bar;
      ASSERT_LE(con.G(x, u), 0.0) << "case " << i;    // exactly admissible
      ASSERT_GT(con.G(x, u), -1e-9) << "case " << i;  // on the boundary (Lemma 5)
      const Vec<M> grad = con.grad_u(x, u);
      const double lambda = -c.dot(grad) / grad.squaredNorm();
      ASSERT_GT(lambda, 0.0);                                                  // (41)
      ASSERT_LE((c + lambda * grad).norm(), 1e-8 * c.norm()) << "case " << i;  // (40)
      const double descent = -c.dot(result.k_bar);
      for (int k = 0; k < 8; ++k) {
        const Vec<M> edge = radial_boundary(con, x, u_r, random_unit<M>(rng));
        const double t = k % 2 == 0 ? 1.0 : unit(rng);  // on the boundary, or inside
        const Vec<M> competitor = t == 1.0 ? edge : Vec<M>(u_r + t * (edge - u_r));
        ASSERT_LE(con.G(x, competitor), 0.0);
        ASSERT_GE(c.dot(competitor), c.dot(u) - 1e-9 * descent) << "case " << i;
      }
    }
  }
}

TEST(MinimizingInputM3, Ball) {
  check_kkt_and_competitors(BallConstraint<3, 3>::make(2.0).value(), 21);
}

TEST(MinimizingInputM3, ShiftedBall) {
  check_kkt_and_competitors(ShiftedBallConstraint<3, 3>::make(Vec<3>(0.3, -0.2, 0.5), 1.2).value(),
                            22);
}

TEST(MinimizingInputM3, Ellipsoid) { check_kkt_and_competitors(testing::Ellipsoid3{}, 23); }

TEST(MinimizingInputM3, IntersectionOfTwoBalls) {
  const auto lens = Intersection<ShiftedBallConstraint<3, 3>, ShiftedBallConstraint<3, 3>>::make(
                        30.0, ShiftedBallConstraint<3, 3>::make(Vec<3>(0.4, 0.0, 0.0), 1.0).value(),
                        ShiftedBallConstraint<3, 3>::make(Vec<3>(-0.4, 0.1, 0.0), 1.0).value())
                        .value();
  check_kkt_and_competitors(lens, 24);
}

TEST(MinimizingInput, OneIterationIsStillAdmissible) {
  std::mt19937_64 rng(31);
  const auto limits = Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>>::make(
                          20.0, AsymmetricSpeedConstraint<3>::make(1.6, 0.4, 3.0).value(),
                          WheelSpeedConstraint<3>::make(chair_geometry(), 16.0).value())
                          .value();
  const Vec<3> x = Vec<3>::Zero();
  SolverOptions options;
  options.max_iterations = 1;
  SolverOptions zero_options;
  zero_options.max_iterations = 0;
  int not_converged = 0;
  for (int i = 0; i < kInputCases; ++i) {
    const Vec<2> u_r = random_interior(limits, x, rng, 0.999);
    const Vec<2> c = random_unit<2>(rng);
    const auto one = minimizing_input(limits, x, u_r, c, options);
    const auto none = minimizing_input(limits, x, u_r, c, zero_options);
    ASSERT_LE(limits.G(x, Vec<2>(u_r + one.k_bar)), 0.0);
    ASSERT_LE(limits.G(x, Vec<2>(u_r + none.k_bar)), 0.0);
    ASSERT_LE(one.iterations, 1);
    ASSERT_EQ(none.iterations, 0);
    ASSERT_LT(c.dot(one.k_bar), 0.0);  // still a descent direction (Lemma 6)
    not_converged += one.status == SolverStatus::max_iterations ? 1 : 0;
  }
  EXPECT_GT(not_converged, 0);  // the bound really was hit
}

// The warm start is only a starting point: from the previous minimiser the solve takes at most
// one Newton step, and from a stale or foreign point (accepted because ĉ matches) the result is
// still the minimiser, admissible.
TEST(MinimizingInput, WarmStartIsUsedAndCannotSpoilTheResult) {
  std::mt19937_64 rng(41);
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  const auto limits = Intersection<AsymmetricSpeedConstraint<3>, WheelSpeedConstraint<3>>::make(
                          20.0, AsymmetricSpeedConstraint<3>::make(1.6, 0.4, 3.0).value(),
                          WheelSpeedConstraint<3>::make(chair_geometry(), 16.0).value())
                          .value();
  const Vec<3> x = Vec<3>::Zero();
  int cold_iterations = 0;
  for (int i = 0; i < kInputCases; ++i) {
    const Vec<2> u_r = random_interior(limits, x, rng, 0.99);
    const Vec<2> c = random_unit<2>(rng);
    SolverWarmStart<2> warm;
    const auto cold = minimizing_input(limits, x, u_r, c, {}, &warm);
    ASSERT_EQ(cold.status, SolverStatus::converged) << "case " << i;
    ASSERT_TRUE(warm.valid);
    cold_iterations += cold.iterations;
    // Same problem again: starts at the minimiser.
    const auto again = minimizing_input(limits, x, u_r, c, {}, &warm);
    ASSERT_LE(again.iterations, 1) << "case " << i;
    ASSERT_LE(std::abs(c.dot(again.k_bar) - c.dot(cold.k_bar)), 1e-12) << "case " << i;
    // A foreign point with a matching ĉ: accepted as the start, must not matter.
    warm.u_star = Vec<2>(3.0 * unit(rng), 6.0 * unit(rng));
    warm.c_unit = c;
    warm.valid = true;
    const auto foreign = minimizing_input(limits, x, u_r, c, {}, &warm);
    ASSERT_LE(limits.G(x, Vec<2>(u_r + foreign.k_bar)), 0.0) << "case " << i;
    const double descent = -c.dot(cold.k_bar);
    ASSERT_LE(std::abs(c.dot(foreign.k_bar) + descent), 1e-9 * descent) << "case " << i;
  }
  EXPECT_GT(cold_iterations, kInputCases);  // so "at most one" above is the warm start's doing
}

TEST(MinimizingInput, ZeroGradientGivesZero) {
  const auto ellipse = EllipseConstraint<3>::make(1.0, 1.0).value();
  const auto k = minimizing_input(ellipse, Vec<3>::Zero(), Vec<2>(0.2, 0.1), Vec<2>::Zero());
  EXPECT_EQ(k.status, SolverStatus::zero_gradient);
  EXPECT_EQ(k.k_bar, Vec<2>::Zero());  // Definition 3
  const auto bad =
      minimizing_input(ellipse, Vec<3>::Zero(), Vec<2>(0.2, 0.1), Vec<2>(std::nan(""), 1.0));
  EXPECT_EQ(bad.status, SolverStatus::zero_gradient);
  EXPECT_EQ(bad.k_bar, Vec<2>::Zero());
  EXPECT_EQ(to_string(SolverStatus::max_iterations), "max_iterations");
}

TEST(MinimizingInput, ReferenceInputOutsideUStillGivesAdmissibleCommand) {
  // Assumption 2 violated (u_r outside U): the result is still admissible, from u = 0 (H2).
  const auto ellipse = EllipseConstraint<3>::make(1.0, 1.0).value();
  const auto limits = Intersection<EllipseConstraint<3>, EllipseConstraint<3>>::make(
                          20.0, ellipse, EllipseConstraint<3>::make(2.0, 0.5).value())
                          .value();
  const Vec<2> u_r(3.0, -2.0);
  const Vec<2> c(0.3, 1.0);
  const auto closed = minimizing_input(ellipse, Vec<3>::Zero(), u_r, c);
  const auto generic = minimizing_input(limits, Vec<3>::Zero(), u_r, c);
  EXPECT_LE(ellipse.G(Vec<3>::Zero(), Vec<2>(u_r + closed.k_bar)), 0.0);
  EXPECT_LE(limits.G(Vec<3>::Zero(), Vec<2>(u_r + generic.k_bar)), 0.0);
}

}  // namespace
}  // namespace tclf
