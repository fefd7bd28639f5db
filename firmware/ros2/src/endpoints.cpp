#include "tclf/ros2/endpoints.hpp"

#include <cstring>
#include <ctime>

#include "tclf/ros2/messages.hpp"

namespace tclf::ros2 {

RosTime ros_now() {
  timespec now{};
  clock_gettime(CLOCK_REALTIME, &now);
  return {static_cast<std::int32_t>(now.tv_sec), static_cast<std::uint32_t>(now.tv_nsec)};
}

const char* to_string(Endpoint endpoint) {
  switch (endpoint) {
    case Endpoint::timed_path:
      return "timed_path";
    case Endpoint::untimed_path:
      return "untimed_path";
    case Endpoint::timed_path_append:
      return "timed_path_append";
    case Endpoint::untimed_path_append:
      return "untimed_path_append";
    case Endpoint::tf_in:
      return "tf_in";
    case Endpoint::pose_in:
      return "pose_in";
    case Endpoint::odom:
      return "odom";
    case Endpoint::tf_out:
      return "tf_out";
    case Endpoint::diagnostics:
      return "diagnostics";
    case Endpoint::results:
      return "results";
  }
  return "unknown";
}

const char* to_string(Reliability reliability) {
  return reliability == Reliability::reliable ? "reliable" : "best_effort";
}

const char* to_string(Durability durability) {
  return durability == Durability::transient_local ? "transient_local" : "volatile";
}

const firmware::Ros2Name& endpoint_topic(const firmware::Ros2Config& config, Endpoint endpoint) {
  switch (endpoint) {
    case Endpoint::timed_path:
      return config.timed_path_topic;
    case Endpoint::untimed_path:
      return config.untimed_path_topic;
    case Endpoint::timed_path_append:
      return config.timed_path_append_topic;
    case Endpoint::untimed_path_append:
      return config.untimed_path_append_topic;
    case Endpoint::tf_in:
    case Endpoint::tf_out:
      return config.tf_topic;
    case Endpoint::pose_in:
      return config.pose_topic;
    case Endpoint::odom:
      return config.odom_topic;
    case Endpoint::diagnostics:
      return config.diagnostics_topic;
    case Endpoint::results:
      return config.results_topic;
  }
  return config.odom_topic;
}

bool endpoint_enabled(const firmware::Ros2Config& config, Endpoint endpoint) {
  switch (endpoint) {
    case Endpoint::tf_in:
      return config.correction_source == firmware::Ros2CorrectionSource::tf;
    case Endpoint::pose_in:
      return config.correction_source == firmware::Ros2CorrectionSource::pose;
    case Endpoint::tf_out:
      return config.publish_odom_tf == firmware::Ros2Switch::on;
    default:
      return true;
  }
}

bool endpoint_dds_topic(const firmware::Ros2Config& config, Endpoint endpoint,
                        firmware::Ros2Topic& out) {
  firmware::Ros2Topic fully_qualified{};
  return firmware::resolve_ros2_topic(config.node_namespace.data(), config.node_name.data(),
                                      endpoint_topic(config, endpoint).data(), fully_qualified) &&
         firmware::dds_topic_name(fully_qualified.data(), out);
}

bool dds_type_name(std::string_view ros_type, std::array<char, kTypeNameCapacity>& out) {
  const std::size_t first = ros_type.find('/');
  const std::size_t last = ros_type.rfind('/');
  if (first == std::string_view::npos || first == last || first == 0 ||
      last + 1 == ros_type.size() || ros_type.substr(first, last - first + 1) != "/msg/") {
    return false;
  }
  const std::string_view package = ros_type.substr(0, first);
  const std::string_view name = ros_type.substr(last + 1);
  const std::size_t length = package.size() + std::strlen("::msg::dds_::") + name.size() + 1;
  if (length + 1 > out.size()) return false;
  std::size_t at = 0;
  for (const std::string_view part :
       {package, std::string_view("::msg::dds_::"), name, std::string_view("_")}) {
    std::memcpy(out.data() + at, part.data(), part.size());
    at += part.size();
  }
  out[at] = '\0';
  return true;
}

}  // namespace tclf::ros2
