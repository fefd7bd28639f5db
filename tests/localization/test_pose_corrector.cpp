#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>

#include "tclf/firmware/localization/pose_corrector.hpp"

namespace tclf::firmware {
namespace {

constexpr std::int64_t kPeriodNs = 10'000'000;  // a 10 ms loop
constexpr double kPi = std::numbers::pi;

LocalizationParams wide_gates() {
  LocalizationParams p;
  p.max_jump_m = 100.0;
  p.max_jump_rad = kPi;
  p.blend_s = 0.0;  // applied at once: the composition is checked alone
  return p;
}

PoseCorrection correction(std::int64_t stamp_ns, Pose2d pose, double var_pos = 1e-4,
                          double var_head = 1e-4) {
  PoseCorrection c;
  c.stamp_ns = stamp_ns;
  c.map_pose = pose;
  c.covariance = {var_pos, 0.0, 0.0, var_pos, 0.0, var_head};
  c.sequence = 7;
  return c;
}

// Drives straight along odom x at 1 m/s for `cycles` cycles from t = 0; returns now.
std::int64_t drive_straight(PoseCorrector& pc, int cycles) {
  std::int64_t now = 0;
  for (int k = 0; k <= cycles; ++k) {
    now = k * kPeriodNs;
    pc.update(now, {static_cast<double>(k) * 0.01, 0.0, 0.0});
  }
  return now;
}

void expect_pose(const Pose2d& p, double x, double y, double theta) {
  EXPECT_NEAR(p.x_m, x, 1e-9);
  EXPECT_NEAR(p.y_m, y, 1e-9);
  EXPECT_NEAR(p.theta_rad, theta, 1e-9);
}

TEST(PoseCorrector, WithoutCorrectionsTheMapPoseIsTheOdometry) {
  PoseCorrector pc(wide_gates());
  drive_straight(pc, 50);
  expect_pose(pc.map_pose(), 0.5, 0.0, 0.0);
  EXPECT_FALSE(pc.corrected());
}

// The latency composition by hand. Odometry: straight along x at 1 m/s, odom(t) = (t, 0, 0).
// At now = 1.0 s a correction stamped t_c = 0.8 s (200 ms late) says the chair was at map
// (10, 5, π/2). odom(t_c) = (0.8, 0, 0), so map→odom = (10, 5, π/2) ∘ (−0.8, 0, 0)
// = (10 + cos(π/2)·(−0.8), 5 + sin(π/2)·(−0.8), π/2) = (10, 4.2, π/2); the map pose now is
// map→odom ∘ (1.0, 0, 0) = (10, 4.2 + 1.0, π/2) = (10, 5.2, π/2): the 0.2 m driven since t_c,
// along the map heading π/2.
TEST(PoseCorrector, ACorrectionIsAppliedAtItsStampAndTheOdometryDeltaSinceOnTop) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 100);
  ASSERT_EQ(pc.apply(correction(800'000'000, {10.0, 5.0, kPi / 2}), now), CorrectionRefusal::none);
  expect_pose(pc.map_to_odom(), 10.0, 4.2, kPi / 2);
  expect_pose(pc.map_pose(), 10.0, 5.2, kPi / 2);
  // The next cycles move on with odometry: 1 cm per cycle along +y in the map.
  pc.update(now + kPeriodNs, {1.01, 0.0, 0.0});
  expect_pose(pc.map_pose(), 10.0, 5.21, kPi / 2);
  EXPECT_EQ(pc.counters().accepted, 1U);
}

// Between two history entries the odometry pose is interpolated: a stamp half-way between
// cycles 80 and 81 (odom x 0.800 and 0.810) is odom x 0.805.
TEST(PoseCorrector, AStampBetweenCyclesIsInterpolated) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 100);
  ASSERT_EQ(pc.apply(correction(805'000'000, {3.0, 4.0, 0.0}), now), CorrectionRefusal::none);
  expect_pose(pc.map_pose(), 3.0 + (1.0 - 0.805), 4.0, 0.0);
}

