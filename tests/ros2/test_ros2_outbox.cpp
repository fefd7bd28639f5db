// The hand-over from the control loop to the transport's thread (outbox.hpp): the loop's side
// never waits and never allocates; the reader sees whole values only, the newest one, once.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "alloc_counter.hpp"
#include "tclf/ros2/outbox.hpp"
#include "test_scale.hpp"

namespace {

using namespace tclf::ros2;

TEST(LatestValue, TheNewestOnceThenNothing) {
  LatestValue<OdometrySample> box;
  OdometrySample out;
  EXPECT_FALSE(box.take(out));
  for (int i = 1; i <= 3; ++i) {
    OdometrySample o;
    o.x_m = i;
    box.post(o);
  }
  ASSERT_TRUE(box.take(out));
  EXPECT_EQ(out.x_m, 3.0);
  EXPECT_FALSE(box.take(out));
}

// A writer posts values whose fields all equal a counter; a reader on another thread must never
// see a mix (torn) nor an older value after a newer one.
TEST(LatestValue, ConcurrentReadsAreWholeAndInOrder) {
  LatestValue<OdometrySample> box;
  const int posts = tclf::test::scaled(200000, 1000);
  std::atomic<bool> done{false};
  std::thread writer([&] {
    for (int i = 1; i <= posts; ++i) {
      OdometrySample o;
      o.x_m = o.y_m = o.heading_rad = o.v_mps = o.omega_radps = i;
      box.post(o);
    }
    done = true;
  });
  double last = 0.0;
  int torn = 0, backwards = 0, taken = 0;
  OdometrySample out;
  for (;;) {
    // done read before the take: once it is set, a failed take means nothing more will come.
    const bool finished = done.load();
    if (!box.take(out)) {
      if (finished) break;
      continue;
    }
    ++taken;
    torn += !(out.y_m == out.x_m && out.heading_rad == out.x_m && out.v_mps == out.x_m &&
              out.omega_radps == out.x_m);
    backwards += out.x_m <= last;
    last = out.x_m;
  }
  writer.join();
  EXPECT_EQ(torn, 0);
  EXPECT_EQ(backwards, 0);
  EXPECT_GT(taken, 0);
  EXPECT_EQ(last, static_cast<double>(posts));
}

TEST(Outbox, TheLoopSideAllocatesNothing) {
  auto outbox = std::make_unique<Outbox>();
  OdometrySample o;
  ControllerDiagnostics d;
  RequestResult r;
  tclf::test::AllocationCounter counter;
  for (int i = 0; i < 1000; ++i) {
    outbox->post_odometry(o);
    outbox->post_diagnostics(d);
    outbox->post_result(r);
    outbox->take_result(r);
  }
  EXPECT_EQ(counter.count(), 0u);
}

TEST(Outbox, AFullResultQueueCountsWhatItDrops) {
  auto outbox = std::make_unique<Outbox>();
  RequestResult r;
  for (std::uint32_t i = 0; i < kResultQueueCapacity + 5; ++i) {
    r.request_seq = i;
    outbox->post_result(r);
  }
  EXPECT_EQ(outbox->results_dropped(), 5u);
  RequestResult out;
  ASSERT_TRUE(outbox->take_result(out));
  EXPECT_EQ(out.request_seq, 0u);  // in order, the oldest first
}

}  // namespace
