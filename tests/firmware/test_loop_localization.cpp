// [localization] in the loop: corrections handed in through CorrectionService move the pose the
// controller tracks in (smoothly), refusals in a row set the status and, with mode stop, stop the
// chair; a correction that puts V beyond alpha_max stops it. Off, nothing changes.
#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <limits>

#include "loop_harness.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/localization/localization_config.hpp"

namespace tclf::firmware {
namespace {

using testing::LoopHarness;

FirmwareConfig localized_config(LocalizationMode mode) {
  FirmwareConfig config = testing::test_config();
  config.trajectory.duration_s = 60.0;
  config.localization.mode = mode;
  config.localization.blend_ms = 500;
  config.localization.refusals_in_row = 3;
  return config;
}

LocalizationParams params_of(const FirmwareConfig& config) {
  return localization_params(config.localization, config.loop.period_ms);
}

// The pose the loop reported k cycles ago, offset in the map: what a localizer that sees the
// chair `offset` away from where odometry puts it would send, 150 ms late.
struct Recorder {
  std::array<CycleReport, 64> ring{};
  int count = 0;
  void add(const CycleReport& r) { ring[static_cast<std::size_t>(count++ % 64)] = r; }
  [[nodiscard]] const CycleReport& ago(int k) const {
    return ring[static_cast<std::size_t>((count - 1 - k) % 64)];
  }
};

PoseCorrection shifted(const CycleReport& then, double dx_m, std::uint32_t sequence) {
  PoseCorrection c;
  c.stamp_ns = then.now_ns;
  c.map_pose = {then.pose[0] + dx_m, then.pose[1], then.pose[2]};
  c.covariance = {1e-4, 0.0, 0.0, 1e-4, 0.0, 1e-4};
  c.sequence = sequence;
  return c;
}

double norm3(const std::array<double, 3>& e) {
  return std::sqrt(e[0] * e[0] + e[1] * e[1] + e[2] * e[2]);
}

TEST(LoopLocalization, OffByDefault) {
  LoopHarness h;
  EXPECT_EQ(h.loop().correction_channel(), nullptr);
  ASSERT_TRUE(h.start_tracking());
  EXPECT_FALSE(h.tick().localization.enabled);
}

// The largest per-cycle change of e over 80 cycles after a 0.1 m correction (150 ms late),
// against the same run without it: the blend (500 ms) adds at most 0.1 × 10 ms / 500 ms = 2 mm
// per cycle, and map→odom ends at the 0.1 m shift.
TEST(LoopLocalization, ACorrectionMovesThePoseWithoutAJumpInE) {
  double max_step[2] = {0.0, 0.0};
  CycleReport last{};
  for (int with = 0; with < 2; ++with) {
    const FirmwareConfig config = localized_config(LocalizationMode::report);
    LoopHarness h(config);
    CorrectionService service(params_of(config), *h.loop().correction_channel());
    ASSERT_TRUE(h.start_tracking());
    Recorder rec;
    for (int i = 0; i < 400; ++i) rec.add(h.tick());
    if (with == 1) {
      ASSERT_EQ(service.submit(shifted(rec.ago(15), 0.1, 1)), CorrectionRefusal::none);
    }
    CycleReport prev = rec.ago(0);
    for (int i = 0; i < 80; ++i) {
      const CycleReport r = h.tick();
      const std::array<double, 3> d{r.error[0] - prev.error[0], r.error[1] - prev.error[1],
                                    r.error[2] - prev.error[2]};
      max_step[with] = std::max(max_step[with], norm3(d));
      prev = r;
    }
    last = prev;
  }
  EXPECT_EQ(last.localization.counters.accepted, 1U);
  EXPECT_NEAR(last.localization.map_to_odom.x_m, 0.1, 1e-3);
  EXPECT_NEAR(last.localization.map_to_odom.y_m, 0.0, 1e-3);
  EXPECT_LE(max_step[1], max_step[0] + 0.1 * 0.01 / 0.5 + 1e-4);
  EXPECT_EQ(last.state, ControllerState::tracking);
}

void submit_bad(CorrectionService& service, LoopHarness& h, int n) {
  for (int i = 0; i < n; ++i) {
    PoseCorrection c = shifted(h.loop().last_report(), 0.0, static_cast<std::uint32_t>(i));
    c.map_pose.x_m = std::numeric_limits<double>::quiet_NaN();
    EXPECT_EQ(service.submit(c), CorrectionRefusal::non_finite);
    h.tick();
  }
}

TEST(LoopLocalization, RefusalsInARowAreReportedAndKeepTrackingInModeReport) {
  const FirmwareConfig config = localized_config(LocalizationMode::report);
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  submit_bad(service, h, 2);
  EXPECT_EQ(h.tick().status & status_bit::localization_degraded, 0U);
  submit_bad(service, h, 1);
  const CycleReport r = h.tick();
  EXPECT_NE(r.status & status_bit::localization_degraded, 0U);
  EXPECT_EQ(
      r.localization.counters.refused[static_cast<std::size_t>(CorrectionRefusal::non_finite)], 3U);
  EXPECT_EQ(r.localization.counters.refused_in_row, 3U);
  EXPECT_EQ(r.state, ControllerState::tracking);
  // One accepted ends the row.
  ASSERT_EQ(service.submit(shifted(h.loop().last_report(), 0.0, 9)), CorrectionRefusal::none);
  h.tick();
  EXPECT_EQ(h.tick().status & status_bit::localization_degraded, 0U);
}

// A localizer that stamps at publish, a hair after the cycle read its clock (the correction
// reaches the loop in that same cycle's read of the channel): not from the future within one
// period; further ahead it is.
TEST(LoopLocalization, AStampWithinOnePeriodAfterTheCycleIsNotFromTheFuture) {
  const FirmwareConfig config = localized_config(LocalizationMode::report);
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 20; ++i) h.tick();
  const std::int64_t period_ns = h.loop().period_ns();
  PoseCorrection c = shifted(h.loop().last_report(), 0.0, 1);
  c.stamp_ns += period_ns + period_ns / 2;  // half a period after the next cycle's clock read
  ASSERT_EQ(service.submit(c), CorrectionRefusal::none);
  CycleReport r = h.tick();
  EXPECT_EQ(r.localization.counters.accepted, 1U);
  c = shifted(r, 0.0, 2);
  c.stamp_ns += 3 * period_ns;
  ASSERT_EQ(service.submit(c), CorrectionRefusal::none);
  r = h.tick();
  EXPECT_EQ(r.localization.counters.last_refusal, CorrectionRefusal::from_future);
}

TEST(LoopLocalization, RefusalsInARowStopTheChairInModeStop) {
  const FirmwareConfig config = localized_config(LocalizationMode::stop);
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  submit_bad(service, h, 3);
  const CycleReport r = h.tick();
  EXPECT_EQ(r.state, ControllerState::stopping);
  EXPECT_NE(r.reasons & fault_bit::localization_refused, 0U);
  EXPECT_TRUE(
      h.tick_until([](const CycleReport& c) { return c.state == ControllerState::idle; }, 1000));
  EXPECT_LE(h.drive().max_g, 0.0);
}

// W = {V ≤ 0.02}: the chair converges inside it, then a 0.45 m correction (inside the jump gate)
// takes the estimated state out of it: STOPPING, not a manoeuvre back.
TEST(LoopLocalization, ACorrectionThatLeavesWStops) {
  FirmwareConfig config = localized_config(LocalizationMode::report);
  config.safety.alpha_max = 0.02;
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  Recorder rec;
  for (int i = 0; i < 1500; ++i) rec.add(h.tick());
  ASSERT_LT(rec.ago(0).lyapunov_v, 0.02);
  ASSERT_EQ(rec.ago(0).state, ControllerState::tracking);
  ASSERT_EQ(service.submit(shifted(rec.ago(5), 0.45, 1)), CorrectionRefusal::none);
  EXPECT_TRUE(h.tick_until(
      [](const CycleReport& c) {
        return c.state == ControllerState::stopping &&
               (c.reasons & fault_bit::localization_outside_region) != 0;
      },
      50));
  EXPECT_LE(h.drive().max_g, 0.0);
}

// A chair already outside W (here: always, alpha_max tiny) is reported only, as everywhere
// else, corrections or not: only a correction that takes it out of W stops it.
TEST(LoopLocalization, OutsideWBeforeACorrectionIsReportedOnly) {
  FirmwareConfig config = localized_config(LocalizationMode::report);
  config.safety.alpha_max = 1e-9;
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  Recorder rec;
  for (int i = 0; i < 100; ++i) rec.add(h.tick());
  ASSERT_EQ(service.submit(shifted(rec.ago(5), 0.05, 1)), CorrectionRefusal::none);
  CycleReport r;
  for (int i = 0; i < 100; ++i) r = h.tick();
  EXPECT_EQ(r.localization.counters.accepted, 1U);
  EXPECT_EQ(r.state, ControllerState::tracking);
  EXPECT_NE(r.status & status_bit::outside_certified_region, 0U);
}

// ReferenceStatus page localization: the counters every status period, and a refusal at once.
TEST(LoopLocalization, TheCountersGoOnTheBusAndARefusalAtOnce) {
  const FirmwareConfig config = localized_config(LocalizationMode::report);
  LoopHarness h(config);
  CorrectionService service(params_of(config), *h.loop().correction_channel());
  hal::VirtualCanEndpointConfig only_reference;
  only_reference.filters[0] = {
      protocol::message_info(protocol::MessageKind::reference_status).can_id, 0x7FF, false};
  only_reference.filter_count = 1;
  hal::VirtualCanEndpoint* listener = *h.bus().attach(only_reference);
  protocol::ReferenceReport seen;
  int localization_pages = 0;
  const auto drain = [&] {
    hal::CanFrame frame;
    while (listener->receive(frame, 0).ok()) {
      const auto d = protocol::decode_reference_status(frame);
      ASSERT_TRUE(d);
      if (d->msg.page == protocol::ReferencePage::localization) ++localization_pages;
      (void)protocol::merge_reference_page(d->msg, seen);
    }
  };
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 50; ++i) h.tick();
  ASSERT_EQ(service.submit(shifted(h.loop().last_report(), 0.01, 1)), CorrectionRefusal::none);
  for (int i = 0; i < 20; ++i) h.tick();  // two status periods
  drain();
  EXPECT_GE(localization_pages, 2);
  EXPECT_EQ(seen.loc_accepted, 1U);
  EXPECT_EQ(seen.loc_refused, 0U);
  PoseCorrection late = shifted(h.loop().last_report(), 0.0, 2);
  late.stamp_ns += 1'000'000'000;                            // from the future
  ASSERT_EQ(service.submit(late), CorrectionRefusal::none);  // the loop refuses it
  h.tick();                                                  // taken and refused
  h.tick();                                                  // the page goes out
  drain();
  EXPECT_EQ(seen.loc_refused, 1U);
  EXPECT_EQ(seen.loc_refused_in_row, 1U);
  EXPECT_EQ(seen.loc_last_refusal, static_cast<std::uint8_t>(CorrectionRefusal::from_future));
}

}  // namespace
}  // namespace tclf::firmware
