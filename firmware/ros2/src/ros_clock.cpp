#include "tclf/ros2/ros_clock.hpp"

#include <time.h>

namespace tclf::ros2 {

std::int64_t realtime_now_ns() {
  timespec ts{};
  clock_gettime(CLOCK_REALTIME, &ts);
  return static_cast<std::int64_t>(ts.tv_sec) * 1'000'000'000 + ts.tv_nsec;
}

}  // namespace tclf::ros2
