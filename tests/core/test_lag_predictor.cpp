// MotorLagPredictor (lag_predictor.hpp): the first-order drive model against its exact solution,
// and the prediction x̂(t + τ) against an independent fine simulation of the unicycle (81) behind
// a first-order lag; off means untouched.
#include <gtest/gtest.h>

#include <cmath>

#include "tclf/core/controllers/lag_predictor.hpp"

namespace {

using tclf::MotorLagPredictor;
using tclf::Vec;

// The unicycle (81) behind the lag u̇_a = (u − u_a)/τ, explicit Euler at 1 µs: independent of the
// predictor's closed-form speed and RK4.
Vec<3> simulate(Vec<3> x, Vec<2> u_actual, const Vec<2>& u_hold, double tau_s, double horizon_s) {
  constexpr double kDt = 1e-6;
  const auto steps = static_cast<int>(std::lround(horizon_s / kDt));
  for (int i = 0; i < steps; ++i) {
    x += kDt * Vec<3>(u_actual(0) * std::cos(x(2)), u_actual(0) * std::sin(x(2)), u_actual(1));
    u_actual += kDt * (u_hold - u_actual) / tau_s;
  }
  return x;
}

TEST(MotorLagPredictor, OffLeavesTheStateAndFollowsTheCommand) {
  for (const double lag : {0.0, -0.1, std::nan("")}) {
    MotorLagPredictor p(lag);
    EXPECT_FALSE(p.enabled());
    p.advance(Vec<2>(1.0, 0.5), 0.01);
    EXPECT_EQ(p.speed_estimate(), Vec<2>(1.0, 0.5));
    const Vec<3> x(1.0, 2.0, 3.0);
    EXPECT_EQ(p.predict(x, Vec<2>(1.0, 0.5)), x);
  }
}

TEST(MotorLagPredictor, SpeedModelIsTheExactFirstOrderStepResponse) {
  MotorLagPredictor p(0.05);
  ASSERT_TRUE(p.enabled());
  const Vec<2> u(1.2, -0.8);
  for (int k = 1; k <= 30; ++k) {
    p.advance(u, 0.01);
    const double expected = 1.0 - std::exp(-0.01 * k / 0.05);
    EXPECT_NEAR(p.speed_estimate()(0), 1.2 * expected, 1e-12) << "k = " << k;
    EXPECT_NEAR(p.speed_estimate()(1), -0.8 * expected, 1e-12) << "k = " << k;
  }
  p.reset();
  EXPECT_EQ(p.speed_estimate(), Vec<2>::Zero());
}

TEST(MotorLagPredictor, PredictsTheLaggedUnicycleOneLagAhead) {
  constexpr double kTau = 0.05;
  MotorLagPredictor p(kTau);
  // Drive speed (0.3, −0.4) now, the command in force (1.5, 1.2): accelerating into a turn.
  p.reset(Vec<2>(0.3, -0.4));
  const Vec<3> x(0.5, -1.0, 2.8);
  const Vec<2> u_hold(1.5, 1.2);
  const Vec<3> predicted = p.predict(x, u_hold);
  const Vec<3> truth = simulate(x, Vec<2>(0.3, -0.4), u_hold, kTau, kTau);
  EXPECT_LT((predicted - truth).norm(), 1e-5)
      << predicted.transpose() << " vs " << truth.transpose();
  // It matters: assuming no lag (the commanded speed at once) is off by centimetres.
  const Vec<3> no_lag = simulate(x, u_hold, u_hold, kTau, kTau);
  EXPECT_GT((no_lag - truth).norm(), 0.02);
  // And the prediction is not the measured pose.
  EXPECT_GT((predicted - x).norm(), 0.03);
}

TEST(MotorLagPredictor, NonFiniteInputGivesNonFiniteOutput) {
  MotorLagPredictor p(0.05);
  const Vec<3> x(0.0, std::nan(""), 0.0);
  EXPECT_FALSE(p.predict(x, Vec<2>(1.0, 0.0)).allFinite());
  p.advance(Vec<2>(INFINITY, 0.0), 0.01);
  EXPECT_FALSE(p.predict(Vec<3>::Zero(), Vec<2>(1.0, 0.0)).allFinite());
}

}  // namespace
