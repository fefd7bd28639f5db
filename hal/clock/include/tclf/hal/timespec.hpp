#pragma once
// POSIX timespec <-> TimeNs, for the backends that talk to the kernel (the monotonic clock and
// SocketCAN's receive stamps and poll timeouts). Not for core/ or firmware/: they see TimeNs only.
#include <ctime>

#include "tclf/hal/clock.hpp"

namespace tclf::hal {

inline constexpr TimeNs kNsPerSecond = 1'000'000'000;

[[nodiscard]] inline TimeNs to_ns(const timespec& ts) {
  return static_cast<TimeNs>(ts.tv_sec) * kNsPerSecond + static_cast<TimeNs>(ts.tv_nsec);
}

[[nodiscard]] inline timespec to_timespec(TimeNs t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / kNsPerSecond);
  ts.tv_nsec = static_cast<long>(t_ns % kNsPerSecond);
  return ts;
}

}  // namespace tclf::hal
