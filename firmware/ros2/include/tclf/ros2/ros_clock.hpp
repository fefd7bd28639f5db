#pragma once
// ROS time against the loop clock. ROS 2 stamps are CLOCK_REALTIME (rclcpp's system clock); the
// loop runs on the hal clock (CLOCK_MONOTONIC on the chair). Their offset is read at every
// conversion, never kept: an NTP step after boot (a chair without an RTC boots in 1970) moves
// CLOCK_REALTIME, and a kept offset would shift every stamp published after it and put a pose
// correction at the wrong loop time. A conversion is two clock reads (vDSO on Linux): no
// allocation, no lock, no system call, so the loop's thread may convert too.
#include <cstdint>

#include "tclf/hal/clock.hpp"
#include "tclf/ros2/messages.hpp"

namespace tclf::ros2 {

// CLOCK_REALTIME now [ns].
[[nodiscard]] std::int64_t realtime_now_ns();

class RosClock {
 public:
  // ROS time now [ns]: CLOCK_REALTIME, or a test's clock that steps.
  using RealtimeSource = std::int64_t (*)();

  explicit RosClock(const hal::Clock& loop_clock, RealtimeSource realtime = &realtime_now_ns)
      : loop_(&loop_clock), realtime_(realtime) {}

  [[nodiscard]] std::int64_t ros_now_ns() const { return realtime_(); }
  // Loop clock minus ROS time, read now.
  [[nodiscard]] std::int64_t offset_ns() const { return loop_->now_ns() - realtime_(); }
  // A loop-clock time as a ROS stamp, and a ROS stamp on the loop clock.
  [[nodiscard]] RosTime to_ros(hal::TimeNs loop_ns) const { return from_ns(loop_ns - offset_ns()); }
  [[nodiscard]] hal::TimeNs to_loop_ns(RosTime stamp) const { return to_ns(stamp) + offset_ns(); }

 private:
  const hal::Clock* loop_;
  RealtimeSource realtime_;
};

}  // namespace tclf::ros2
