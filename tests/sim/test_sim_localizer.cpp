// The simulated localizer of [sim]: the true pose at its rate, delivered its latency later with
// the stamp of the measurement, with seeded noise; its keys through the sim schema.
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "tclf/robot_sim/sim_config.hpp"
#include "tclf/robot_sim/sim_localizer.hpp"

namespace tclf::robot_sim {
namespace {

constexpr std::int64_t kNsPerMs = 1'000'000;

TEST(SimLocalizer, OffWithoutARate) {
  SimLocalizer localizer(SimLocalizerParams{});
  EXPECT_FALSE(localizer.enabled());
  localizer.observe(0, {});
  LocalizerFix fix;
  EXPECT_FALSE(localizer.deliver(10'000 * kNsPerMs, fix));
}

// 5 Hz, 150 ms: the fix measured at 0 arrives at 150 ms (not at 140), stamped 0; the next is
// measured at 200 ms. The true pose of the measurement, not of the delivery.
TEST(SimLocalizer, DeliversEachFixItsLatencyLaterWithTheMeasurementStamp) {
  SimLocalizerParams p;
  p.rate_hz = 5.0;
  p.latency_ms = 150.0;
  p.position_std_m = 0.0;
  p.heading_std_rad = 0.0;
  SimLocalizer localizer(p);
  std::vector<LocalizerFix> got;
  for (std::int64_t t = 0; t <= 1000 * kNsPerMs; t += 10 * kNsPerMs) {
    localizer.observe(t, {static_cast<double>(t) * 1e-9, 0.0, 0.0});  // 1 m/s along x
    LocalizerFix fix;
    while (localizer.deliver(t, fix)) {
      EXPECT_EQ(t, fix.stamp_ns + 150 * kNsPerMs) << "delivered at " << t;
      got.push_back(fix);
    }
  }
  ASSERT_EQ(got.size(), 5U);  // measured at 0, 200, ..., 800 ms
  for (std::size_t k = 0; k < got.size(); ++k) {
    EXPECT_EQ(got[k].stamp_ns, static_cast<std::int64_t>(k) * 200 * kNsPerMs);
    EXPECT_DOUBLE_EQ(got[k].pose.x_m, static_cast<double>(k) * 0.2);
    EXPECT_EQ(got[k].sequence, k + 1);
  }
}

TEST(SimLocalizer, NoiseIsSeededAndOfTheConfiguredSize) {
  SimLocalizerParams p;
  p.rate_hz = 50.0;
  p.latency_ms = 0.0;
  p.position_std_m = 0.02;
  double sum_sq = 0.0;
  int n = 0;
  SimLocalizer a(p);
  SimLocalizer b(p);
  for (std::int64_t t = 0; t < 200'000 * kNsPerMs; t += 20 * kNsPerMs) {
    a.observe(t, {});
    b.observe(t, {});
    LocalizerFix fa;
    LocalizerFix fb;
    ASSERT_TRUE(a.deliver(t, fa));
    ASSERT_TRUE(b.deliver(t, fb));
    EXPECT_EQ(fa.pose.x_m, fb.pose.x_m);
    sum_sq += fa.pose.x_m * fa.pose.x_m;
    ++n;
  }
  EXPECT_NEAR(std::sqrt(sum_sq / n), 0.02, 0.001);
}

TEST(SimLocalizer, KeysComeThroughTheSimSchema) {
  const auto sim = parse_sim_config(
      "[sim]\nodom_scale_error_left = 0.02\nodom_scale_error_right = -0.01\n"
      "localizer_rate_hz = 10\nlocalizer_latency_ms = 200\nlocalizer_position_std_m = 0.03\n"
      "localizer_heading_std_rad = 0.01\n");
  ASSERT_TRUE(sim.has_value()) << sim.error().message();
  EXPECT_EQ(sim->model.odom_scale_error_left, 0.02);
  EXPECT_EQ(sim->model.odom_scale_error_right, -0.01);
  EXPECT_EQ(sim->localizer.rate_hz, 10.0);
  EXPECT_EQ(sim->localizer.latency_ms, 200.0);
  EXPECT_EQ(sim->localizer.position_std_m, 0.03);
  EXPECT_EQ(sim->localizer.heading_std_rad, 0.01);
  EXPECT_FALSE(parse_sim_config("[sim]\nodom_scale_error_left = 0.5\n").has_value());
  EXPECT_FALSE(parse_sim_config("[sim]\nlocalizer_rate_hz = 60\n").has_value());
}

}  // namespace
}  // namespace tclf::robot_sim
