// tclf-nav's DDS side (client.hpp).
#include "tclf/nav/client.hpp"

#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <thread>

#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace tclf::nav {
namespace {

using ros2::Endpoint;
using Clock = std::chrono::steady_clock;

char* text(std::string& s) { return s.data(); }

geometry_msgs_msg_dds__Quaternion_ yaw_quaternion(double theta) {
  return {0.0, 0.0, std::sin(theta / 2.0), std::cos(theta / 2.0)};
}
double yaw_of(const geometry_msgs_msg_dds__Quaternion_& q) {
  return std::atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z));
}

builtin_interfaces_msg_dds__Time_ to_msg(ros2::RosTime t) { return {t.sec, t.nanosec}; }
ros2::RosTime from_msg(const builtin_interfaces_msg_dds__Time_& t) { return {t.sec, t.nanosec}; }

std::string stamp_json(const builtin_interfaces_msg_dds__Time_& t) {
  char out[48];
  std::snprintf(out, sizeof out, "%" PRId32 ".%09" PRIu32, t.sec, t.nanosec);
  return out;
}
std::string num(double v) {
  char out[40];
  std::snprintf(out, sizeof out, "%.6g", v);
  return std::isfinite(v) ? out : "null";
}

std::string odom_json(const nav_msgs_msg_dds__Odometry_& m) {
  const auto& p = m.pose.pose;
  return "{\"type\":\"odom\",\"stamp\":" + stamp_json(m.header.stamp) +
         ",\"frame\":" + json_string(m.header.frame_id) +
         ",\"child_frame\":" + json_string(m.child_frame_id) + ",\"x\":" + num(p.position.x) +
         ",\"y\":" + num(p.position.y) + ",\"theta\":" + num(yaw_of(p.orientation)) +
         ",\"v\":" + num(m.twist.twist.linear.x) + ",\"omega\":" + num(m.twist.twist.angular.z) +
         "}";
}

std::string diagnostics_json(const diagnostic_msgs_msg_dds__DiagnosticArray_& m) {
  std::string out =
      "{\"type\":\"diagnostics\",\"stamp\":" + stamp_json(m.header.stamp) + ",\"status\":[";
  for (std::uint32_t i = 0; i < m.status._length; ++i) {
    const auto& s = m.status._buffer[i];
    out += (i > 0 ? ",{" : "{");
    out += "\"level\":" + std::to_string(s.level) + ",\"name\":" + json_string(s.name) +
           ",\"message\":" + json_string(s.message) + ",\"values\":{";
    for (std::uint32_t k = 0; k < s.values._length; ++k) {
      out += (k > 0 ? "," : "") + json_string(s.values._buffer[k].key) + ":" +
             json_string(s.values._buffer[k].value);
    }
    out += "}}";
  }
  return out + "]}";
}

Result result_of(const tclf_msgs_msg_dds__TrajectoryRequestResult_& m) {
  Result r;
  r.stamp = from_msg(m.header.stamp);
  r.request_stamp = from_msg(m.request_stamp);
  r.request_seq = m.request_seq;
  r.trajectory_id = m.trajectory_id;
  r.kind = m.request_kind;
  r.accepted = m.accepted;
  r.reason_code = m.reason_code;
  r.reason = m.reason != nullptr ? m.reason : "";
  r.message = m.message != nullptr ? m.message : "";
  return r;
}

// Takes what is there (loaned) and hands each valid sample to f; false when there was none.
template <class T, class F>
bool take_each(dds_entity_t reader, F&& f) {
  void* samples[16] = {};
  dds_sample_info_t infos[16];
  const dds_return_t n = dds_take(reader, samples, infos, 16, 16);
  for (dds_return_t i = 0; i < n; ++i) {
    if (infos[i].valid_data) f(*static_cast<const T*>(samples[i]));
  }
  if (n > 0) dds_return_loan(reader, samples, n);
  return n > 0;
}

}  // namespace

std::string json_string(std::string_view s) {
  std::string out = "\"";
  for (const char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (static_cast<unsigned char>(c) < 0x20) {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\u%04x", static_cast<unsigned>(c));
      out += esc;
    } else {
      out += c;
    }
  }
  return out + "\"";
}