// A turned odometry: at t_c odom = (1, 1, π/2), now odom = (1, 1.2, π/2): 0.2 m forward in the
// chair's frame. The localizer put it at map (3, 4, 0) then, so now it is at (3.2, 4, 0).
TEST(PoseCorrector, TheDeltaIsTakenInTheChairsFrame) {
  PoseCorrector pc(wide_gates());
  pc.update(0, {1.0, 1.0, kPi / 2});
  pc.update(kPeriodNs, {1.0, 1.2, kPi / 2});
  ASSERT_EQ(pc.apply(correction(0, {3.0, 4.0, 0.0}), kPeriodNs), CorrectionRefusal::none);
  expect_pose(pc.map_pose(), 3.2, 4.0, 0.0);
}

TEST(PoseCorrector, RefusesNonFiniteValues) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 10);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(pc.apply(correction(now, {nan, 0.0, 0.0}), now), CorrectionRefusal::non_finite);
  PoseCorrection c = correction(now, {0.0, 0.0, 0.0});
  c.covariance[5] = std::numeric_limits<double>::infinity();
  EXPECT_EQ(pc.apply(c, now), CorrectionRefusal::non_finite);
  c.covariance[5] = nan;
  EXPECT_EQ(pc.apply(c, now), CorrectionRefusal::non_finite);
  EXPECT_EQ(pc.counters().refused[static_cast<std::size_t>(CorrectionRefusal::non_finite)], 3U);
  EXPECT_FALSE(pc.corrected());
  expect_pose(pc.map_pose(), 0.1, 0.0, 0.0);
}

TEST(PoseCorrector, RefusesANegativeVarianceOrANonCovariance) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 10);
  EXPECT_EQ(pc.apply(correction(now, {0.0, 0.0, 0.0}, -1e-4), now),
            CorrectionRefusal::bad_covariance);
  EXPECT_EQ(pc.apply(correction(now, {0.0, 0.0, 0.0}, 1e-4, -1e-6), now),
            CorrectionRefusal::bad_covariance);
  PoseCorrection c = correction(now, {0.0, 0.0, 0.0});
  c.covariance[1] = 2e-4;  // |xy| > √(xx yy): not positive semi-definite
  EXPECT_EQ(pc.apply(c, now), CorrectionRefusal::bad_covariance);
}

TEST(PoseCorrector, RefusesACovarianceAboveTheGates) {
  LocalizationParams p = wide_gates();
  p.max_position_std_m = 0.1;
  p.max_heading_std_rad = 0.05;
  PoseCorrector pc(p);
  const std::int64_t now = drive_straight(pc, 10);
  EXPECT_EQ(pc.apply(correction(now, {0.1, 0.0, 0.0}, 0.011), now),
            CorrectionRefusal::covariance_too_large);
  EXPECT_EQ(pc.apply(correction(now, {0.1, 0.0, 0.0}, 1e-4, 0.003), now),
            CorrectionRefusal::covariance_too_large);
  // Along the worst direction: xx = yy = 0.006 with xy = 0.005 has λmax = 0.011 > 0.1².
  PoseCorrection c = correction(now, {0.1, 0.0, 0.0}, 0.006);
  c.covariance[1] = 0.005;
  EXPECT_EQ(pc.apply(c, now), CorrectionRefusal::covariance_too_large);
  EXPECT_EQ(pc.apply(correction(now, {0.1, 0.0, 0.0}, 0.009, 0.002), now), CorrectionRefusal::none);
}

TEST(PoseCorrector, RefusesACorrectionOlderThanMaxAgeOrThanTheHistory) {
  LocalizationParams p = wide_gates();
  p.max_age_s = 0.5;
  PoseCorrector pc(p);
  const std::int64_t now = drive_straight(pc, 100);  // history from 0 to 1 s
  EXPECT_EQ(pc.apply(correction(now - 510'000'000, {0.0, 0.0, 0.0}), now),
            CorrectionRefusal::too_old);
  // Within max_age but before the first entry (the history starts at 0.9 s here).
  PoseCorrector fresh(wide_gates());
  fresh.update(900'000'000, {0.0, 0.0, 0.0});
  fresh.update(910'000'000, {0.01, 0.0, 0.0});
  EXPECT_EQ(fresh.apply(correction(850'000'000, {0.0, 0.0, 0.0}), 910'000'000),
            CorrectionRefusal::too_old);
  EXPECT_EQ(pc.apply(correction(now - 490'000'000, {0.0, 0.0, 0.0}), now), CorrectionRefusal::none);
}

