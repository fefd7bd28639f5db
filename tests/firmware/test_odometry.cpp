#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "tclf/firmware/odometry.hpp"

namespace tclf::firmware {
namespace {

constexpr double kPi = std::numbers::pi;
constexpr double kRadPerTick = 2.0 * kPi / 4096.0;  // a 4096-tick encoder on the wheel

OdometryParams params() {
  OdometryParams p;
  p.wheel_radius_m = 0.1325;
  p.track_m = 0.496;
  p.position_resolution_rad = kRadPerTick;
  p.max_wheel_speed_radps = 12.6;
  return p;
}

// Ticks for a wheel angle [rad] (the encoder quantises the angle).
std::int64_t ticks(double angle_rad) { return std::llround(angle_rad / kRadPerTick); }

// The odometry takes wheel angles: feed it whole encoder ticks.
OdometryUpdate update(DiffDriveOdometry& odom, std::int64_t left_ticks, std::int64_t right_ticks,
                      double dt_s) {
  return odom.update(static_cast<double>(left_ticks) * kRadPerTick,
                     static_cast<double>(right_ticks) * kRadPerTick, dt_s);
}

TEST(Odometry, FirstSampleOnlyLatches) {
  DiffDriveOdometry odom(params());
  odom.reset({1.0, 2.0, 0.5});
  EXPECT_EQ(update(odom, 1000, 2000, 0.01), OdometryUpdate::first_sample);
  EXPECT_DOUBLE_EQ(odom.pose().x_m, 1.0);
  EXPECT_DOUBLE_EQ(odom.pose().y_m, 2.0);
}

TEST(Odometry, StraightLine) {
  DiffDriveOdometry odom(params());
  odom.reset({0.0, 0.0, kPi / 4});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  // 1 m/s: wheel at 1/0.1325 rad/s, 100 steps of 10 ms.
  const double wheel_radps = 1.0 / 0.1325;
  for (int k = 1; k <= 100; ++k) {
    const std::int64_t t = ticks(wheel_radps * 0.01 * k);
    ASSERT_EQ(update(odom, t, t, 0.01), OdometryUpdate::ok);
  }
  const double travelled = 2.0 * kPi * 0.1325 * static_cast<double>(ticks(wheel_radps)) / 4096.0;
  EXPECT_NEAR(odom.pose().x_m, travelled * std::cos(kPi / 4), 1e-9);
  EXPECT_NEAR(odom.pose().y_m, travelled * std::sin(kPi / 4), 1e-9);
  EXPECT_NEAR(odom.pose().theta_rad, kPi / 4, 1e-12);
  EXPECT_NEAR(odom.angular_radps(), 0.0, 1e-12);
}

TEST(Odometry, SpinInPlace) {
  DiffDriveOdometry odom(params());
  odom.reset({0.5, -0.5, 0.0});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  // Right forward, left back by the same angle: pure rotation, position unchanged.
  const double wheel_angle = (kPi / 2) * 0.496 / 2.0 / 0.1325;  // quarter turn of the chair
  const int steps = 50;
  for (int k = 1; k <= steps; ++k) {
    const double a = wheel_angle * k / steps;
    ASSERT_EQ(update(odom, ticks(-a), ticks(a), 0.01), OdometryUpdate::ok);
  }
  EXPECT_NEAR(odom.pose().x_m, 0.5, 1e-12);
  EXPECT_NEAR(odom.pose().y_m, -0.5, 1e-12);
  EXPECT_NEAR(odom.pose().theta_rad, kPi / 2, 2.0 * kPi / 4096 * 0.1325 / 0.496 * 2);
}

TEST(Odometry, ArcIntegrationIsExactOnACircle) {
  // One big step along a constant-curvature arc lands exactly on the circle.
  const double radius = 2.0;
  const double dtheta = kPi / 2;
  const Pose2d end = DiffDriveOdometry::integrate({radius, 0.0, kPi / 2}, radius * dtheta, dtheta);
  EXPECT_NEAR(end.x_m, 0.0, 1e-12);
  EXPECT_NEAR(end.y_m, radius, 1e-12);
  EXPECT_NEAR(end.theta_rad, kPi, 1e-12);
}

TEST(Odometry, CircleFromTicksStaysOnTheCircle) {
  OdometryParams p = params();
  DiffDriveOdometry odom(p);
  // Circle of radius 1 m at 0.5 m/s: ω = 0.5 rad/s.
  const double v = 0.5;
  const double w = 0.5;
  const double left_radps = (v - w * p.track_m / 2) / p.wheel_radius_m;
  const double right_radps = (v + w * p.track_m / 2) / p.wheel_radius_m;
  odom.reset({1.0, 0.0, kPi / 2});  // centre at the origin
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  double max_radius_error = 0.0;
  for (int k = 1; k <= 1257; ++k) {  // ~ one lap
    const double t = 0.01 * k;
    ASSERT_EQ(update(odom, ticks(left_radps * t), ticks(right_radps * t), 0.01),
              OdometryUpdate::ok);
    const double r = std::hypot(odom.pose().x_m, odom.pose().y_m);
    max_radius_error = std::max(max_radius_error, std::abs(r - 1.0));
  }
  // Only tick quantisation remains (a tick is 0.2 mm of wheel travel).
  EXPECT_LT(max_radius_error, 2e-3);
}

TEST(Odometry, RejectsAJumpBeyondTheWheelSpeedLimit) {
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  // 12.6 rad/s × 10 ms = 0.126 rad = 82 ticks; 5000 ticks is not motion.
  EXPECT_EQ(update(odom, 5000, 0, 0.01), OdometryUpdate::implausible);
  EXPECT_DOUBLE_EQ(odom.pose().x_m, 0.0);
  EXPECT_EQ(odom.rejected_count(), 1u);
  // The counters were re-latched: motion from the new value integrates normally.
  EXPECT_EQ(update(odom, 5010, 10, 0.01), OdometryUpdate::ok);
  EXPECT_GT(odom.pose().x_m, 0.0);
}

TEST(Odometry, BunchedReceiveTimesAreNotAJump) {
  // Two frames sampled 10 ms apart but read 0.1 ms apart: normal motion, not a fault.
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, 80, 80, 0.0001), OdometryUpdate::ok);  // 12.3 rad/s over 10 ms
  EXPECT_LT(odom.left_wheel_radps(), 12.6);
}

