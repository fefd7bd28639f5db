// ReferenceStatus from the loop's publish stage, as a listener on the bus sees it: its three
// pages every status period, one per cycle; the answer to a request (accepted or refused) at once,
// not a period later; another active reference at once; and the telemetry record with the same
// fields.
#include <gtest/gtest.h>

#include <memory>
#include <vector>

#include "loop_harness.hpp"
#include "reference_requests.hpp"
#include "tclf/firmware/reference/reference_service.hpp"

namespace tclf::firmware {
namespace {

using protocol::ReferencePage;
using testing::LoopHarness;

struct Page {
  int tick;
  protocol::ReferenceStatus msg;
};

class LoopReferenceStatusTest : public ::testing::Test {
 protected:
  LoopReferenceStatusTest()
      : sink_(std::make_unique<TelemetrySink>()),
        h_(testing::runtime_config(), sink_.get()),
        service_(*ReferenceService::create(h_.config(), h_.loop().reference_channel())) {
    hal::VirtualCanEndpointConfig only_reference;
    only_reference.filters[0] = {
        protocol::message_info(protocol::MessageKind::reference_status).can_id, 0x7FF, false};
    only_reference.filter_count = 1;
    listener_ = *h_.bus().attach(only_reference);
  }

  // One cycle; the ReferenceStatus pages it sent (every one must decode).
  std::vector<protocol::ReferenceStatus> tick() {
    last_report_ = h_.tick();
    ++ticks_;
    std::vector<protocol::ReferenceStatus> sent;
    hal::CanFrame frame;
    while (listener_->receive(frame, 0).ok()) {
      const auto d = protocol::decode_reference_status(frame);
      EXPECT_TRUE(d) << (d ? "" : protocol::to_string(d.error()));
      if (!d) continue;
      sent.push_back(d->msg);
      pages_.push_back({ticks_, d->msg});
      (void)protocol::merge_reference_page(d->msg, seen_);
    }
    return sent;
  }
  void ticks(int n) {
    for (int i = 0; i < n; ++i) (void)tick();
  }
  // Ticks until a periodic burst has sent its last page (progress): the next status period is 8
  // cycles away.
  void after_a_burst() {
    for (int i = 0; i < 20; ++i) {
      const auto sent = tick();
      if (!sent.empty() && sent.back().page == ReferencePage::progress) return;
    }
    FAIL() << "no progress page in 20 cycles";
  }
  // Ticks until a page of `page` goes out; how many cycles that took (-1: not within max).
  int cycles_until(ReferencePage page, int max) {
    for (int i = 1; i <= max; ++i) {
      for (const auto& msg : tick()) {
        if (msg.page == page) return i;
      }
    }
    return -1;
  }