Planar map_to_odom(const Planar& map_base, const Planar& odom_base) {
  // inverse(odom_T_base) = (R^T, -R^T t); then map_T_base * that.
  const double theta = map_base.theta_rad - odom_base.theta_rad;
  const double c = std::cos(theta), s = std::sin(theta);
  return {map_base.x_m - (c * odom_base.x_m - s * odom_base.y_m),
          map_base.y_m - (s * odom_base.x_m + c * odom_base.y_m),
          std::remainder(theta, 2.0 * M_PI)};
}

std::expected<std::unique_ptr<Client>, std::string> Client::open(
    const firmware::Ros2Config& config) {
  std::unique_ptr<Client> client(new Client(config));
  auto domain = ros2::detail::DomainRef::acquire(static_cast<dds_domainid_t>(config.domain_id),
                                                 config.max_sample_size_kib);
  if (!domain) return std::unexpected(std::string(domain.error().message()));
  client->domain_ = std::move(*domain);
  dds_qos_t* qos = dds_create_qos();
  static constexpr char kUserData[] = "enclave=/;";  // as rmw_cyclonedds_cpp's participants
  dds_qset_userdata(qos, kUserData, sizeof kUserData - 1);
  client->participant_ = dds_create_participant(client->domain_.id(), qos, nullptr);
  dds_delete_qos(qos);
  if (client->participant_ < 0) {
    return std::unexpected(std::string("cannot create the DDS participant: ") +
                           dds_strretcode(client->participant_));
  }
  return client;
}

Client::~Client() {
  if (participant_ > 0) dds_delete(participant_);
}

std::string Client::dds_topic(Endpoint endpoint) const {
  firmware::Ros2Topic topic{};
  if (!ros2::endpoint_dds_topic(config_, endpoint, topic)) return {};
  return topic.data();
}

std::expected<dds_entity_t, std::string> Client::endpoint(Endpoint endpoint, bool writer) {
  for (const Entity& e : entities_) {
    if (e.endpoint == endpoint && e.writer == writer) return e.entity;
  }
  const std::string name = dds_topic(endpoint);
  if (name.empty())
    return std::unexpected("the topic of " + std::string(to_string(endpoint)) +
                           " does not fit a DDS topic name");
  const dds_entity_t topic = dds_create_topic(
      participant_, ros2::detail::topic_descriptor(endpoint), name.c_str(), nullptr, nullptr);
  if (topic < 0)
    return std::unexpected("cannot create topic " + name + ": " + dds_strretcode(topic));
  dds_qos_t* qos = ros2::detail::make_qos(ros2::endpoint_info(endpoint).qos, writer);
  const dds_entity_t e = writer ? dds_create_writer(participant_, topic, qos, nullptr)
                                : dds_create_reader(participant_, topic, qos, nullptr);
  dds_delete_qos(qos);
  if (e < 0)
    return std::unexpected("cannot create the DDS endpoint of " + name + ": " + dds_strretcode(e));
  entities_.push_back({endpoint, writer, e});
  return e;
}

std::expected<void, std::string> Client::wait_matched(dds_entity_t writer, Endpoint endpoint,
                                                      Millis timeout) {
  const auto end = Clock::now() + timeout;
  for (;;) {
    dds_publication_matched_status_t s{};
    if (dds_get_publication_matched_status(writer, &s) == 0 && s.current_count > 0) return {};
    if (Clock::now() > end) break;
    std::this_thread::sleep_for(Millis(5));
  }
  return std::unexpected("no reader on " + dds_topic(endpoint) + " within " +
                         std::to_string(timeout.count()) +
                         " ms: is tclf-controller running with [ros2] mode = \"on\", the same "
                         "domain_id and names (--config), and CYCLONEDDS_URI reaching it?");
}

std::expected<void, std::string> Client::send_cancel(ros2::RosTime stamp, Millis match_timeout) {
  return send_path(PathFile{}, stamp, match_timeout, ros2::PathMode::append);
}

