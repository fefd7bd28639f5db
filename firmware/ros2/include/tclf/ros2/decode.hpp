#pragma once
// Decoders of the incoming samples, from the serialized bytes (XCDR1, cdr.hpp) straight into the
// fixed-capacity structs of messages.hpp: a sequence's length is checked before any element is
// read, so a nav_msgs/msg/Path of 10⁶ poses costs one read of its count. Every number is
// checked finite, every stamp for nanosec < 1e9, every quaternion for unit length, every frame
// id against the configured one (a leading '/' is dropped first, as tf2 does).
//
// Layouts (the .msg files, rosidl's order):
//   Path:   Header{Time{int32 sec, uint32 nanosec}, string frame_id}, sequence<PoseStamped>
//   PoseStamped: Header, Pose{Point{3 double}, Quaternion{4 double}}
//   TFMessage: sequence<TransformStamped{Header, string child_frame_id,
//                                         Transform{Vector3, Quaternion}}>
//   PoseWithCovarianceStamped: Header, PoseWithCovariance{Pose, double[36]}
#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>

#include "tclf/ros2/messages.hpp"
#include "tclf/ros2/reasons.hpp"

namespace tclf::ros2 {

enum class DecodeStatus : std::uint8_t {
  ok,
  malformed,        // not decodable as the type (truncated, bad string, bad count, ...)
  too_many_points,  // a path longer than kMaxPathPoses
  non_finite,       // NaN or Inf
  bad_value,        // a stamp with nanosec ≥ 1e9, a quaternion far from unit length
  unknown_frame,    // a frame id that is not the configured one
  not_found,        // a TFMessage without the map → odom transform
};
[[nodiscard]] const char* to_string(DecodeStatus status);

// What went wrong, for counters and for the person who sent it.
struct DecodeReport {
  DecodeStatus status = DecodeStatus::ok;
  RosTime stamp;            // the header's stamp, once it was read
  std::uint32_t count = 0;  // elements the sequence announced
  std::uint32_t index = 0;  // the element at fault
  Name frame{};             // the frame id at fault (cut to fit)
};

// The reason a refused path is answered with (TrajectoryRequestResult.reason_code).
[[nodiscard]] TransportReason reason_of(DecodeStatus status);

// A nav_msgs/msg/Path. timed: poses[i].t_s = stamp_i − stamp_0 (and out.start = stamp_0);
// untimed: pose stamps are not read. The path's and every pose's frame_id must be map_frame (a
// pose may leave it empty). out.kind, request_seq and cruise_mps are the caller's.
DecodeReport decode_path(std::span<const unsigned char> sample, RequestKind kind,
                         std::string_view map_frame, PathRequest& out);

// The transform parent → child in a tf2_msgs/msg/TFMessage (the newest, when it is there more
// than once); transforms between other frames are skipped unread beyond their frame ids.
DecodeReport decode_tf_correction(std::span<const unsigned char> sample,
                                  std::string_view parent_frame, std::string_view child_frame,
                                  PoseCorrection& out);

// A geometry_msgs/msg/PoseWithCovarianceStamped in map_frame, as a base_in_map correction.
DecodeReport decode_pose_correction(std::span<const unsigned char> sample,
                                    std::string_view map_frame, PoseCorrection& out);

}  // namespace tclf::ros2