// A sample whose wheels came in two frames received apart (ODrive: one estimate per axis): the
// guest stalled 170 ms between the left and the right estimate, so the next sample's left wheel
// turned for 175 ms while the pairs' stamps are 5 ms apart. The span from the previous sample's
// first frame bounds the motion; the stamps alone would reject it.
TEST(Odometry, AWheelInAnEarlierFrameOfItsSampleIsBoundedByTheSpan) {
  const double left_175ms = 4.0 * 0.175;  // 4 rad/s
  const auto left = static_cast<std::int64_t>(ticks(left_175ms));
  DiffDriveOdometry with_span(params());
  with_span.reset({});
  ASSERT_EQ(with_span.update(0.0, 0.0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(with_span.update(static_cast<double>(left) * kRadPerTick, 0.02, 0.005, 0.175),
            OdometryUpdate::ok);
  DiffDriveOdometry stamps_only(params());
  stamps_only.reset({});
  ASSERT_EQ(stamps_only.update(0.0, 0.0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(stamps_only.update(static_cast<double>(left) * kRadPerTick, 0.02, 0.005),
            OdometryUpdate::implausible);
}

TEST(Odometry, BunchedFramesAfterAGapWithLegitimateMotionAreAccepted) {
  // The drive samples every 10 ms at 12 rad/s (78 ticks per sample). One frame is read 8 ms
  // late, the next on time: receive intervals 18 ms then 2 ms, each carrying one sample period.
  DiffDriveOdometry odom(params());
  odom.reset({});
  const double w = 12.0;
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, ticks(w * 0.01), ticks(w * 0.01), 0.018), OdometryUpdate::ok);
  EXPECT_EQ(update(odom, ticks(w * 0.02), ticks(w * 0.02), 0.002), OdometryUpdate::ok);
  for (int k = 3; k < 10; ++k) {  // then back on the 10 ms grid
    EXPECT_EQ(update(odom, ticks(w * 0.01 * k), ticks(w * 0.01 * k), 0.01), OdometryUpdate::ok);
  }
  EXPECT_EQ(odom.rejected_count(), 0u);
  // Straight ahead: 9 samples × 10 ms × 12 rad/s × r.
  EXPECT_NEAR(odom.pose().x_m, w * 0.09 * 0.1325, 2e-3);
}

TEST(Odometry, LateFrameThenALostOneIsNotAJump) {
  // Sample 0 read 9 ms late, sample 10 lost, sample 20 on time: 20 ms of motion in an 11 ms
  // receive interval. Within (dt_rx + one period) × margin, so accepted.
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, ticks(12.0 * 0.02), ticks(12.0 * 0.02), 0.011), OdometryUpdate::ok);
}

