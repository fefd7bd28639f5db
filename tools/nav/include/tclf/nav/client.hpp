#pragma once
// tclf-nav's DDS side: a participant on ros2.domain_id with the transport's own domain set-up
// (CYCLONEDDS_URI, else loopback only), whose readers and writers take their topics, types and
// QoS from the transport's endpoint table (tclf/ros2/endpoints.hpp) under the controller's
// [ros2] names, so it meets tclf-controller as a ROS 2 node would. Tools only: allocates, blocks.
#include <dds/dds.h>

#include <chrono>
#include <expected>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "tclf/firmware/config.hpp"
#include "tclf/nav/path_file.hpp"
#include "tclf/ros2/detail/dds_support.hpp"
#include "tclf/ros2/endpoints.hpp"
#include "tclf/ros2/messages.hpp"

namespace tclf::nav {

using Millis = std::chrono::milliseconds;

// tclf_msgs/msg/TrajectoryRequestResult as received.
struct Result {
  ros2::RosTime stamp;
  ros2::RosTime request_stamp;
  std::uint32_t request_seq = 0;
  std::uint32_t trajectory_id = 0;
  std::uint8_t kind = 0;  // 1 timed, 2 untimed
  bool accepted = false;
  std::uint8_t reason_code = 0;
  std::string reason;
  std::string message;
};

// The chair's map pose and its (x, y, yaw) variances, for a correction.
struct MapPose {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
  double var_xy_m2 = 0.0;
  double var_theta_rad2 = 0.0;
};

// One received sample of watch, as one JSON object (no newline); false stops watching.
using LineSink = std::function<bool(const std::string&)>;

class Client {
 public:
  static std::expected<std::unique_ptr<Client>, std::string> open(
      const firmware::Ros2Config& config);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // The endpoint a path goes to: the timed- or the untimed-path topic (replace), or its append
  // variant (append: the path continues the running reference).
  [[nodiscard]] static ros2::Endpoint path_endpoint(const PathFile& path,
                                                    ros2::PathMode mode = ros2::PathMode::replace) {
    if (mode == ros2::PathMode::append) {
      return path.timed ? ros2::Endpoint::timed_path_append : ros2::Endpoint::untimed_path_append;
    }
    return path.timed ? ros2::Endpoint::timed_path : ros2::Endpoint::untimed_path;
  }
  // A cancel is an empty Path; it goes to untimed_path_append_topic, tclf's own (a remapped
  // untimed_path_topic may be Nav2's plan, which tclf-nav leaves to Nav2).
  static constexpr ros2::Endpoint kCancelEndpoint = ros2::Endpoint::untimed_path_append;
  // "rt/tclf/timed_path", as the controller names it under its [ros2] keys.
  [[nodiscard]] std::string dds_topic(ros2::Endpoint endpoint) const;

  // Publishes the path, stamped `stamp` (how its answer is found), once the controller's reader
  // is matched (at most match_timeout); the reader for its answer is made first, so that the
  // answer cannot be missed.
  std::expected<void, std::string> send_path(const PathFile& path, ros2::RosTime stamp,
                                             Millis match_timeout,
                                             ros2::PathMode mode = ros2::PathMode::replace);
  // A cancel (an empty Path on kCancelEndpoint): the running reference slows to a stop along
  // its path. Its answer is found by `stamp` as a path's.
  std::expected<void, std::string> send_cancel(ros2::RosTime stamp, Millis match_timeout);
  // The TrajectoryRequestResult whose request_stamp is `stamp`, within timeout.
  std::optional<Result> wait_result(ros2::RosTime stamp, Millis timeout);

  // The correction as the controller's correction_source takes it: "pose": a
  // PoseWithCovarianceStamped on pose_topic, stamped now; "tf": the map -> odom transform that
  // puts base_frame at `pose`, from the controller's newest odometry (odom -> base) on
  // odom_topic, stamped with that odometry's stamp. Waits for the controller's reader (and,
  // tf, its odometry) at most timeout.
  std::expected<std::string, std::string> send_pose(const MapPose& pose, Millis timeout);

  // Hands odometry, diagnostics and request results as JSON lines to sink until `count` lines
  // (0: no limit), the sink says stop, or timeout; the number of lines.
  std::size_t watch(std::size_t count, Millis timeout, const LineSink& sink);

 private:
  explicit Client(const firmware::Ros2Config& config) : config_(config) {}
  std::expected<dds_entity_t, std::string> endpoint(ros2::Endpoint endpoint, bool writer);
  std::expected<void, std::string> wait_matched(dds_entity_t writer, ros2::Endpoint endpoint,
                                                Millis timeout);

  firmware::Ros2Config config_;
  ros2::detail::DomainRef domain_;
  dds_entity_t participant_ = 0;
  struct Entity {
    ros2::Endpoint endpoint;
    bool writer;
    dds_entity_t entity;
  };
  std::vector<Entity> entities_;
};

// JSON text of a string (quoted, escaped), and a result as watch and send-path print it.
std::string json_string(std::string_view text);
std::string result_json(const Result& result);
// A correction's map -> odom from the chair's map pose and its odometry (planar poses: x, y,
// heading): map_T_odom = map_T_base * inverse(odom_T_base).
struct Planar {
  double x_m = 0.0, y_m = 0.0, theta_rad = 0.0;
};
Planar map_to_odom(const Planar& map_base, const Planar& odom_base);

}  // namespace tclf::nav
