#include "tclf/ros2/encode.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <cstring>

namespace tclf::ros2 {

namespace {

builtin_interfaces_msg_dds__Time_ to_msg(RosTime t) { return {t.sec, t.nanosec}; }

geometry_msgs_msg_dds__Quaternion_ yaw_quaternion(double yaw_rad) {
  return {0.0, 0.0, std::sin(0.5 * yaw_rad), std::cos(0.5 * yaw_rad)};
}

RosTime stamp_or_now(RosTime stamp) { return stamp == RosTime{} ? ros_now() : stamp; }

// header and child_frame_id of a message with a child frame (Odometry, TransformStamped): the
// names copied into the message's own buffers, which the C struct points into.
template <class WithChildFrame>
void stamp_frames(WithChildFrame& m, RosTime stamp, Name& frame, std::string_view frame_id,
                  Name& child_frame, std::string_view child_frame_id) {
  copy_text(frame, frame_id);
  copy_text(child_frame, child_frame_id);
  m.header.stamp = to_msg(stamp_or_now(stamp));
  m.header.frame_id = frame.data();
  m.child_frame_id = child_frame.data();
}

}  // namespace

void encode_odometry(const OdometrySample& sample, std::string_view odom_frame,
                     std::string_view base_frame, OdometryMessage& out) {
  nav_msgs_msg_dds__Odometry_& m = out.msg;
  m = nav_msgs_msg_dds__Odometry_{};
  stamp_frames(m, sample.stamp, out.frame, odom_frame, out.child_frame, base_frame);
  m.pose.pose.position = {sample.x_m, sample.y_m, 0.0};
  m.pose.pose.orientation = yaw_quaternion(sample.heading_rad);
  m.twist.twist.linear = {sample.v_mps, 0.0, 0.0};
  m.twist.twist.angular = {0.0, 0.0, sample.omega_radps};
  for (std::size_t i = 0; i < 6; ++i) {  // the 6 × 6 row-major diagonals
    m.pose.covariance[7 * i] = sample.pose_variance[i];
    m.twist.covariance[7 * i] = sample.twist_variance[i];
  }
}

void encode_odom_tf(const OdometrySample& sample, std::string_view odom_frame,
                    std::string_view base_frame, TfMessage& out) {
  geometry_msgs_msg_dds__TransformStamped_& t = out.transform;
  t = geometry_msgs_msg_dds__TransformStamped_{};
  stamp_frames(t, sample.stamp, out.frame, odom_frame, out.child_frame, base_frame);
  t.transform.translation = {sample.x_m, sample.y_m, 0.0};
  t.transform.rotation = yaw_quaternion(sample.heading_rad);
  out.msg.transforms._maximum = 1;
  out.msg.transforms._length = 1;
  out.msg.transforms._buffer = &out.transform;
  out.msg.transforms._release = false;
}

void encode_result(const RequestResult& result, std::string_view map_frame, ResultMessage& out) {
  copy_text(out.frame, map_frame);
  out.reason = result.reason;
  out.reason.back() = '\0';
  out.message = result.message;
  out.message.back() = '\0';
  tclf_msgs_msg_dds__TrajectoryRequestResult_& m = out.msg;
  m.header.stamp = to_msg(stamp_or_now(result.stamp));
  m.header.frame_id = out.frame.data();
  m.request_stamp = to_msg(result.request_stamp);
  m.request_seq = result.request_seq;
  m.trajectory_id = result.trajectory_id;
  m.request_kind = static_cast<std::uint8_t>(result.kind);
  m.accepted = result.accepted;
  m.reason_code = result.reason_code;
  m.reason = out.reason.data();
  m.message = out.message.data();
}

void DiagnosticsMessage::begin(RosTime stamp) {
  used_ = 0;
  msg_ = diagnostic_msgs_msg_dds__DiagnosticArray_{};
  msg_.header.stamp = to_msg(stamp_or_now(stamp));
  msg_.header.frame_id = store("");
  msg_.status._buffer = statuses_.data();
  msg_.status._maximum = static_cast<std::uint32_t>(statuses_.size());
  msg_.status._release = false;
}

char* DiagnosticsMessage::store(std::string_view text) {
  if (used_ >= arena_.size()) return &arena_.back();  // full: the last byte stays NUL
  const std::size_t n = std::min(text.size(), arena_.size() - used_ - 1);
  char* at = arena_.data() + used_;
  if (n > 0) std::memcpy(at, text.data(), n);
  at[n] = '\0';
  used_ += n + 1;
  arena_.back() = '\0';
  return at;
}

bool DiagnosticsMessage::add_status(DiagLevel level, std::string_view name,
                                    std::string_view message, std::string_view hardware_id) {
  const std::uint32_t i = msg_.status._length;
  if (i >= statuses_.size()) return false;
  diagnostic_msgs_msg_dds__DiagnosticStatus_& s = statuses_[i];
  s = diagnostic_msgs_msg_dds__DiagnosticStatus_{};
  s.level = static_cast<std::uint8_t>(level);
  s.name = store(name);
  s.message = store(message);
  s.hardware_id = store(hardware_id);
  s.values._buffer = values_[i].data();
  s.values._maximum = static_cast<std::uint32_t>(values_[i].size());
  s.values._release = false;
  msg_.status._length = i + 1;
  return true;
}

bool DiagnosticsMessage::add_value(std::string_view key, std::string_view value) {
  if (msg_.status._length == 0) return false;
  const std::uint32_t s = msg_.status._length - 1;
  auto& values = statuses_[s].values;
  if (values._length >= values_[s].size()) return false;
  values_[s][values._length] = {store(key), store(value)};
  ++values._length;
  return true;
}

bool DiagnosticsMessage::add_valuef(std::string_view key, const char* format, ...) {
  char text[kTextCapacity];
  va_list args;
  va_start(args, format);
  std::vsnprintf(text, sizeof text, format, args);
  va_end(args);
  return add_value(key, text);
}

namespace {

constexpr const char* kStaleMessage = "no report from the control loop";

DiagLevel level_or_stale(DiagLevel level, bool stale) { return stale ? DiagLevel::stale : level; }

void add_named(DiagnosticsMessage& out, DiagLevel level, std::string_view node,
               std::string_view part, std::string_view message) {
  char name[2 * kNameCapacity];
  std::snprintf(name, sizeof name, "%.*s: %.*s", static_cast<int>(node.size()), node.data(),
                static_cast<int>(part.size()), part.data());
  out.add_status(level, name, message, node);
}

void add_loop_timing(const LoopTiming& loop, bool stale, std::string_view node,
                     DiagnosticsMessage& out) {
  const DiagLevel level = loop.overruns > 0 ? DiagLevel::warn : DiagLevel::ok;
  add_named(out, level_or_stale(level, stale), node, "loop timing",
            stale ? kStaleMessage : (loop.overruns > 0 ? "overruns" : "on time"));
  out.add_valuef("period_ms", "%.3f", static_cast<double>(loop.period_ns) * 1e-6);
  out.add_valuef("latency_max_us", "%.1f", static_cast<double>(loop.latency_max_ns) * 1e-3);
  out.add_valuef("compute_max_us", "%.1f", static_cast<double>(loop.compute_max_ns) * 1e-3);
  out.add_valuef("cycles", "%" PRIu64, loop.cycles);
  out.add_valuef("overruns", "%" PRIu64, loop.overruns);
}

}  // namespace

void encode_controller_diagnostics(const ControllerDiagnostics& r, bool stale,
                                   std::string_view node, DiagnosticsMessage& out) {
  out.begin(r.stamp);
  add_named(out, level_or_stale(r.state_level, stale), node, "controller",
            stale ? kStaleMessage : r.state.data());
  out.add_value("state", r.state.data());
  const std::size_t faults = std::min(r.fault_count, r.faults.size());
  add_named(out, level_or_stale(faults > 0 ? DiagLevel::error : DiagLevel::ok, stale), node,
            "faults", stale ? kStaleMessage : (faults > 0 ? "active faults" : "none"));
  for (std::size_t i = 0; i < faults; ++i) out.add_value(r.faults[i].data(), "active");
  add_named(out, level_or_stale(r.certificate_level, stale), node, "certificate of W",
            stale ? kStaleMessage : r.certificate.data());
  out.add_value("status", r.certificate.data());
  out.add_value("detail", r.certificate_detail.data());
  add_named(out, level_or_stale(r.drive_level, stale), node, "drives",
            stale ? kStaleMessage : r.drive_status.data());
  out.add_value("profile", r.drive_profile.data());
  out.add_value("status", r.drive_status.data());
  out.add_value("detail", r.drive_detail.data());
  add_loop_timing(r.loop, stale, node, out);
}

}  // namespace tclf::ros2