TEST(PoseCorrector, RefusesACorrectionFromTheFuture) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 10);
  EXPECT_EQ(pc.apply(correction(now + 1, {0.0, 0.0, 0.0}), now), CorrectionRefusal::from_future);
  EXPECT_EQ(pc.counters().last_refusal, CorrectionRefusal::from_future);
}

TEST(PoseCorrector, RefusesAJumpBeyondTheDistanceOrAngle) {
  LocalizationParams p = wide_gates();
  p.max_jump_m = 0.3;
  p.max_jump_rad = 0.2;
  PoseCorrector pc(p);
  const std::int64_t now = drive_straight(pc, 10);  // at odom (0.1, 0, 0)
  EXPECT_EQ(pc.apply(correction(now, {0.41, 0.0, 0.0}), now), CorrectionRefusal::jump_too_large);
  EXPECT_EQ(pc.apply(correction(now, {0.1, 0.0, 0.21}), now), CorrectionRefusal::jump_too_large);
  EXPECT_EQ(pc.apply(correction(now, {0.1, 0.0, -0.21}), now), CorrectionRefusal::jump_too_large);
  EXPECT_EQ(pc.apply(correction(now, {0.39, 0.0, 0.19}), now), CorrectionRefusal::none);
}

TEST(PoseCorrector, RefusalsInARowAreCountedAndAnAcceptanceEndsTheRow) {
  LocalizationParams p = wide_gates();
  p.refusals_to_report = 3;
  PoseCorrector pc(p);
  const std::int64_t now = drive_straight(pc, 10);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (int i = 0; i < 2; ++i) (void)pc.apply(correction(now, {nan, 0.0, 0.0}), now);
  EXPECT_FALSE(pc.degraded());
  (void)pc.apply(correction(now + 1, {0.0, 0.0, 0.0}), now);
  EXPECT_TRUE(pc.degraded());
  EXPECT_EQ(pc.counters().refused_in_row, 3U);
  EXPECT_EQ(pc.counters().refused_total(), 3U);
  ASSERT_EQ(pc.apply(correction(now, {0.1, 0.0, 0.0}), now), CorrectionRefusal::none);
  EXPECT_FALSE(pc.degraded());
  EXPECT_EQ(pc.counters().refused_in_row, 0U);
}

// Blending: a 0.4 m correction over 0.5 s with the chair standing still moves the map pose by
// at most 0.4 × 0.01 / 0.5 = 8 mm per 10 ms cycle, and reaches the correction after 0.5 s.
TEST(PoseCorrector, AnAcceptedCorrectionIsBlendedWithABoundedStepPerCycle) {
  LocalizationParams p = wide_gates();
  p.blend_s = 0.5;
  p.max_jump_m = 0.5;
  PoseCorrector pc(p);
  std::int64_t now = 0;
  pc.update(now, {1.0, 0.0, 0.0});
  ASSERT_EQ(pc.apply(correction(now, {1.4, 0.0, 0.0}), now), CorrectionRefusal::none);
  EXPECT_NEAR(pc.map_pose().x_m, 1.0, 1e-12);  // nothing moves in the cycle it arrives
  double previous = pc.map_pose().x_m;
  for (int k = 1; k <= 60; ++k) {
    now += kPeriodNs;
    pc.update(now, {1.0, 0.0, 0.0});
    const double step = pc.map_pose().x_m - previous;
    EXPECT_LE(step, 0.4 * 0.01 / 0.5 + 1e-12) << "cycle " << k;
    EXPECT_GE(step, 0.0);
    previous = pc.map_pose().x_m;
  }
  EXPECT_NEAR(pc.map_pose().x_m, 1.4, 1e-12);
  EXPECT_FALSE(pc.blending());
}

