#include "tclf/ros2/decode.hpp"

#include <cmath>

#include "tclf/ros2/cdr.hpp"

namespace tclf::ros2 {

namespace {

// XCDR1 sizes of the smallest element of each sequence, without the padding before the 8-byte
// fields (a lower bound: a forged count larger than the bytes left allow is refused at once).
constexpr std::size_t kMinHeaderBytes = 4 + 4 + 4;  // stamp, frame_id length (an empty string)
constexpr std::size_t kMinPoseStampedBytes = kMinHeaderBytes + 7 * 8;
constexpr std::size_t kMinTransformStampedBytes = kMinHeaderBytes + 4 + 7 * 8;

constexpr std::uint32_t kNanosecPerSec = 1'000'000'000;
// |q| may differ from 1 by this much (float round-off of a publisher that normalised in float
// is 1e-7; a hand-typed quaternion with 3 decimals is 1e-3).
constexpr double kQuaternionTolerance = 1e-2;

struct Header {
  RosTime stamp;
  std::string_view frame;
};

bool read_header(CdrReader& in, Header& header) {
  in.read(header.stamp.sec);
  in.read(header.stamp.nanosec);
  return in.read_string(header.frame);
}

std::string_view without_slash(std::string_view frame) {
  return frame.starts_with("/") ? frame.substr(1) : frame;
}

// Position (x, y, z) and orientation (x, y, z, w), as Pose and Transform lay them out.
struct Pose7 {
  double v[7]{};
};

bool read_pose7(CdrReader& in, Pose7& pose) {
  for (double& value : pose.v) in.read(value);
  return in.ok();
}

bool all_finite(const Pose7& pose) {
  for (const double value : pose.v) {
    if (!std::isfinite(value)) return false;
  }
  return true;
}

enum class Heading : std::uint8_t { ok, none, bad };

// Yaw of q = (x, y, z, w) without normalising first: atan2 of the unnormalised terms.
Heading yaw_of(const Pose7& pose, double& yaw_rad) {
  const double x = pose.v[3], y = pose.v[4], z = pose.v[5], w = pose.v[6];
  const double norm2 = x * x + y * y + z * z + w * w;
  if (norm2 == 0.0) return Heading::none;  // what planners leave in an untimed path
  if (std::abs(std::sqrt(norm2) - 1.0) > kQuaternionTolerance) return Heading::bad;
  yaw_rad = std::atan2(2.0 * (w * z + x * y), w * w + x * x - y * y - z * z);
  return Heading::ok;
}

DecodeReport fail(DecodeReport report, DecodeStatus status, std::uint32_t index = 0) {
  report.status = status;
  report.index = index;
  return report;
}

DecodeReport fail_frame(DecodeReport report, std::string_view frame, std::uint32_t index) {
  copy_text(report.frame, frame);
  return fail(report, DecodeStatus::unknown_frame, index);
}

// One PoseStamped of a path into out; report carries the path's header already.
DecodeStatus read_path_pose(CdrReader& in, RequestKind kind, std::string_view map_frame,
                            std::int64_t& t0_ns, std::uint32_t i, PathPose& out,
                            std::string_view& frame) {
  Header header;
  Pose7 pose;
  read_header(in, header);
  in.align(8);
  if (!read_pose7(in, pose)) return DecodeStatus::malformed;
  frame = header.frame;
  if (!frame.empty() && without_slash(frame) != map_frame) return DecodeStatus::unknown_frame;
  if (!all_finite(pose)) return DecodeStatus::non_finite;
  out = PathPose{};
  out.x_m = pose.v[0];
  out.y_m = pose.v[1];
  const Heading heading = yaw_of(pose, out.heading_rad);
  if (heading == Heading::bad) return DecodeStatus::bad_value;
  out.has_heading = heading == Heading::ok;
  if (kind == RequestKind::timed) {
    if (header.stamp.nanosec >= kNanosecPerSec) return DecodeStatus::bad_value;
    if (i == 0) t0_ns = to_ns(header.stamp);
    out.t_s = static_cast<double>(to_ns(header.stamp) - t0_ns) * 1e-9;
  }
  return DecodeStatus::ok;
}

}  // namespace

const char* to_string(DecodeStatus status) {
  switch (status) {
    case DecodeStatus::ok:
      return "ok";
    case DecodeStatus::malformed:
      return "malformed";
    case DecodeStatus::too_many_points:
      return "too_many_points";
    case DecodeStatus::non_finite:
      return "non_finite";
    case DecodeStatus::bad_value:
      return "bad_value";
    case DecodeStatus::unknown_frame:
      return "unknown_frame";
    case DecodeStatus::not_found:
      return "not_found";
  }
  return "unknown";
}

TransportReason reason_of(DecodeStatus status) {
  switch (status) {
    case DecodeStatus::too_many_points:
      return TransportReason::too_many_points;
    case DecodeStatus::non_finite:
      return TransportReason::non_finite;
    case DecodeStatus::unknown_frame:
      return TransportReason::unknown_frame;
    default:
      return TransportReason::malformed;
  }
}

DecodeReport decode_path(std::span<const unsigned char> sample, RequestKind kind,
                         std::string_view map_frame, PathRequest& out) {
  DecodeReport report;
  CdrReader in(sample);
  Header header;
  std::uint32_t count = 0;
  if (!read_header(in, header)) return fail(report, DecodeStatus::malformed);
  report.stamp = header.stamp;
  if (!in.read(count)) return fail(report, DecodeStatus::malformed);
  report.count = count;
  // The count first: nothing of a path too long for the fixed struct is read or copied.
  if (count > kMaxPathPoses) return fail(report, DecodeStatus::too_many_points);
  if (count > in.remaining() / kMinPoseStampedBytes) return fail(report, DecodeStatus::malformed);
  if (header.stamp.nanosec >= kNanosecPerSec) return fail(report, DecodeStatus::bad_value);
  if (without_slash(header.frame) != map_frame) return fail_frame(report, header.frame, 0);
  out.stamp = header.stamp;
  out.count = 0;
  std::int64_t t0_ns = 0;
  for (std::uint32_t i = 0; i < count; ++i) {
    std::string_view frame;
    const DecodeStatus status = read_path_pose(in, kind, map_frame, t0_ns, i, out.poses[i], frame);
    if (status == DecodeStatus::unknown_frame) return fail_frame(report, frame, i);
    if (status != DecodeStatus::ok) return fail(report, status, i);
  }
  out.count = count;
  out.start = kind == RequestKind::timed && count > 0 ? from_ns(t0_ns) : RosTime{};
  return report;
}

DecodeReport decode_tf_correction(std::span<const unsigned char> sample,
                                  std::string_view parent_frame, std::string_view child_frame,
                                  PoseCorrection& out) {
  DecodeReport report;
  CdrReader in(sample);
  std::uint32_t count = 0;
  if (!in.read_sequence_length(count, kMinTransformStampedBytes)) {
    return fail(report, DecodeStatus::malformed);
  }
  report.count = count;
  DecodeStatus found = DecodeStatus::not_found;
  for (std::uint32_t i = 0; i < count; ++i) {
    Header header;
    std::string_view child;
    Pose7 transform;
    read_header(in, header);
    in.read_string(child);
    in.align(8);
    if (!read_pose7(in, transform)) return fail(report, DecodeStatus::malformed, i);
    if (without_slash(header.frame) != parent_frame || without_slash(child) != child_frame) {
      continue;  // another pair of frames: not ours
    }
    if (found == DecodeStatus::ok && to_ns(header.stamp) <= to_ns(out.stamp)) continue;
    double yaw = 0.0;
    if (!all_finite(transform)) return fail(report, DecodeStatus::non_finite, i);
    if (header.stamp.nanosec >= kNanosecPerSec || yaw_of(transform, yaw) != Heading::ok) {
      return fail(report, DecodeStatus::bad_value, i);
    }
    out = PoseCorrection{
        CorrectionKind::map_to_odom, header.stamp, transform.v[0], transform.v[1], yaw, {}};
    report.stamp = header.stamp;
    report.index = i;
    found = DecodeStatus::ok;
  }
  report.status = found;
  return report;
}

DecodeReport decode_pose_correction(std::span<const unsigned char> sample,
                                    std::string_view map_frame, PoseCorrection& out) {
  DecodeReport report;
  CdrReader in(sample);
  Header header;
  Pose7 pose;
  double covariance[36]{};
  read_header(in, header);
  in.align(8);
  read_pose7(in, pose);
  for (double& value : covariance) in.read(value);
  if (!in.ok()) return fail(report, DecodeStatus::malformed);
  report.stamp = header.stamp;
  if (without_slash(header.frame) != map_frame) return fail_frame(report, header.frame, 0);
  if (!all_finite(pose)) return fail(report, DecodeStatus::non_finite);
  for (const double value : covariance) {
    if (!std::isfinite(value)) return fail(report, DecodeStatus::non_finite);
  }
  double yaw = 0.0;
  if (header.stamp.nanosec >= kNanosecPerSec || yaw_of(pose, yaw) != Heading::ok) {
    return fail(report, DecodeStatus::bad_value);
  }
  out = PoseCorrection{CorrectionKind::base_in_map, header.stamp, pose.v[0], pose.v[1], yaw, {}};
  constexpr std::size_t kAxes[3] = {0, 1, 5};  // x, y, yaw of (x, y, z, roll, pitch, yaw)
  for (std::size_t r = 0; r < 3; ++r) {
    for (std::size_t c = 0; c < 3; ++c)
      out.covariance[r * 3 + c] = covariance[kAxes[r] * 6 + kAxes[c]];
  }
  return report;
}

}  // namespace tclf::ros2
