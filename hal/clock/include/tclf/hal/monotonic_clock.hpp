#pragma once
// The real clock: CLOCK_MONOTONIC, slept on with clock_nanosleep(TIMER_ABSTIME) so that a loop
// that sleeps to "previous deadline + period" does not drift.
#include "tclf/hal/clock.hpp"

namespace tclf::hal {

class MonotonicClock final : public Clock {
 public:
  [[nodiscard]] TimeNs now_ns() const override;
  // Absolute sleep; EINTR (a signal) is retried, so it returns only at or after the deadline.
  void sleep_until_ns(TimeNs deadline_ns) override;
};

// CLOCK_MONOTONIC now [ns], without a Clock object (for backends that stamp their own events).
[[nodiscard]] TimeNs monotonic_now_ns();

}  // namespace tclf::hal
