#pragma once
// Every DDS endpoint the transport creates: its ROS 2 type, direction, topic (a [ros2] key),
// frame, units and QoS, with where the QoS comes from. The participant creates its readers and
// writers from this table; docs/ros2.md's topic table is printed from it (tclf-nav topics).
//
// QoS is what rmw_cyclonedds_cpp's create_readwrite_qos makes of the ROS 2 profile the other
// side uses: KEEP_LAST(depth), RELIABLE or BEST_EFFORT, VOLATILE or TRANSIENT_LOCAL (with the
// durability service history set to the same KEEP_LAST depth), liveliness AUTOMATIC, no
// deadline, no lifespan, autodispose off.
#include <array>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/ros2_names.hpp"

namespace tclf::ros2 {

enum class Reliability : std::uint8_t { best_effort, reliable };
enum class Durability : std::uint8_t { volatile_, transient_local };

struct Qos {
  Reliability reliability = Reliability::reliable;
  Durability durability = Durability::volatile_;
  std::int32_t depth = 10;  // history KEEP_LAST(depth)
};

enum class Endpoint : std::uint8_t {
  timed_path,
  untimed_path,
  timed_path_append,
  untimed_path_append,
  tf_in,
  pose_in,
  odom,
  tf_out,
  diagnostics,
  results,
};
inline constexpr std::size_t kEndpointCount = 10;

struct EndpointInfo {
  Endpoint endpoint;
  const char* ros_type;  // "nav_msgs/msg/Path"
  bool writer;
  const char* topic_key;  // the [ros2] key naming its topic
  Qos qos;
  const char* frame;
  const char* units;
  const char* qos_source;
};

inline constexpr std::array<EndpointInfo, kEndpointCount> kEndpoints{{
    {Endpoint::timed_path,
     "nav_msgs/msg/Path",
     false,
     "timed_path_topic",
     {Reliability::reliable, Durability::volatile_, 10},
     "map_frame (path and every pose)",
     "m; header.stamp of each pose: its time",
     "rclcpp default QoS (rmw_qos_profile_default)"},
    {Endpoint::untimed_path,
     "nav_msgs/msg/Path",
     false,
     "untimed_path_topic",
     {Reliability::reliable, Durability::volatile_, 10},
     "map_frame (path and every pose)",
     "m",
     "rclcpp default QoS; takes Nav2 planner_server's plan (QoS depth 1, reliable, volatile)"},
    {Endpoint::timed_path_append,
     "nav_msgs/msg/Path",
     false,
     "timed_path_append_topic",
     {Reliability::reliable, Durability::volatile_, 10},
     "map_frame (path and every pose)",
     "m; header.stamp of each pose: its time",
     "as timed_path_topic"},
    {Endpoint::untimed_path_append,
     "nav_msgs/msg/Path",
     false,
     "untimed_path_append_topic",
     {Reliability::reliable, Durability::volatile_, 10},
     "map_frame (path and every pose)",
     "m",
     "as untimed_path_topic"},
    {Endpoint::tf_in,
     "tf2_msgs/msg/TFMessage",
     false,
     "tf_topic",
     {Reliability::reliable, Durability::volatile_, 100},
     "map_frame → odom_frame",
     "m, rad",
     "tf2_ros DynamicListenerQoS (depth 100)"},
    {Endpoint::pose_in,
     "geometry_msgs/msg/PoseWithCovarianceStamped",
     false,
     "pose_topic",
     {Reliability::reliable, Durability::transient_local, 1},
     "base_frame in map_frame",
     "m, rad; covariance m², rad²",
     "nav2_amcl's amcl_pose publisher: KeepLast(1), reliable, transient local"},
    {Endpoint::odom,
     "nav_msgs/msg/Odometry",
     true,
     "odom_topic",
     {Reliability::reliable, Durability::volatile_, 10},
     "odom_frame; child base_frame (twist in base_frame)",
     "m, rad; m/s, rad/s",
     "rclcpp default QoS (Nav2's odometry subscription: SystemDefaultsQoS)"},
    {Endpoint::tf_out,
     "tf2_msgs/msg/TFMessage",
     true,
     "tf_topic",
     {Reliability::reliable, Durability::volatile_, 100},
     "odom_frame → base_frame",
     "m, rad",
     "tf2_ros DynamicBroadcasterQoS (depth 100)"},
    {Endpoint::diagnostics,
     "diagnostic_msgs/msg/DiagnosticArray",
     true,
     "diagnostics_topic",
     {Reliability::reliable, Durability::volatile_, 1},
     "–",
     "see docs/ros2.md",
     "diagnostic_updater's /diagnostics publisher (depth 1)"},
    {Endpoint::results,
     "tclf_msgs/msg/TrajectoryRequestResult",
     true,
     "results_topic",
     {Reliability::reliable, Durability::transient_local, 10},
     "map_frame",
     "–",
     "rclcpp default QoS, transient local so that a late subscriber sees the last 10"},
}};

[[nodiscard]] constexpr const EndpointInfo& endpoint_info(Endpoint endpoint) {
  return kEndpoints[static_cast<std::size_t>(endpoint)];
}
[[nodiscard]] const char* to_string(Endpoint endpoint);
[[nodiscard]] const char* to_string(Reliability reliability);
[[nodiscard]] const char* to_string(Durability durability);

// The [ros2] name of the endpoint's topic, as configured (relative or absolute).
[[nodiscard]] const firmware::Ros2Name& endpoint_topic(const firmware::Ros2Config& config,
                                                       Endpoint endpoint);
// Whether the configuration uses the endpoint (tf_in with correction_source = tf, ...).
[[nodiscard]] bool endpoint_enabled(const firmware::Ros2Config& config, Endpoint endpoint);
// The DDS topic: "rt" + the fully qualified name; false when it does not fit.
bool endpoint_dds_topic(const firmware::Ros2Config& config, Endpoint endpoint,
                        firmware::Ros2Topic& out);

// The DDS type name rmw_cyclonedds_cpp gives a ROS 2 type (MessageTypeSupport_impl.hpp):
// "pkg/msg/T" → "pkg::msg::dds_::T_". False when ros_type is not pkg/msg/T or does not fit.
inline constexpr std::size_t kTypeNameCapacity = 128;
bool dds_type_name(std::string_view ros_type, std::array<char, kTypeNameCapacity>& out);

}  // namespace tclf::ros2
