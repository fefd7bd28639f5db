#pragma once
// The reasons the transport itself refuses a path with, before the firmware sees it. Their values
// share one number space with the firmware's reference refusal reasons (reason_code of
// tclf_msgs/msg/TrajectoryRequestResult): too_many_points and non_finite have the values of the
// firmware's reasons of the same name; 80 and up are the transport's own.
#include <array>
#include <cstdint>

namespace tclf::ros2 {

enum class TransportReason : std::uint8_t {
  too_many_points = 3,  // more poses than kMaxPathPoses: refused before anything is copied
  non_finite = 4,       // NaN or Inf in a position or an orientation
  unknown_frame = 80,   // header.frame_id (of the path or of a pose) is not ros2.map_frame
  malformed = 81,       // a stamp with nanosec ≥ 1e9, a quaternion far from unit length
};

struct TransportReasonInfo {
  TransportReason reason;
  const char* name;
};

inline constexpr std::array kTransportReasons{
    TransportReasonInfo{TransportReason::too_many_points, "too_many_points"},
    TransportReasonInfo{TransportReason::non_finite, "non_finite"},
    TransportReasonInfo{TransportReason::unknown_frame, "unknown_frame"},
    TransportReasonInfo{TransportReason::malformed, "malformed"},
};

[[nodiscard]] constexpr const char* to_string(TransportReason reason) {
  for (const TransportReasonInfo& info : kTransportReasons) {
    if (info.reason == reason) return info.name;
  }
  return "unknown";
}

}  // namespace tclf::ros2