std::expected<void, std::string> Client::send_path(const PathFile& path, ros2::RosTime stamp,
                                                   Millis match_timeout, ros2::PathMode mode) {
  const Endpoint ep = path_endpoint(path, mode);
  if (auto r = endpoint(Endpoint::results, false); !r) return std::unexpected(r.error());
  auto writer = endpoint(ep, true);
  if (!writer) return std::unexpected(writer.error());
  if (auto m = wait_matched(*writer, ep, match_timeout); !m) return m;

  std::string frame(config_.map_frame.data());
  std::vector<geometry_msgs_msg_dds__PoseStamped_> poses(path.points.size());
  const std::int64_t start_ns = ros2::to_ns(stamp);
  for (std::size_t i = 0; i < poses.size(); ++i) {
    const Waypoint& p = path.points[i];
    auto& out = poses[i];
    // Timed: each pose's stamp is its time (the transport takes t = stamp_i - stamp_0).
    const std::int64_t t_ns = path.timed ? std::llround(p.t_s * 1e9) : 0;
    out.header.stamp = to_msg(ros2::from_ns(start_ns + t_ns));
    out.header.frame_id = text(frame);
    out.pose.position = {p.x_m, p.y_m, 0.0};
    // Without theta the zero quaternion: "no heading", as planners leave it.
    out.pose.orientation = path.has_theta ? yaw_quaternion(p.theta_rad)
                                          : geometry_msgs_msg_dds__Quaternion_{0, 0, 0, 0};
  }
  nav_msgs_msg_dds__Path_ msg{};
  msg.header.stamp = to_msg(stamp);
  msg.header.frame_id = text(frame);
  msg.poses._maximum = msg.poses._length = static_cast<std::uint32_t>(poses.size());
  msg.poses._buffer = poses.data();
  msg.poses._release = false;
  const dds_return_t rc = dds_write(*writer, &msg);
  if (rc != DDS_RETCODE_OK) {
    return std::unexpected("cannot write the path on " + dds_topic(ep) + ": " + dds_strretcode(rc));
  }
  return {};
}

std::optional<Result> Client::wait_result(ros2::RosTime stamp, Millis timeout) {
  auto reader = endpoint(Endpoint::results, false);
  if (!reader) return std::nullopt;
  const auto end = Clock::now() + timeout;
  std::optional<Result> found;
  while (!found && Clock::now() <= end) {
    const bool any = take_each<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
        *reader, [&](const tclf_msgs_msg_dds__TrajectoryRequestResult_& m) {
          if (from_msg(m.request_stamp) == stamp) found = result_of(m);
        });
    if (!any) std::this_thread::sleep_for(Millis(5));
  }
  return found;
}

std::expected<std::string, std::string> Client::send_pose(const MapPose& pose, Millis timeout) {
  std::string map(config_.map_frame.data());
  if (config_.correction_source == firmware::Ros2CorrectionSource::pose) {
    auto writer = endpoint(Endpoint::pose_in, true);
    if (!writer) return std::unexpected(writer.error());
    if (auto m = wait_matched(*writer, Endpoint::pose_in, timeout); !m) {
      return std::unexpected(m.error());
    }
    geometry_msgs_msg_dds__PoseWithCovarianceStamped_ msg{};
    msg.header.stamp = to_msg(ros2::ros_now());
    msg.header.frame_id = text(map);
    msg.pose.pose.position = {pose.x_m, pose.y_m, 0.0};
    msg.pose.pose.orientation = yaw_quaternion(pose.theta_rad);
    msg.pose.covariance[0] = msg.pose.covariance[7] = pose.var_xy_m2;  // x, y
    msg.pose.covariance[35] = pose.var_theta_rad2;                     // yaw
    const dds_return_t rc = dds_write(*writer, &msg);
    if (rc != DDS_RETCODE_OK) return std::unexpected(std::string("write: ") + dds_strretcode(rc));
    return "{\"type\":\"pose\",\"topic\":" + json_string(dds_topic(Endpoint::pose_in)) +
           ",\"stamp\":" + stamp_json(msg.header.stamp) + ",\"x\":" + num(pose.x_m) +
           ",\"y\":" + num(pose.y_m) + ",\"theta\":" + num(pose.theta_rad) + "}";
  }
  // tf: map -> odom from the controller's own odometry (odom -> base at one stamp).
  auto odom_reader = endpoint(Endpoint::odom, false);
  if (!odom_reader) return std::unexpected(odom_reader.error());
  auto writer = endpoint(Endpoint::tf_in, true);
  if (!writer) return std::unexpected(writer.error());
  const auto end = Clock::now() + timeout;
  std::optional<nav_msgs_msg_dds__Odometry_> odom;
  std::string child;
  while (!odom && Clock::now() <= end) {
    if (!take_each<nav_msgs_msg_dds__Odometry_>(*odom_reader,
                                                [&](const nav_msgs_msg_dds__Odometry_& m) {
                                                  odom = m;  // the newest; strings not kept
                                                  odom->header.frame_id = nullptr;
                                                  odom->child_frame_id = nullptr;
                                                })) {
      std::this_thread::sleep_for(Millis(5));
    }
  }
  if (!odom) {
    return std::unexpected("no odometry on " + dds_topic(Endpoint::odom) + " within " +
                           std::to_string(timeout.count()) +
                           " ms: with correction_source = \"tf\" the map -> odom transform is "
                           "made from the controller's odometry");
  }
  if (auto m = wait_matched(*writer, Endpoint::tf_in, timeout); !m) {
    return std::unexpected(m.error());
  }
  const Planar odom_base{odom->pose.pose.position.x, odom->pose.pose.position.y,
                         yaw_of(odom->pose.pose.orientation)};
  const Planar t = map_to_odom({pose.x_m, pose.y_m, pose.theta_rad}, odom_base);
  std::string odom_frame(config_.odom_frame.data());
  geometry_msgs_msg_dds__TransformStamped_ transform{};
  transform.header.stamp = odom->header.stamp;
  transform.header.frame_id = text(map);
  transform.child_frame_id = text(odom_frame);
  transform.transform.translation = {t.x_m, t.y_m, 0.0};
  transform.transform.rotation = yaw_quaternion(t.theta_rad);
  tf2_msgs_msg_dds__TFMessage_ msg{};
  msg.transforms._maximum = msg.transforms._length = 1;
  msg.transforms._buffer = &transform;
  msg.transforms._release = false;
  const dds_return_t rc = dds_write(*writer, &msg);
  if (rc != DDS_RETCODE_OK) return std::unexpected(std::string("write: ") + dds_strretcode(rc));
  return "{\"type\":\"tf\",\"topic\":" + json_string(dds_topic(Endpoint::tf_in)) +
         ",\"stamp\":" + stamp_json(transform.header.stamp) +
         ",\"map_to_odom\":{\"x\":" + num(t.x_m) + ",\"y\":" + num(t.y_m) +
         ",\"theta\":" + num(t.theta_rad) + "},\"odom\":{\"x\":" + num(odom_base.x_m) +
         ",\"y\":" + num(odom_base.y_m) + ",\"theta\":" + num(odom_base.theta_rad) + "}}";
}

