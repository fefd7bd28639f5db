// 100,000 cycles of ControlLoop::cycle() under the allocation counter: no heap after create(),
// in every state (tracking, stopping, idle, fault and reset), with telemetry flowing, and
// through an interface loss (every send refused) and its return. And run-time references
// swapped in while TRACKING (replace, append, cancel), one refused and one replayed (counted):
// neither ReferenceService's checks, the loop's swap nor the ReferenceStatus pages they send at
// once allocate. And pose corrections handed in through CorrectionService ([localization]):
// accepted, blended and refused for every reason the loop checks, with the telemetry record
// carrying the counters.
#include <gtest/gtest.h>

#include "alloc_counter.hpp"
#include "loop_harness.hpp"
#include "reference_requests.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "test_scale.hpp"

namespace tclf::firmware {
namespace {

using testing::LoopHarness;
using Action = protocol::SupervisorAction;

// 5,000 cycles still walk every state once (disable at 2000, e-stop at 3000, enable at 3200).
const int kCycles = tclf::test::scaled(100'000, 5'000);

TEST(LoopNoAllocation, HundredThousandCyclesAllocateNothing) {
  FirmwareConfig config = testing::test_config();
  config.trajectory.duration_s = 300.0;
  auto sink = std::make_unique<TelemetrySink>();
  LoopHarness h(config, sink.get());
  ASSERT_TRUE(h.start_tracking());

  std::uint64_t tracking_cycles = 0;
  std::uint64_t fault_cycles = 0;
  std::uint64_t records = 0;
  double max_g = -1.0;
  TelemetryRecord record;
  while (sink->try_pop(record)) {
  }
  {
    tclf::test::AllocationCounter counter;
    for (int i = 0; i < kCycles; ++i) {
      // Walk the states: a disable/enable every 20 s, an e-stop + reset every 50 s.
      const int phase = i % 5000;
      if (phase == 2000) h.supervisor(Action::disable);
      if (phase == 2400) h.supervisor(Action::enable);
      if (i % 10'000 == 3000) h.supervisor(Action::estop);
      // The link goes away for 0.4 s while in FAULT, and is back before the reset.
      if (i % 10'000 == 3020) h.controller_endpoint().set_bus_state(hal::BusState::down);
      if (i % 10'000 == 3060) h.controller_endpoint().set_bus_state(hal::BusState::error_active);
      if (i % 10'000 == 3100) h.supervisor(Action::fault_reset);
      if (i % 10'000 == 3200) h.supervisor(Action::enable);
      const CycleReport r = h.tick();
      tracking_cycles += r.state == ControllerState::tracking ? 1 : 0;
      fault_cycles += r.state == ControllerState::fault ? 1 : 0;
      max_g = std::max(max_g, r.constraint_g);
      while (sink->try_pop(record)) ++records;
    }
    EXPECT_EQ(counter.count(), 0u) << "ControlLoop::cycle() allocated on the heap";
  }
  if (!tclf::test::counts_malloc()) {
    GTEST_LOG_(INFO) << "malloc is not counted in this build (ASan): only operator new was";
  }
  EXPECT_GT(tracking_cycles, static_cast<std::uint64_t>(kCycles) / 2);
  EXPECT_GT(fault_cycles, 0u);
  EXPECT_GT(h.loop().stats().send_failures, 0u);  // the link loss refused frames
  EXPECT_EQ(records, static_cast<std::uint64_t>(kCycles));
  EXPECT_LE(max_g, 0.0);
  EXPECT_LE(h.drive().max_g, 0.0);
}

TEST(LoopNoAllocation, RunTimeReferenceSwapsAllocateNothing) {
  FirmwareConfig config = testing::test_config();
  config.trajectory.duration_s = 300.0;
  config.envelope.mode = EnvelopeMode::uncertified;
  LoopHarness h(config);
  auto service = ReferenceService::create(config, h.loop().reference_channel());
  ASSERT_TRUE(service);
  ASSERT_TRUE(h.start_tracking());
  for (int i = 0; i < 200; ++i) h.tick();
  const CycleReport start = h.loop().last_report();
  const double x = start.pose[0];
  const double y = start.pose[1];
  const double th = start.pose[2];
  // Built before the counter: the requests are the transport's, not the loop's.
  const auto replace = testing::straight_path(1, 1, x, y, th, 6);
  const auto append = testing::straight_path(2, 2, x + 5.0 * std::cos(th), y + 5.0 * std::sin(th),
                                             th, 6, StartMode::append);
  const auto cancel = testing::cancel_request(3);
  const auto far = testing::straight_path(4, 4, x, y, th, 6);  // metres behind by then: refused
  hal::VirtualCanEndpointConfig only_reference;
  only_reference.filters[0] = {
      protocol::message_info(protocol::MessageKind::reference_status).can_id, 0x7FF, false};
  only_reference.filter_count = 1;
  hal::VirtualCanEndpoint* listener = *h.bus().attach(only_reference);
  // Its receive queue holds 256 frames: drained before the refusal, and after it.
  int pages = 0;
  bool refusal_seen = false;
  const auto drain = [&] {
    hal::CanFrame frame;
    while (listener->receive(frame, 0).ok()) {
      const auto d = protocol::decode_reference_status(frame);
      pages += d ? 1 : 0;
      refusal_seen = refusal_seen || (d && d->msg.last_refused);
    }
  };
  bool accepted[3] = {false, false, false};
  bool refused = false;
  bool replaced = false;
  bool appended = false;
  bool cancelled = false;
  bool replayed = false;
  bool replay_counted = false;
  CycleReport r;
  {
    tclf::test::AllocationCounter counter;
    accepted[0] = service->submit(*replace).has_value();
    r = h.tick();
    replaced = r.reference.runtime_active && r.reference.active_id == 1;
    accepted[1] = service->submit(*append).has_value();
    for (int i = 0; i < 3000 && r.reference.active_id != 2; ++i) r = h.tick();
    appended = r.reference.active_id == 2 && r.state == ControllerState::tracking;
    for (int i = 0; i < 300; ++i) r = h.tick();
    const double remaining_before_s = r.reference.remaining_s;
    accepted[2] = service->submit(*cancel).has_value();
    for (int i = 0; i < 20; ++i) r = h.tick();
    cancelled = !r.reference.staged && r.reference.remaining_s < remaining_before_s - 2.0;
    drain();
    refused = !service->submit(*far).has_value();
    r = h.tick();
    drain();
    replayed = !service->submit(*append).has_value();  // counted, not an answer
    r = h.tick();
    replay_counted = r.reference.stale_requests == 1 && r.reference.last_sequence == 4;
    for (int i = 0; i < 3000 && r.state != ControllerState::idle; ++i) r = h.tick();
    EXPECT_EQ(counter.count(), 0u) << "a reference swap or its checks allocated on the heap";
  }
  EXPECT_TRUE(accepted[0] && accepted[1] && accepted[2]);
  EXPECT_TRUE(replaced);
  EXPECT_TRUE(appended);
  EXPECT_TRUE(cancelled);
  EXPECT_TRUE(refused);
  EXPECT_TRUE(replayed);
  EXPECT_TRUE(replay_counted);
  // The pages went out under the counter, the refusal's at once.
  EXPECT_GT(pages, 30);
  EXPECT_TRUE(refusal_seen);
  EXPECT_EQ(r.state, ControllerState::idle);
  EXPECT_LE(h.drive().max_g, 0.0);
}

TEST(LoopNoAllocation, PoseCorrectionsAllocateNothing) {
  FirmwareConfig config = testing::test_config();
  config.trajectory.duration_s = 300.0;
  config.localization.mode = LocalizationMode::report;
  auto sink = std::make_unique<TelemetrySink>();
  LoopHarness h(config, sink.get());
  ASSERT_NE(h.loop().correction_channel(), nullptr);
  CorrectionService service(LocalizationParams{}, *h.loop().correction_channel());
  ASSERT_TRUE(h.start_tracking());
  std::array<CycleReport, 32> ring{};  // the reports of the last 32 cycles (stamps, poses)
  TelemetryRecord record;
  CycleReport r;
  const int cycles = tclf::test::scaled(20'000, 3'000);
  {
    tclf::test::AllocationCounter counter;
    for (int i = 0; i < cycles; ++i) {
      r = h.tick();
      ring[static_cast<std::size_t>(i % 32)] = r;
      // Every 10th cycle (10 Hz) a correction 150 ms late, 2 cm off; every 7th of those one
      // the loop refuses: too old, from the future, or a jump.
      if (i < 32 || i % 10 != 0) continue;
      const CycleReport& then = ring[static_cast<std::size_t>((i - 15) % 32)];
      PoseCorrection c;
      c.stamp_ns = then.now_ns;
      c.map_pose = {then.pose[0] + 0.02, then.pose[1], then.pose[2]};
      c.covariance = {1e-4, 0.0, 0.0, 1e-4, 0.0, 1e-4};
      c.sequence = static_cast<std::uint32_t>(i);
      const int kind = (i / 10) % 21;
      if (kind == 7) c.stamp_ns -= 2'000'000'000;             // too old
      if (kind == 14) c.stamp_ns = r.now_ns + 1'000'000'000;  // from the future
      if (kind == 20) c.map_pose.x_m += 5.0;                  // a jump
      if (kind == 3) c.covariance[0] = -1.0;                  // refused off-thread
      (void)service.submit(c);
      while (sink->try_pop(record)) {
      }
    }
    EXPECT_EQ(counter.count(), 0u) << "a pose correction or its checks allocated on the heap";
  }
  const LocalizationCounters& n = r.localization.counters;
  EXPECT_GT(n.accepted, static_cast<std::uint64_t>(cycles) / 20);
  for (CorrectionRefusal reason :
       {CorrectionRefusal::too_old, CorrectionRefusal::from_future,
        CorrectionRefusal::jump_too_large, CorrectionRefusal::bad_covariance}) {
    EXPECT_GT(n.refused[static_cast<std::size_t>(reason)], 0u) << to_string(reason);
  }
  EXPECT_EQ(r.state, ControllerState::tracking);
  EXPECT_LE(h.drive().max_g, 0.0);
}

}  // namespace
}  // namespace tclf::firmware