// A second correction during a blend continues from where the blend is (no jump back).
TEST(PoseCorrector, ACorrectionDuringABlendStartsFromTheCurrentPoint) {
  LocalizationParams p = wide_gates();
  p.blend_s = 0.5;
  p.max_jump_m = 0.5;
  PoseCorrector pc(p);
  std::int64_t now = 0;
  pc.update(now, {0.0, 0.0, 0.0});
  ASSERT_EQ(pc.apply(correction(now, {0.4, 0.0, 0.0}), now), CorrectionRefusal::none);
  for (int k = 0; k < 25; ++k) pc.update(now += kPeriodNs, {0.0, 0.0, 0.0});
  const double halfway = pc.map_pose().x_m;
  EXPECT_NEAR(halfway, 0.2, 1e-9);
  ASSERT_EQ(pc.apply(correction(now, {0.0, 0.3, 0.0}), now), CorrectionRefusal::none);
  EXPECT_NEAR(pc.map_pose().x_m, halfway, 1e-12);
  pc.update(now += kPeriodNs, {0.0, 0.0, 0.0});
  EXPECT_LE(std::hypot(pc.map_pose().x_m - halfway, pc.map_pose().y_m), 0.4 * 0.01 / 0.5);
}

// The ring keeps the newest kCapacity cycles: after more pushes the oldest are gone, and a
// correction stamped there is too old even with a generous max_age.
TEST(OdometryHistory, OverflowDropsTheOldestCycles) {
  LocalizationParams p = wide_gates();
  p.max_age_s = 100.0;
  PoseCorrector pc(p);
  const int cycles = static_cast<int>(OdometryHistory::kCapacity) + 100;
  const std::int64_t now = drive_straight(pc, cycles);
  EXPECT_EQ(pc.history().size(), OdometryHistory::kCapacity);
  EXPECT_EQ(pc.history().oldest_ns(), 101 * kPeriodNs);
  EXPECT_EQ(pc.history().newest_ns(), now);
  Pose2d odom{};
  ASSERT_TRUE(pc.history().at(101 * kPeriodNs, odom));
  EXPECT_NEAR(odom.x_m, 1.01, 1e-12);
  EXPECT_FALSE(pc.history().at(100 * kPeriodNs, odom));
  EXPECT_EQ(pc.apply(correction(50 * kPeriodNs, {0.0, 0.0, 0.0}), now), CorrectionRefusal::too_old);
  EXPECT_EQ(pc.apply(correction(2000 * kPeriodNs, {5.0, 0.0, 0.0}), now), CorrectionRefusal::none);
  expect_pose(pc.map_pose(), 5.0 + 0.01 * (cycles - 2000), 0.0, 0.0);
}

// A reset of the odometry (a fresh run) keeps the map pose and drops the old frame's history.
TEST(PoseCorrector, RebaseKeepsTheMapPose) {
  PoseCorrector pc(wide_gates());
  const std::int64_t now = drive_straight(pc, 100);
  ASSERT_EQ(pc.apply(correction(now, {2.0, 3.0, 0.5}), now), CorrectionRefusal::none);
  pc.rebase({0.0, 0.0, 0.0});
  EXPECT_EQ(pc.history().size(), 0U);
  pc.update(now + kPeriodNs, {0.0, 0.0, 0.0});
  expect_pose(pc.map_pose(), 2.0, 3.0, 0.5);
  pc.update(now + 2 * kPeriodNs, {0.1, 0.0, 0.0});
  expect_pose(pc.map_pose(), 2.0 + 0.1 * std::cos(0.5), 3.0 + 0.1 * std::sin(0.5), 0.5);
}

TEST(PoseCorrector, RebaseBeforeAnyCorrectionFollowsTheOdometry) {
  PoseCorrector pc(wide_gates());
  drive_straight(pc, 10);
  pc.rebase({0.2, -0.2, 0.6});
  expect_pose(pc.map_pose(), 0.2, -0.2, 0.6);
}

TEST(PoseCorrector, SE2InverseAndComposeAreConsistent) {
  const Pose2d a{1.0, -2.0, 0.7};
  expect_pose(compose(a, inverse(a)), 0.0, 0.0, 0.0);
  expect_pose(compose(inverse(a), a), 0.0, 0.0, 0.0);
}

}  // namespace
}  // namespace tclf::firmware
