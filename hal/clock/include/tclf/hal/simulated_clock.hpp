#pragma once
// Lock-step clock for tests and SIL (the PX4 SITL idea): time moves only when someone moves it.
// advance_ns()/set_ns() move it forward; sleep_until_ns() jumps straight to the deadline, so a
// control loop that "sleeps" one period makes one period of simulated time pass, at once.
// Never goes backwards. Reads and writes are atomic, so a SIL runner thread may drive it while
// another thread reads it.
#include <atomic>

#include "tclf/hal/clock.hpp"

namespace tclf::hal {

class SimulatedClock final : public Clock {
 public:
  explicit SimulatedClock(TimeNs start_ns = 0) : now_ns_(start_ns) {}

  [[nodiscard]] TimeNs now_ns() const override { return now_ns_.load(std::memory_order_acquire); }

  // Lock-step: the sleep takes no wall time; the simulated time becomes the deadline.
  void sleep_until_ns(TimeNs deadline_ns) override { set_ns(deadline_ns); }

  // Move forward by dt_ns (negative values are ignored: the clock is monotonic).
  void advance_ns(TimeNs dt_ns) {
    if (dt_ns > 0) {
      now_ns_.fetch_add(dt_ns, std::memory_order_acq_rel);
    }
  }

  // Jump to t_ns if that is later than now; returns false (and leaves the time) if it is earlier.
  bool set_ns(TimeNs t_ns) {
    TimeNs current = now_ns_.load(std::memory_order_acquire);
    while (t_ns > current) {
      if (now_ns_.compare_exchange_weak(current, t_ns, std::memory_order_acq_rel)) {
        return true;
      }
    }
    return t_ns == current;
  }

 private:
  std::atomic<TimeNs> now_ns_;
};

}  // namespace tclf::hal
