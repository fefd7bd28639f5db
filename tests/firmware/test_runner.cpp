// PeriodicRunner on a scripted clock (no wall time): absolute deadlines on the period grid, the
// catch-up after an overrun (every deadline at or before the end of the late cycle is dropped),
// the observer told about every cycle, and no heap in the steady state. Then ControlLoop::run()
// on the simulated clock: it runs on the runner and its observer sees every cycle it runs, and
// a run-time reference checked on another thread swaps in without the heap.
#include <gtest/gtest.h>
#include <sched.h>

#include <array>
#include <atomic>
#include <cstdint>
#include <thread>
#include <vector>

#include "alloc_counter.hpp"
#include "loop_harness.hpp"
#include "reference_requests.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/firmware/runner.hpp"
#include "tclf/hal/clock.hpp"

namespace tclf::firmware {
namespace {

constexpr std::int64_t kPeriodNs = 1'000'000;
constexpr hal::TimeNs kStartNs = 5'000'000'000;

// Time moves only by script: a sleep ends wake_delay_ns after its deadline (or at once, plus the
// delay, when the deadline has passed); the work advances the clock by whatever the test says.
class ScriptedClock final : public hal::Clock {
 public:
  [[nodiscard]] hal::TimeNs now_ns() const override { return now_ns_; }
  void sleep_until_ns(hal::TimeNs deadline_ns) override {
    if (deadline_ns > now_ns_) now_ns_ = deadline_ns;
    now_ns_ += wake_delay_ns;
    ++sleeps;
  }
  void advance_ns(std::int64_t dt_ns) { now_ns_ += dt_ns; }

  std::int64_t wake_delay_ns = 0;
  std::uint64_t sleeps = 0;