std::size_t Client::watch(std::size_t count, Millis timeout, const LineSink& sink) {
  auto odom = endpoint(Endpoint::odom, false);
  auto diagnostics = endpoint(Endpoint::diagnostics, false);
  auto results = endpoint(Endpoint::results, false);
  if (!odom || !diagnostics || !results) return 0;
  const auto end = Clock::now() + timeout;
  std::size_t lines = 0;
  bool more = true;
  auto emit = [&](const std::string& line) {
    if (more && (count == 0 || lines < count)) {
      more = sink(line);
      ++lines;
    }
  };
  while (more && (count == 0 || lines < count) && Clock::now() <= end) {
    bool any = take_each<nav_msgs_msg_dds__Odometry_>(
        *odom, [&](const nav_msgs_msg_dds__Odometry_& m) { emit(odom_json(m)); });
    any |= take_each<diagnostic_msgs_msg_dds__DiagnosticArray_>(
        *diagnostics,
        [&](const diagnostic_msgs_msg_dds__DiagnosticArray_& m) { emit(diagnostics_json(m)); });
    any |= take_each<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
        *results, [&](const tclf_msgs_msg_dds__TrajectoryRequestResult_& m) {
          emit(result_json(result_of(m)));
        });
    if (!any) std::this_thread::sleep_for(Millis(5));
  }
  return lines;
}

std::string result_json(const Result& r) {
  char head[320];
  std::snprintf(
      head, sizeof head,
      "{\"type\":\"result\",\"stamp\":%" PRId32 ".%09" PRIu32 ",\"request_stamp\":%" PRId32
      ".%09" PRIu32 ",\"request_seq\":%" PRIu32
      ",\"kind\":\"%s\",\"accepted\":%s,\"trajectory_id\":%" PRIu32 ",\"reason_code\":%u,",
      r.stamp.sec, r.stamp.nanosec, r.request_stamp.sec, r.request_stamp.nanosec, r.request_seq,
      r.kind == 1   ? "timed"
      : r.kind == 2 ? "untimed"
                    : "unknown",
      r.accepted ? "true" : "false", r.trajectory_id, unsigned{r.reason_code});
  return head + ("\"reason\":" + json_string(r.reason)) + ",\"message\":" + json_string(r.message) +
         "}";
}

}  // namespace tclf::nav