  std::unique_ptr<TelemetrySink> sink_;
  LoopHarness h_;
  ReferenceService service_;
  hal::VirtualCanEndpoint* listener_ = nullptr;
  int ticks_ = 0;
  std::vector<Page> pages_;
  protocol::ReferenceReport seen_;  // every page received, merged
  CycleReport last_report_;
};

// Status period 100 ms, period 10 ms: each page once per 10 cycles, never two in one cycle.
TEST_F(LoopReferenceStatusTest, ThePagesGoOutEveryStatusPeriodOnePerCycle) {
  ASSERT_EQ(h_.config().loop.status_period_ms, 100);
  ASSERT_EQ(h_.config().loop.period_ms, 10);
  ticks(200);  // 2 s in IDLE on the config's [trajectory]
  std::array<int, protocol::kReferencePageCount> count{};
  std::array<int, protocol::kReferencePageCount> last_tick{-1, -1, -1, -1};
  for (std::size_t i = 0; i < pages_.size(); ++i) {
    const auto page = static_cast<std::size_t>(pages_[i].msg.page);
    if (last_tick[page] >= 0) {
      EXPECT_EQ(pages_[i].tick - last_tick[page], 10) << "page " << page;
    }
    last_tick[page] = pages_[i].tick;
    ++count[page];
    if (i > 0) {
      EXPECT_GT(pages_[i].tick, pages_[i - 1].tick) << "two pages in one cycle";
    }
  }
  for (const int n : count) EXPECT_EQ(n, 20);
  EXPECT_FALSE(seen_.runtime_active);
  EXPECT_EQ(seen_.active_id, 0U);
  EXPECT_EQ(seen_.last_sequence, 0U);
  EXPECT_EQ(seen_.last_refusal, ReferenceReason::ok);
  EXPECT_DOUBLE_EQ(seen_.remaining_s, 60.0);  // IDLE: t = 0 on the 60 s config trajectory
}

// A refusal is on the bus in the cycle after the service answered, 7 cycles before the next
// periodic page would carry it; the telemetry record says the same.
TEST_F(LoopReferenceStatusTest, ARefusalGoesOutAtOnce) {
  ASSERT_TRUE(h_.start_tracking());
  ticks(100);
  after_a_burst();
  const CycleReport& r = h_.loop().last_report();
  const auto a = service_.submit(*testing::straight_path(5, 9, r.pose[0] + 1.0, r.pose[1], 0, 6));
  ASSERT_FALSE(a);
  ASSERT_EQ(a.error().reason, ReferenceReason::replace_too_far);
  EXPECT_EQ(cycles_until(ReferencePage::request, 10), 1);
  EXPECT_EQ(seen_.last_sequence, 5U);
  EXPECT_TRUE(seen_.last_refused);
  EXPECT_EQ(seen_.last_refusal, ReferenceReason::replace_too_far);
  EXPECT_STREQ(to_string(seen_.last_refusal), "replace_too_far");
  EXPECT_FALSE(seen_.runtime_active);
  TelemetryRecord record;
  TelemetryRecord newest;
  while (sink_->try_pop(record)) newest = record;
  EXPECT_EQ(newest.ref_last_refusal, static_cast<std::uint8_t>(ReferenceReason::replace_too_far));
  EXPECT_EQ(newest.ref_refusal_sequence, 5U);
  EXPECT_EQ(newest.ref_last_sequence, 5U);
  EXPECT_FALSE(newest.ref_runtime);
}

// An accepted replace: the answer in the next cycle, the new active ID in the one after (one
// page per cycle), both well before the next status period; then progress runs on it.
TEST_F(LoopReferenceStatusTest, AnAcceptedReplaceAndItsNewIdGoOutAtOnce) {
  ASSERT_TRUE(h_.start_tracking());
  ticks(200);
  after_a_burst();
  const CycleReport& r = h_.loop().last_report();
  const auto a = service_.submit(*testing::straight_path(1, 7, r.pose[0], r.pose[1], r.pose[2], 6));
  ASSERT_TRUE(a);
  EXPECT_EQ(cycles_until(ReferencePage::request, 10), 1);
  EXPECT_EQ(seen_.last_sequence, 1U);
  EXPECT_FALSE(seen_.last_refused);
  EXPECT_TRUE(seen_.runtime_active);
  EXPECT_EQ(cycles_until(ReferencePage::trajectory, 10), 1);
  EXPECT_EQ(seen_.active_id, 7U);
  ticks(150);  // 1.5 s on the new 5 m path at 0.5 m/s
  EXPECT_TRUE(seen_.runtime_active);
  EXPECT_GT(seen_.t_s, 1.3);
  EXPECT_NEAR(seen_.t_s + seen_.remaining_s, last_report_.t_s + last_report_.reference.remaining_s,
              0.02);
  TelemetryRecord record;
  TelemetryRecord newest;
  while (sink_->try_pop(record)) newest = record;
  EXPECT_TRUE(newest.ref_runtime);
  EXPECT_EQ(newest.ref_id, 7U);
  EXPECT_DOUBLE_EQ(newest.ref_remaining_s, last_report_.reference.remaining_s);
}

// A replay of the active reference's request: counted in the telemetry record, while the bus
// still says that request 1 was accepted (a replay is not an answer).
TEST_F(LoopReferenceStatusTest, AReplayIsCountedAndTheAnswerOnTheBusStays) {
  ASSERT_TRUE(h_.start_tracking());
  ticks(100);
  const CycleReport& r = h_.loop().last_report();
  const auto path = testing::straight_path(1, 7, r.pose[0], r.pose[1], r.pose[2], 6);
  ASSERT_TRUE(service_.submit(*path));
  ticks(3);
  const auto replay = service_.submit(*path);
  ASSERT_FALSE(replay);
  EXPECT_EQ(replay.error().reason, ReferenceReason::stale_sequence);
  ticks(30);  // three status periods
  EXPECT_EQ(seen_.last_sequence, 1U);
  EXPECT_FALSE(seen_.last_refused);
  EXPECT_EQ(seen_.last_refusal, ReferenceReason::ok);
  EXPECT_EQ(seen_.active_id, 7U);
  EXPECT_EQ(last_report_.reference.stale_requests, 1U);
  EXPECT_EQ(last_report_.reference.last_stale_sequence, 1U);
  TelemetryRecord record;
  TelemetryRecord newest;
  while (sink_->try_pop(record)) newest = record;
  EXPECT_EQ(newest.ref_stale_requests, 1U);
  EXPECT_EQ(newest.ref_last_sequence, 1U);
}

}  // namespace
}  // namespace tclf::firmware