 private:
  hal::TimeNs now_ns_ = kStartNs;
};

// Keeps the last timings in a fixed ring: observing never allocates.
class RecordingObserver final : public CycleObserver {
 public:
  void on_cycle(const CycleTiming& timing) override {
    last[calls % last.size()] = timing;
    ++calls;
  }
  std::array<CycleTiming, 64> last{};
  std::uint64_t calls = 0;
};

TEST(PeriodicRunner, DeadlinesStayOnThePeriodGridAndTheObserverSeesEachCycle) {
  ScriptedClock clock;
  clock.wake_delay_ns = 7'000;
  PeriodicRunner runner(clock, kPeriodNs);
  RecordingObserver observer;
  runner.start();
  for (std::uint64_t k = 0; k < 1000; ++k) {
    hal::TimeNs seen_deadline = 0;
    hal::TimeNs seen_woke = 0;
    const CycleTiming& t = runner.run_cycle(
        [&](const CycleTiming& started) {
          seen_deadline = started.deadline_ns;
          seen_woke = started.woke_ns;
          clock.advance_ns(100'000);  // 100 µs of work
        },
        &observer);
    // No drift: deadline k is start + (k + 1)·period, whatever the wake delay and the work.
    const hal::TimeNs expected_deadline = kStartNs + static_cast<std::int64_t>(k + 1) * kPeriodNs;
    ASSERT_EQ(t.deadline_ns, expected_deadline) << "cycle " << k;
    EXPECT_EQ(seen_deadline, expected_deadline);  // the work is told the same deadline
    EXPECT_EQ(seen_woke, expected_deadline + 7'000);
    EXPECT_EQ(t.index, k);
    EXPECT_EQ(t.wake_latency_ns(), 7'000);
    EXPECT_EQ(t.work_ns(), 100'000);
    EXPECT_FALSE(t.overran);
    EXPECT_EQ(t.skipped_periods, 0u);
    EXPECT_EQ(observer.calls, k + 1);
    EXPECT_EQ(observer.last[k % observer.last.size()].deadline_ns, expected_deadline);
  }
  EXPECT_EQ(runner.cycles(), 1000u);
  EXPECT_EQ(runner.overruns(), 0u);
  EXPECT_EQ(clock.sleeps, 1000u);
}

TEST(PeriodicRunner, OverrunDropsTheMissedDeadlinesAndKeepsTheGrid) {
  ScriptedClock clock;
  PeriodicRunner runner(clock, kPeriodNs);
  runner.start();
  // Cycle 0 on time; cycle 1 works 2.5 periods, so the deadlines 1 + P and 1 + 2P are missed.
  (void)runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(10'000); }, nullptr);
  const CycleTiming late =
      runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(2'500'000); }, nullptr);
  EXPECT_TRUE(late.overran);
  EXPECT_EQ(late.skipped_periods, 2u);
  EXPECT_EQ(late.overruns_in_row, 1u);
  // Next deadline: the first grid point after the end (start + 2P + 2.5P → start + 5P).
  EXPECT_EQ(runner.next_deadline_ns(), kStartNs + 5 * kPeriodNs);
  EXPECT_GT(runner.next_deadline_ns(), late.end_ns);
  const CycleTiming after =
      runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(10'000); }, nullptr);
  EXPECT_EQ(after.deadline_ns, kStartNs + 5 * kPeriodNs);
  EXPECT_EQ(after.wake_latency_ns(), 0);  // a real sleep, not a late burst
  EXPECT_FALSE(after.overran);
  EXPECT_EQ(after.overruns_in_row, 0u);
  EXPECT_EQ(runner.overruns(), 1u);
  EXPECT_EQ(runner.skipped_periods(), 2u);
}

// The boundary where run() and the old bench loop differed (`<=` against `<`): a late cycle that
// ends exactly on a grid point drops that deadline too, so the next cycle still sleeps a period.
TEST(PeriodicRunner, LateCycleEndingExactlyOnAGridPointSkipsThatDeadline) {
  ScriptedClock clock;
  PeriodicRunner runner(clock, kPeriodNs);
  runner.start();
  const CycleTiming late =
      runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(2 * kPeriodNs); }, nullptr);
  ASSERT_EQ(late.end_ns, kStartNs + 3 * kPeriodNs);
  EXPECT_TRUE(late.overran);
  EXPECT_EQ(late.skipped_periods, 2u);
  EXPECT_EQ(runner.next_deadline_ns(), kStartNs + 4 * kPeriodNs);
  const CycleTiming next = runner.run_cycle([](const CycleTiming&) {}, nullptr);
  EXPECT_EQ(next.woke_ns - late.end_ns, kPeriodNs);  // slept one full period
}

// Ending exactly on the next deadline is on time: that deadline is kept, no overrun counted.
TEST(PeriodicRunner, CycleEndingExactlyOnTheNextDeadlineIsOnTime) {
  ScriptedClock clock;
  PeriodicRunner runner(clock, kPeriodNs);
  runner.start();
  const CycleTiming t =
      runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(kPeriodNs); }, nullptr);
  EXPECT_FALSE(t.overran);
  EXPECT_EQ(t.skipped_periods, 0u);
  EXPECT_EQ(runner.next_deadline_ns(), kStartNs + 2 * kPeriodNs);
}

TEST(PeriodicRunner, OverrunsInRowCountUpAndResetOnACycleOnTime) {
  ScriptedClock clock;
  PeriodicRunner runner(clock, kPeriodNs);
  runner.start();
  for (std::uint32_t k = 1; k <= 3; ++k) {
    const CycleTiming t =
        runner.run_cycle([&](const CycleTiming&) { clock.advance_ns(1'500'000); }, nullptr);
    EXPECT_TRUE(t.overran);
    EXPECT_EQ(t.overruns_in_row, k);
  }
  const CycleTiming ok = runner.run_cycle([](const CycleTiming&) {}, nullptr);
  EXPECT_EQ(ok.overruns_in_row, 0u);
  EXPECT_EQ(runner.overruns(), 3u);
}

TEST(PeriodicRunner, ANonPositivePeriodDoesNotSpinOnOneDeadline) {
  ScriptedClock clock;
  PeriodicRunner runner(clock, 0);
  EXPECT_EQ(runner.period_ns(), 1);
  runner.start();
  const CycleTiming a = runner.run_cycle([](const CycleTiming&) {}, nullptr);
  const CycleTiming b = runner.run_cycle([](const CycleTiming&) {}, nullptr);
  EXPECT_GT(b.deadline_ns, a.deadline_ns);
}

TEST(PeriodicRunner, SteadyCyclesAllocateNothing) {
  ScriptedClock clock;
  clock.wake_delay_ns = 3'000;
  PeriodicRunner runner(clock, kPeriodNs);
  RecordingObserver observer;
  runner.start();
  std::uint64_t work_calls = 0;
  tclf::test::AllocationCounter counter;
  for (int k = 0; k < 100'000; ++k) {
    // Every 1000th cycle overruns, so the catch-up path is counted too.
    const std::int64_t work = k % 1000 == 999 ? 3 * kPeriodNs : 50'000;
    (void)runner.run_cycle(
        [&](const CycleTiming&) {
          clock.advance_ns(work);
          ++work_calls;
        },
        &observer);
  }
  EXPECT_EQ(counter.count(), 0u) << "the runner allocated on the heap";
  EXPECT_EQ(work_calls, 100'000u);
  EXPECT_EQ(observer.calls, 100'000u);
  EXPECT_EQ(runner.overruns(), 100u);
}

// ControlLoop::run() on the simulated clock: its observer sees every cycle run() runs (the
// controlled stop's too), in order, on the period grid; run() allocates nothing in steady state.
class LoopRunObserver : public CycleObserver {
 public:
  LoopRunObserver(testing::DriveStub& drive, std::int64_t period_ns, std::atomic<bool>& stop)
      : drive_(drive), period_ns_(period_ns), stop_(stop) {}
  virtual ~LoopRunObserver() = default;
  LoopRunObserver(const LoopRunObserver&) = delete;
  LoopRunObserver& operator=(const LoopRunObserver&) = delete;

  void on_cycle(const CycleTiming& timing) override {
    drive_.step(timing.end_ns, period_ns_);
    if (timing.index != calls) contiguous = false;
    if (calls > 0 && timing.deadline_ns - last_deadline_ns != period_ns_) on_grid = false;
    last_deadline_ns = timing.deadline_ns;
    ++calls;
    if (calls == 100) counter.reset();
    at_cycle(calls);
    if (calls == 400) {
      allocations_100_to_400 = counter.count();
      stop_.store(true, std::memory_order_release);
    }
  }

  std::uint64_t calls = 0;
  bool contiguous = true;
  bool on_grid = true;
  hal::TimeNs last_deadline_ns = 0;
  tclf::test::AllocationCounter counter;
  std::uint64_t allocations_100_to_400 = ~0ULL;

 protected:
  virtual void at_cycle(std::uint64_t /*calls*/) {}

 private:
  testing::DriveStub& drive_;
  std::int64_t period_ns_;
  std::atomic<bool>& stop_;
};

// The helpers (logger, ROS 2 participant, Cyclone DDS) inherit the mask of the thread that
// starts them: without the loop's CPU, unless it is the only one.
TEST(KeepHelpersOffCpu, ThreadsMadeAfterwardsAvoidTheLoopsCpu) {
  std::thread([] {
    cpu_set_t before;
    ASSERT_EQ(::sched_getaffinity(0, sizeof before, &before), 0);
    int loop_cpu = -1;
    for (int c = CPU_SETSIZE - 1; c >= 0 && loop_cpu < 0; --c) {
      if (CPU_ISSET(c, &before)) loop_cpu = c;
    }
    keep_helpers_off_cpu(loop_cpu);
    cpu_set_t helper{};
    std::thread([&helper] { (void)::sched_getaffinity(0, sizeof helper, &helper); }).join();
    if (CPU_COUNT(&before) == 1) {
      EXPECT_TRUE(CPU_EQUAL(&helper, &before)) << "the only CPU stays";
    } else {
      EXPECT_FALSE(CPU_ISSET(loop_cpu, &helper));
      EXPECT_EQ(CPU_COUNT(&helper), CPU_COUNT(&before) - 1);
    }
    keep_helpers_off_cpu(-1);  // -1: nothing
    cpu_set_t after{};
    (void)::sched_getaffinity(0, sizeof after, &after);
    EXPECT_TRUE(CPU_EQUAL(&after, &helper));
  }).join();
}

TEST(ControlLoopRun, RunsOnTheRunnerAndItsObserverSeesEveryCycle) {
  testing::LoopHarness h;
  ControlLoop* loop = &h.loop();
  std::atomic<bool> stop{false};
  LoopRunObserver observer(h.drive(), loop->period_ns(), stop);
  loop->run(stop, &observer);

  EXPECT_GE(observer.calls, 400u);  // 400, then the controlled stop's cycles
  EXPECT_EQ(observer.calls, loop->stats().wake_latency.count())
      << "every cycle run() ran reached the observer";
  EXPECT_TRUE(observer.contiguous);
  EXPECT_TRUE(observer.on_grid);
  EXPECT_EQ(loop->stats().overruns, 0u);
  EXPECT_EQ(observer.allocations_100_to_400, 0u) << "run() allocated in steady state";
}

// The same, with a ReferenceService on its own thread: at cycle 150 the loop waits (spinning,
// no heap) for the service to accept a replace, which swaps in at the next cycle. Counted over
// cycles 100 to 400, both threads: nothing allocates.
class SwapObserver final : public LoopRunObserver {
 public:
  using LoopRunObserver::LoopRunObserver;

  std::atomic<bool> submit_now{false};
  std::atomic<bool> submitted{false};

 private:
  void at_cycle(std::uint64_t n) override {
    if (n != 150) return;
    submit_now.store(true, std::memory_order_release);
    while (!submitted.load(std::memory_order_acquire)) {
    }
  }
};

TEST(ControlLoopRun, ARunTimeReferenceSwapsInWithoutTheHeap) {
  FirmwareConfig config = testing::test_config();
  config.envelope.mode = EnvelopeMode::uncertified;
  testing::LoopHarness h(config);
  ControlLoop* loop = &h.loop();
  auto service = ReferenceService::create(config, loop->reference_channel());
  ASSERT_TRUE(service.has_value());
  const auto& p = config.trajectory.initial_pose;
  const auto request = testing::straight_path(1, 3, p[0], p[1], p[2], 6);
  std::atomic<bool> stop{false};
  SwapObserver observer(h.drive(), loop->period_ns(), stop);
  bool accepted = false;
  std::thread transport([&] {
    while (!observer.submit_now.load(std::memory_order_acquire)) {
    }
    accepted = service->submit(*request).has_value();
    observer.submitted.store(true, std::memory_order_release);
  });
  loop->run(stop, &observer);
  transport.join();

  EXPECT_TRUE(accepted);
  EXPECT_TRUE(loop->last_report().reference.runtime_active);
  EXPECT_EQ(loop->last_report().reference.active_id, 3u);
  EXPECT_EQ(observer.allocations_100_to_400, 0u) << "a swap or its checks allocated";
}

}  // namespace
}  // namespace tclf::firmware
