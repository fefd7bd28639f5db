#pragma once
// The control loop's side of the ROS 2 transport: a CycleObserver (runner.hpp) that, after each
// cycle and in the loop's thread, reads the loop's last report and posts into the Outbox
//   odometry     every ros2.odom_period_ms (odom frame, wheel odometry's own twist)
//   diagnostics  every ros2.diagnostics_period_ms: state, active faults by name from the fault
//                table, the certificate of W, the drives, loop timing since the previous one
// (the one schedule of both: the participant publishes each post, with its stamp) and, every
// cycle, the odometry on the loop clock for ReferenceFrontEnd's tf corrections. All
// wait-free copies into fixed buffers: no DDS call, no allocation, no system call, no lock. Then
// it hands the cycle to the next observer (the systemd heartbeat). The loop's cycle is not
// touched: it reads what ControlLoop already reports.
#include <array>
#include <cstdint>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/control_loop.hpp"
#include "tclf/firmware/runner.hpp"
#include "tclf/ros2/outbox.hpp"
#include "tclf/ros2/reference_front_end.hpp"
#include "tclf/ros2/ros_clock.hpp"

namespace tclf::ros2 {

class LoopFeed final : public firmware::CycleObserver {
 public:
  // clock: stamps what it posts in ROS time (the offset read at each post).
  LoopFeed(const firmware::FirmwareConfig& config, const firmware::ControlLoop& loop,
           Outbox& outbox, LatestValue<LoopOdometry>& odometry, RosClock clock,
           firmware::CycleObserver* next);

  void on_cycle(const firmware::CycleTiming& timing) override;

 private:
  void post_odometry(const firmware::CycleReport& r);
  void post_diagnostics(const firmware::CycleReport& r);
  void fill_drive(const firmware::CycleReport& r);

  const firmware::ControlLoop* loop_;
  Outbox* outbox_;
  LatestValue<LoopOdometry>* odometry_;
  firmware::CycleObserver* next_;
  RosClock clock_;
  std::int64_t odom_period_ns_;
  std::int64_t diagnostics_period_ns_;
  std::int64_t next_odom_ns_ = 0;
  std::int64_t next_diagnostics_ns_ = 0;
  bool started_ = false;
  bool certified_ = false;
  std::array<double, 6> pose_variance_{};  // ros2.odom_pose_variance, and 1e6 for z, roll, pitch
  std::array<double, 6> twist_variance_{};
  std::int64_t latency_max_ns_ = 0;  // since the last diagnostics
  std::int64_t compute_max_ns_ = 0;
  ControllerDiagnostics diagnostics_{};  // the constant texts filled at construction
};

}  // namespace tclf::ros2
