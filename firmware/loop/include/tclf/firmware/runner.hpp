#pragma once
// The periodic runner of the control loop, and the real-time set-up of the process it runs in.
//
// PeriodicRunner: absolute deadlines on a hal::Clock (start + k·period, so no drift), one unit of
// work per deadline, and a per-cycle observer. Between the deadline and the clock read there is
// nothing but the sleep itself (cyclictest's measurement window: clock_nanosleep(TIMER_ABSTIME)
// then clock_gettime). An overrun drops the deadlines already missed instead of running a burst of
// late cycles; the next deadline is the first one strictly after the end of the late cycle.
// ControlLoop::run() and tools/bench/loop-latency both run on it. No heap, no exceptions.
//
// RealTimeSetup: what cyclictest does to the system before it measures, done once at start-up by
// the firmware (and by the bench, so that it measures what ships): mlockall + stack prefault, timer
// slack 1 ns, CPU affinity, a PM QoS request on /dev/cpu_dma_latency (0 µs by default: idle CPUs
// poll instead of halting, which on a VM avoids the hypervisor's halt/wake path) and SCHED_FIFO.
#include <array>
#include <cstdint>
#include <string>

#include "tclf/hal/clock.hpp"

namespace tclf::firmware {

// One cycle as the runner saw it.
struct CycleTiming {
  std::uint64_t index = 0;            // 0 for the first cycle after start()
  hal::TimeNs deadline_ns = 0;        // planned wake-up
  hal::TimeNs woke_ns = 0;            // first clock read after the sleep
  hal::TimeNs end_ns = 0;             // clock read after the work returned
  bool overran = false;               // end_ns after the next deadline
  std::uint32_t overruns_in_row = 0;  // including this one; 0 after a cycle on time
  std::uint64_t skipped_periods = 0;  // deadlines dropped after this cycle to catch up

  [[nodiscard]] std::int64_t wake_latency_ns() const { return woke_ns - deadline_ns; }
  [[nodiscard]] std::int64_t work_ns() const { return end_ns - woke_ns; }
};

// Told about every cycle, after its work and before the next sleep (never inside the
// deadline → clock-read window). Runs in the real-time thread: it must not block or allocate.
class CycleObserver {
 public:
  virtual void on_cycle(const CycleTiming& timing) = 0;

 protected:
  CycleObserver() = default;
  CycleObserver(const CycleObserver&) = default;
  CycleObserver& operator=(const CycleObserver&) = default;
  ~CycleObserver() = default;
};

class PeriodicRunner {
 public:
  // period_ns > 0 (a non-positive period is taken as 1 ns rather than spinning on one deadline).
  PeriodicRunner(hal::Clock& clock, std::int64_t period_ns);

  // The first deadline is one period from now.
  void start();

  // One cycle: sleep to the deadline, read the clock, work(timing) with deadline_ns and woke_ns
  // set, read the clock, catch up if late, then observer->on_cycle() (observer may be null).
  template <class Work>
  const CycleTiming& run_cycle(Work&& work, CycleObserver* observer) {
    wait();
    work(static_cast<const CycleTiming&>(timing_));
    finish(observer);
    return timing_;
  }

  [[nodiscard]] hal::TimeNs next_deadline_ns() const { return deadline_ns_; }
  [[nodiscard]] std::int64_t period_ns() const { return period_ns_; }
  [[nodiscard]] std::uint64_t cycles() const { return cycles_; }
  [[nodiscard]] std::uint64_t overruns() const { return overruns_; }
  [[nodiscard]] std::uint64_t skipped_periods() const { return skipped_periods_; }

 private:
  void wait();
  void finish(CycleObserver* observer);

  hal::Clock* clock_;
  std::int64_t period_ns_;
  hal::TimeNs deadline_ns_ = 0;
  CycleTiming timing_;
  std::uint64_t cycles_ = 0;
  std::uint64_t overruns_ = 0;
  std::uint32_t overruns_in_row_ = 0;
  std::uint64_t skipped_periods_ = 0;
};

struct RealTimeRequest {
  std::int32_t rt_priority = 80;  // SCHED_FIFO 1..99; 0 = stay SCHED_OTHER
  std::int32_t cpu = -1;          // pin the calling thread to this CPU; -1 = any
  bool lock_memory = true;        // mlockall(MCL_CURRENT | MCL_FUTURE), then prefault the stack
  // /dev/cpu_dma_latency target [µs], held until the RealTimeSetup is destroyed; -1 = leave
  // power management alone (cyclictest --default-system).
  std::int32_t pm_qos_latency_us = 0;
  // prctl(PR_SET_TIMERSLACK): glibc threads start with 50 µs; the kernel ignores slack for
  // SCHED_FIFO, so this matters when FIFO is refused. 0 = leave it.
  std::uint64_t timer_slack_ns = 1;
};

// Threads the calling thread makes afterwards inherit its CPU mask. With the loop to be pinned
// to `cpu` ([loop] cpu), this takes `cpu` out of the mask (unless it is the only CPU) before the
// helpers start: the telemetry logger, the ROS 2 participant and Cyclone DDS's own threads.
// -1: nothing. tclf-controller and tools/bench/loop-latency both call it before their helpers.
void keep_helpers_off_cpu(std::int32_t cpu);

// The set-up, step by step: each step is tried even when an earlier one failed, and each says
// what it did or why not, with what to grant. Owns the PM QoS file descriptor: while it lives the
// request holds; destroying it gives the system its default back. Move-only.
class RealTimeSetup {
 public:
  enum Step : std::uint8_t { lock_memory, timer_slack, affinity, pm_qos, fifo, kSteps };
  struct StepResult {
    bool requested = false;
    bool ok = false;
    std::string detail;  // "ok: ..." or "not permitted: ... (grant ...)"
  };

  // Start-up only (allocates the detail strings). Applies to the calling thread (affinity, slack,
  // FIFO) and the whole process (memory lock); PM QoS is system-wide while held.
  static RealTimeSetup apply(const RealTimeRequest& request);

  RealTimeSetup(RealTimeSetup&& other) noexcept;
  RealTimeSetup& operator=(RealTimeSetup&& other) noexcept;
  RealTimeSetup(const RealTimeSetup&) = delete;
  RealTimeSetup& operator=(const RealTimeSetup&) = delete;
  ~RealTimeSetup();

  [[nodiscard]] const StepResult& result(Step step) const { return steps_[step]; }
  [[nodiscard]] static const char* name(Step step);

 private:
  RealTimeSetup() = default;
  std::array<StepResult, kSteps> steps_{};
  int pm_qos_fd_ = -1;
};

}  // namespace tclf::firmware
