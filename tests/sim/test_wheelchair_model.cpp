// The simulated wheelchair alone: motor lag, encoder quantisation and wrap, slip, exact
// kinematics with slip off, the drive's own clamp, and deterministic noise.
#include <gtest/gtest.h>

#include <cmath>
#include <numbers>

#include "tclf/robot_sim/wheelchair_model.hpp"

namespace tclf::robot_sim {
namespace {

WheelchairParams ideal() {
  WheelchairParams p;
  p.motor_time_constant_s = 0.0;
  p.odom_noise = 0.0;
  p.slip = 0.0;
  return p;
}

TEST(WheelchairModel, FirstOrderMotorLagReaches63PercentAfterOneTimeConstant) {
  WheelchairParams p = ideal();
  p.motor_time_constant_s = 0.1;
  WheelchairModel model(p);
  for (int i = 0; i < 10; ++i) model.step({5.0, -2.0}, 0.01);
  EXPECT_NEAR(model.left_wheel_radps(), 5.0 * (1.0 - std::exp(-1.0)), 1e-9);
  EXPECT_NEAR(model.right_wheel_radps(), -2.0 * (1.0 - std::exp(-1.0)), 1e-9);
  for (int i = 0; i < 200; ++i) model.step({5.0, -2.0}, 0.01);
  EXPECT_NEAR(model.left_wheel_radps(), 5.0, 1e-6);
}

TEST(WheelchairModel, LagDoesNotDependOnTheStepSize) {
  WheelchairParams p = ideal();
  p.motor_time_constant_s = 0.2;
  WheelchairModel coarse(p);
  WheelchairModel fine(p);
  coarse.step({4.0, 6.0}, 0.1);
  for (int i = 0; i < 100; ++i) fine.step({4.0, 6.0}, 0.001);
  EXPECT_NEAR(coarse.left_wheel_radps(), fine.left_wheel_radps(), 1e-12);
  EXPECT_NEAR(coarse.pose().x_m, fine.pose().x_m, 1e-9);
  EXPECT_NEAR(coarse.pose().theta_rad, fine.pose().theta_rad, 1e-9);
}

TEST(WheelchairModel, EncoderCountsWholeTicksOfTheWheelAngle) {
  WheelchairModel model(ideal());
  // One revolution in 1 s.
  const double one_rev_radps = 2.0 * std::numbers::pi;
  for (int i = 0; i < 100; ++i) model.step({one_rev_radps, -one_rev_radps * 0.5}, 0.01);
  EXPECT_NEAR(static_cast<double>(model.left_ticks_unwrapped()), 4096.0, 1.0);
  EXPECT_NEAR(static_cast<double>(model.right_ticks_unwrapped()), -2048.0, 1.0);
  // A rotation smaller than one tick is not seen.
  WheelchairModel small(ideal());
  small.step({0.5 * 2.0 * std::numbers::pi / 4096.0, 0.0}, 1.0);
  EXPECT_EQ(small.left_ticks_unwrapped(), 0);
}

TEST(WheelchairModel, TickCountersWrapAt24Bits) {
  WheelchairModel model(ideal());
  model.step({-1.0, 0.0}, 0.01);
  ASSERT_LT(model.left_ticks_unwrapped(), 0);
  EXPECT_EQ(model.left_ticks(),
            static_cast<std::uint32_t>(model.left_ticks_unwrapped() + (std::int64_t{1} << 24)));
  EXPECT_LE(model.left_ticks(), protocol::kTickCounterMask);
}

TEST(WheelchairModel, SlipOffGivesExactDifferentialDriveKinematics) {
  const WheelchairParams p = ideal();
  WheelchairModel model(p, {1.0, 2.0, 0.3});
  const double wl = 6.0;
  const double wr = 8.0;
  for (int i = 0; i < 300; ++i) model.step({wl, wr}, 0.01);  // 3 s
  const double v = p.wheel_radius_m * (wl + wr) / 2.0;
  const double w = p.wheel_radius_m * (wr - wl) / p.track_m;
  const double t = 3.0;
  const double th = 0.3 + w * t;
  EXPECT_NEAR(model.pose().x_m, 1.0 + v / w * (std::sin(th) - std::sin(0.3)), 1e-9);
  EXPECT_NEAR(model.pose().y_m, 2.0 - v / w * (std::cos(th) - std::cos(0.3)), 1e-9);
  EXPECT_NEAR(model.pose().theta_rad, std::remainder(th, 2.0 * std::numbers::pi), 1e-9);

  WheelchairModel straight(p);
  for (int i = 0; i < 100; ++i) straight.step({5.0, 5.0}, 0.01);
  EXPECT_NEAR(straight.pose().x_m, 5.0 * p.wheel_radius_m, 1e-12);
  EXPECT_NEAR(straight.pose().y_m, 0.0, 1e-12);
}

TEST(WheelchairModel, SlipMovesTheChairLessThanTheEncodersSay) {
  WheelchairParams p = ideal();
  p.slip = 0.2;
  WheelchairModel model(p);
  for (int i = 0; i < 100; ++i) model.step({5.0, 5.0}, 0.01);
  EXPECT_NEAR(model.pose().x_m, 0.8 * 5.0 * p.wheel_radius_m, 1e-12);
  EXPECT_NEAR(static_cast<double>(model.left_ticks_unwrapped()),
              5.0 / (2 * std::numbers::pi) * 4096, 1.0);
  // A one-sided burst turns the chair towards the slipping wheel.
  WheelchairModel burst(ideal());
  burst.set_slip_burst(0.5, 0.0);
  for (int i = 0; i < 100; ++i) burst.step({5.0, 5.0}, 0.01);
  EXPECT_GT(burst.pose().theta_rad, 0.1);
}

// A scale error per wheel: the encoder counts (1 + error) of the wheel's turn; the chair moves
// as the wheel does.
TEST(WheelchairModel, OdometryScaleErrorChangesTheCountsNotTheMotion) {
  WheelchairParams p = ideal();
  p.odom_scale_error_left = 0.02;
  p.odom_scale_error_right = -0.01;
  WheelchairModel model(p);
  for (int i = 0; i < 100; ++i) model.step({5.0, 5.0}, 0.01);
  EXPECT_NEAR(model.pose().x_m, 5.0 * p.wheel_radius_m, 1e-12);
  EXPECT_NEAR(model.pose().theta_rad, 0.0, 1e-12);
  EXPECT_NEAR(model.left_angle_rad(), 5.0 * 1.02, 1e-12);
  EXPECT_NEAR(model.right_angle_rad(), 5.0 * 0.99, 1e-12);
}

TEST(WheelchairModel, DriveClampsEachWheelToItsRatedSpeed) {
  const WheelchairParams p = ideal();
  WheelchairModel model(p);
  model.step({100.0, -100.0}, 0.01);
  EXPECT_NEAR(model.left_wheel_radps(), p.max_wheel_speed_radps, 1e-12);
  EXPECT_NEAR(model.right_wheel_radps(), -p.max_wheel_speed_radps, 1e-12);
  EXPECT_EQ(model.clamped_commands(), 2u);
  model.step({std::nan(""), 1.0}, 0.01);
  EXPECT_EQ(model.left_wheel_radps(), 0.0);
}

TEST(WheelchairModel, OdometryNoiseIsDeterministicForOneSeed) {
  WheelchairParams p = ideal();
  p.odom_noise = 0.05;
  WheelchairModel a(p);
  WheelchairModel b(p);
  p.seed = 2;
  WheelchairModel c(p);
  for (int i = 0; i < 500; ++i) {
    a.step({5.0, 4.0}, 0.01);
    b.step({5.0, 4.0}, 0.01);
    c.step({5.0, 4.0}, 0.01);
  }
  EXPECT_EQ(a.left_ticks_unwrapped(), b.left_ticks_unwrapped());
  EXPECT_EQ(a.right_ticks_unwrapped(), b.right_ticks_unwrapped());
  EXPECT_NE(a.left_ticks_unwrapped(), c.left_ticks_unwrapped());
  // Noise is on the encoders only: the ground truth is the same.
  EXPECT_DOUBLE_EQ(a.pose().x_m, c.pose().x_m);
}

}  // namespace
}  // namespace tclf::robot_sim
