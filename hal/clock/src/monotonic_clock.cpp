#include "tclf/hal/monotonic_clock.hpp"

#include <cerrno>
#include <ctime>

#include "tclf/hal/timespec.hpp"

namespace tclf::hal {

TimeNs monotonic_now_ns() {
  timespec ts{};
  // CLOCK_MONOTONIC cannot fail with a valid pointer; a zero time is the safe fallback.
  if (clock_gettime(CLOCK_MONOTONIC, &ts) != 0) {
    return 0;
  }
  return to_ns(ts);
}

TimeNs MonotonicClock::now_ns() const { return monotonic_now_ns(); }

void MonotonicClock::sleep_until_ns(TimeNs deadline_ns) {
  if (deadline_ns <= 0) {
    return;
  }
  const timespec deadline = to_timespec(deadline_ns);
  // TIMER_ABSTIME: a retry after EINTR sleeps to the same deadline, so no drift accumulates.
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &deadline, nullptr) == EINTR) {
  }
}

}  // namespace tclf::hal
