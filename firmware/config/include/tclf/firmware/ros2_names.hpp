#pragma once
// ROS 2 names as rcl and rmw check them (rcl validate_topic_name.c, rmw validate_namespace.c and
// validate_node_name.c), their resolution to fully qualified names (design.ros2.org, "Topic and
// Service name mapping to DDS"), and the DDS topic name rmw_cyclonedds_cpp puts on the wire:
// "rt" + the fully qualified name (rmw_node.cpp, make_fqtopic with ROS_TOPIC_PREFIX). Frame ids
// follow tf2: no leading '/' (tf2 strips it and warns), no white space.
#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <string_view>

#include "tclf/core/error.hpp"
#include "tclf/firmware/config.hpp"

namespace tclf::firmware {

struct ConfigKey;

enum class Ros2NameKind : std::uint8_t { topic, namespace_name, node, frame };

// nullptr when text is a valid name of that kind, else what is wrong with it (a fixed string).
const char* ros2_name_problem(Ros2NameKind kind, std::string_view text);

// Fully qualified topic names and DDS topic names fit here (rmw allows 255 characters).
inline constexpr std::size_t kRos2TopicCapacity = 256;
using Ros2Topic = std::array<char, kRos2TopicCapacity>;

// "/x" stays "/x"; "~/x" is "<namespace>/<node>/x"; "x" is "<namespace>/x". namespace "" is the
// root. For names ros2_name_problem accepted; false when the result does not fit.
bool resolve_ros2_topic(std::string_view node_namespace, std::string_view node,
                        std::string_view topic, Ros2Topic& out);
// The DDS topic of a fully qualified ROS 2 topic: "rt/tf" for "/tf".
bool dds_topic_name(std::string_view fully_qualified, Ros2Topic& out);

// The schema's checks of a KeyType::name row: length in [row.min, row.max].
std::expected<void, Error> check_ros2_name_length(const ConfigKey& row, const Ros2Name& name);
std::expected<void, Error> read_ros2_name(const ConfigKey& row, std::string_view text,
                                          Ros2Name& out);
// [ros2] rules: each name's form, frames distinct, no two endpoints on one topic (but tf in and
// out), odometry no faster than the loop.
std::expected<void, Error> validate_ros2(const Ros2Config& ros2, const LoopConfig& loop);

}  // namespace tclf::firmware