// WheelOdometry frames from a HIL bus log (native profile, 10 ms period): the simulator stalled,
// sent one frame 71.1 ms late carrying one period of motion, then 0.9 ms later one carrying the
// other 60 ms. The late frame's lost time is in the interval before it.
TEST(Odometry, AFrameSentLateThenOneOnTimeIsNotAJump) {
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 4661, 5141, 0.0100), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, 4685, 5164, 0.0094), OdometryUpdate::ok);
  EXPECT_EQ(update(odom, 4711, 5188, 0.0711), OdometryUpdate::ok);
  EXPECT_EQ(update(odom, 4864, 5331, 0.0009), OdometryUpdate::ok);  // 153/143 ticks
  EXPECT_EQ(update(odom, 4889, 5355, 0.0106), OdometryUpdate::ok);
  EXPECT_EQ(odom.rejected_count(), 0u);
}

TEST(Odometry, AJumpAfterALateFrameIsStillRejected) {
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, 26, 24, 0.0711), OdometryUpdate::ok);
  // The two intervals allow 12.6 rad/s × 82 ms × 1.5 ≈ 1012 ticks for both steps together.
  EXPECT_EQ(update(odom, 26 + 1000, 24, 0.0009), OdometryUpdate::implausible);
  // Re-latched with no previous step: the next step is bounded by its own interval again.
  EXPECT_EQ(update(odom, 26 + 1000 + 300, 24, 0.0009), OdometryUpdate::implausible);
  EXPECT_EQ(odom.rejected_count(), 2u);
}

TEST(Odometry, ARealJumpIsStillRejectedWhateverTheReceiveInterval) {
  for (const double dt_s : {0.0, 0.002, 0.01, 0.018}) {
    DiffDriveOdometry odom(params());
    odom.reset({});
    ASSERT_EQ(update(odom, 1000, 1000, 0.01), OdometryUpdate::first_sample);
    // Allowed: 12.6 rad/s × (dt + 10 ms) × 1.5 → at most 2 + 0.529 × 652 ≈ 347 ticks at 18 ms.
    EXPECT_EQ(update(odom, 1400, 1000, dt_s), OdometryUpdate::implausible) << dt_s;
    EXPECT_EQ(update(odom, 1400, 1000 - 400, dt_s), OdometryUpdate::implausible) << dt_s;
    EXPECT_DOUBLE_EQ(odom.pose().x_m, 0.0);
    EXPECT_EQ(odom.rejected_count(), 2u);
  }
}

TEST(Odometry, NonFiniteAnglesAreRejectedAndRelatched) {
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(odom.update(0.0, 0.0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(odom.update(std::nan(""), 0.0, 0.01), OdometryUpdate::implausible);
  EXPECT_EQ(odom.update(1.0, 1.0, 0.01), OdometryUpdate::first_sample);  // latched again
  EXPECT_DOUBLE_EQ(odom.pose().x_m, 0.0);
}

TEST(Odometry, SameReceiveStampCountsAsZeroAndNonFiniteIsIgnored) {
  DiffDriveOdometry odom(params());
  odom.reset({});
  ASSERT_EQ(update(odom, 0, 0, 0.01), OdometryUpdate::first_sample);
  EXPECT_EQ(update(odom, 10, 10, 0.0), OdometryUpdate::ok);  // two frames in one read
  EXPECT_EQ(update(odom, 20, 20, std::nan("")), OdometryUpdate::bad_dt);
  EXPECT_EQ(update(odom, 20, 20, std::numeric_limits<double>::infinity()), OdometryUpdate::bad_dt);
  EXPECT_EQ(update(odom, 500, 20, 0.0), OdometryUpdate::implausible);
}

}  // namespace
}  // namespace tclf::firmware
