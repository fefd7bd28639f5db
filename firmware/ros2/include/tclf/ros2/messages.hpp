#pragma once
// The plain structs the ROS 2 transport hands over: what comes in (paths, corrections) decoded
// into fixed capacity, and what goes out (odometry, diagnostics, request results) before it is
// encoded. No DDS type appears here, so the firmware side links none.
//
// Units: metres, radians, seconds; angles in (−π, π]; planar poses (x, y, heading) in the frame
// the config names (map_frame for paths and corrections, odom_frame for odometry).
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

namespace tclf::ros2 {

// Poses of a path held at most; a longer path is refused before it is decoded (too_many_points).
// The capacity of the firmware's run-time references (core's kMaxReferencePoints).
inline constexpr std::size_t kMaxPathPoses = 512;
inline constexpr std::size_t kNameCapacity = 64;   // frame ids and short names, with the NUL
inline constexpr std::size_t kTextCapacity = 256;  // messages for people, with the NUL
using Name = std::array<char, kNameCapacity>;
using Text = std::array<char, kTextCapacity>;

// builtin_interfaces/msg/Time: ROS time (the system clock unless the graph runs on sim time).
struct RosTime {
  std::int32_t sec = 0;
  std::uint32_t nanosec = 0;  // [0, 1e9)
  friend bool operator==(const RosTime&, const RosTime&) = default;
};
[[nodiscard]] constexpr std::int64_t to_ns(RosTime t) {
  return static_cast<std::int64_t>(t.sec) * 1'000'000'000 + static_cast<std::int64_t>(t.nanosec);
}
[[nodiscard]] constexpr RosTime from_ns(std::int64_t ns) {
  std::int64_t sec = ns / 1'000'000'000;
  std::int64_t rest = ns % 1'000'000'000;
  if (rest < 0) {
    rest += 1'000'000'000;
    sec -= 1;
  }
  return {static_cast<std::int32_t>(sec), static_cast<std::uint32_t>(rest)};
}
// CLOCK_REALTIME now, as ROS 2's system clock reads it. Allocation-free; safe in any thread.
[[nodiscard]] RosTime ros_now();

// ------------------------------------------------------------------------------------------ in

// One pose of a path. The heading is the yaw of the pose's quaternion; a zero quaternion (what
// many planners leave in untimed paths) gives has_heading = false.
struct PathPose {
  double t_s = 0.0;  // timed: stamp − first pose's stamp; untimed: 0
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  bool has_heading = false;
};

enum class RequestKind : std::uint8_t { timed = 1, untimed = 2 };  // TrajectoryRequestResult

// How a path starts: the path topics replace the running reference, their append variants
// continue it. An empty path on any of them is a cancel (docs/ros2.md).
enum class PathMode : std::uint8_t { replace, append };

// A nav_msgs/msg/Path from a timed-path topic (each pose's header.stamp is its time) or from an
// untimed-path topic (poses only, followed at cruise_mps).
struct PathRequest {
  RequestKind kind = RequestKind::timed;
  PathMode mode = PathMode::replace;
  std::uint32_t request_seq = 0;  // requests received on either topic, this one included
  RosTime stamp;                  // the Path's header.stamp: how its sender knows the answer
  RosTime start;                  // timed: poses[0].header.stamp, the time of t_s = 0
  double cruise_mps = 0.0;        // untimed: ros2.cruise_speed_mps
  std::size_t count = 0;
  std::array<PathPose, kMaxPathPoses> poses{};
};

// The map → odom correction: from tf (map_frame → odom_frame), or the chair's pose in the map
// (base_in_map, e.g. amcl_pose), which the receiver turns into map → odom with its odometry at
// the same stamp.
enum class CorrectionKind : std::uint8_t { map_to_odom, base_in_map };

struct PoseCorrection {
  CorrectionKind kind = CorrectionKind::map_to_odom;
  RosTime stamp;
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  // base_in_map: the (x, y, yaw) block of the 6×6 covariance (row-major 3×3); zero from tf.
  std::array<double, 9> covariance{};
};

// ----------------------------------------------------------------------------------------- out

// The chair's odometry in odom_frame, and its twist in base_frame (nav_msgs/msg/Odometry).
struct OdometrySample {
  RosTime stamp;  // when the wheels were read
  double x_m = 0.0;
  double y_m = 0.0;
  double heading_rad = 0.0;
  double v_mps = 0.0;
  double omega_radps = 0.0;
  // The diagonals of pose.covariance (x, y, z [m²], roll, pitch, yaw [rad²]) and of
  // twist.covariance (vx, vy, vz [(m/s)²], wx, wy, wz [(rad/s)²]).
  std::array<double, 6> pose_variance{};
  std::array<double, 6> twist_variance{};
};

// diagnostic_msgs/msg/DiagnosticStatus levels.
enum class DiagLevel : std::uint8_t { ok = 0, warn = 1, error = 2, stale = 3 };

inline constexpr std::size_t kMaxFaultNames = 16;

struct LoopTiming {
  std::int64_t period_ns = 0;
  std::int64_t latency_max_ns = 0;  // largest wake-up lateness since the last report
  std::int64_t compute_max_ns = 0;  // largest cycle compute time since the last report
  std::uint64_t cycles = 0;
  std::uint64_t overruns = 0;
};

// What the controller reports, one DiagnosticStatus each (docs/ros2.md, "Diagnostics").
struct ControllerDiagnostics {
  RosTime stamp;
  Name state{};  // "IDLE", "TRACKING", ...
  DiagLevel state_level = DiagLevel::ok;
  std::size_t fault_count = 0;  // active faults, by name
  std::array<Name, kMaxFaultNames> faults{};
  Name certificate{};  // certificate of W: "certified", "uncertified", "stale", ...
  DiagLevel certificate_level = DiagLevel::ok;
  Text certificate_detail{};
  Name drive_profile{};  // "tclf", "cia402", "odrive"
  Name drive_status{};
  DiagLevel drive_level = DiagLevel::ok;
  Text drive_detail{};
  LoopTiming loop;
};

// The answer to one PathRequest (tclf_msgs/msg/TrajectoryRequestResult).
struct RequestResult {
  RosTime stamp;          // when decided; zero: the transport stamps it when it publishes
  RosTime request_stamp;  // PathRequest::stamp
  std::uint32_t request_seq = 0;
  std::uint32_t trajectory_id = 0;  // 0 when refused
  RequestKind kind = RequestKind::timed;
  bool accepted = false;
  std::uint8_t reason_code = 0;  // 0 when accepted; see reasons.hpp
  Name reason{};                 // the reason's name
  Text message{};
};

// Copies text into a fixed buffer, cut to fit, always NUL-terminated.
template <std::size_t N>
void copy_text(std::array<char, N>& out, std::string_view text) {
  const std::size_t n = text.size() < N - 1 ? text.size() : N - 1;
  for (std::size_t i = 0; i < n; ++i) out[i] = text[i];
  out[n] = '\0';
}

}  // namespace tclf::ros2
