// [ros2]: the ROS 2 name rules (rcl validate_topic_name, rmw validate_namespace and
// validate_node_name), name resolution, the DDS topic name ("rt" + fully qualified name, as
// rmw_cyclonedds_cpp's make_fqtopic) and the section's validation.
#include <gtest/gtest.h>

#include <string>

#include "tclf/firmware/config.hpp"
#include "tclf/firmware/ros2_names.hpp"

namespace {

using namespace tclf::firmware;

std::string resolved(std::string_view ns, std::string_view node, std::string_view topic) {
  Ros2Topic out{};
  EXPECT_TRUE(resolve_ros2_topic(ns, node, topic, out));
  return out.data();
}

// The message without its position ("config:LINE:COLUMN: " or "config: "), or "(accepted)".
std::string error_of(const std::string& toml) {
  const auto config = parse_config(toml);
  if (config) return "(accepted)";
  const std::string message(config.error().message());
  EXPECT_EQ(message.rfind("config:", 0), 0U) << message;
  const std::size_t colon_space = message.find(": ");
  return colon_space == std::string::npos ? message : message.substr(colon_space + 2);
}

TEST(Ros2Names, TopicsFollowRcl) {
  for (const char* good : {"odom", "/tf", "~/status", "~", "tclf/timed_path", "a_1/b2", "_x"}) {
    EXPECT_EQ(ros2_name_problem(Ros2NameKind::topic, good), nullptr) << good;
  }
  for (const char* bad : {"", "/", "odom/", "a//b", "1odom", "a/2b", "od om", "a-b", "x~", "~x",
                          "{node}/x", "/tf\n"}) {
    EXPECT_NE(ros2_name_problem(Ros2NameKind::topic, bad), nullptr) << bad;
  }
}

TEST(Ros2Names, NamespacesNodesAndFrames) {
  EXPECT_EQ(ros2_name_problem(Ros2NameKind::namespace_name, ""), nullptr);
  EXPECT_EQ(ros2_name_problem(Ros2NameKind::namespace_name, "/"), nullptr);
  EXPECT_EQ(ros2_name_problem(Ros2NameKind::namespace_name, "/chair_1/nav"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::namespace_name, "chair"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::namespace_name, "/chair/"), nullptr);
  EXPECT_EQ(ros2_name_problem(Ros2NameKind::node, "tclf_1"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::node, "tclf/x"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::node, "9tclf"), nullptr);
  EXPECT_EQ(ros2_name_problem(Ros2NameKind::frame, "base_link"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::frame, "/map"), nullptr);
  EXPECT_NE(ros2_name_problem(Ros2NameKind::frame, "base link"), nullptr);
}

TEST(Ros2Names, ResolutionAndTheDdsTopic) {
  EXPECT_EQ(resolved("", "tclf", "odom"), "/odom");
  EXPECT_EQ(resolved("/", "tclf", "odom"), "/odom");
  EXPECT_EQ(resolved("/chair1", "tclf", "odom"), "/chair1/odom");
  EXPECT_EQ(resolved("/chair1", "tclf", "/tf"), "/tf");
  EXPECT_EQ(resolved("/chair1", "tclf", "~/status"), "/chair1/tclf/status");
  EXPECT_EQ(resolved("", "tclf", "~"), "/tclf");
  Ros2Topic dds{};
  ASSERT_TRUE(dds_topic_name("/tf", dds));
  EXPECT_STREQ(dds.data(), "rt/tf");
  ASSERT_TRUE(dds_topic_name("/chair1/tclf/timed_path", dds));
  EXPECT_STREQ(dds.data(), "rt/chair1/tclf/timed_path");
}

TEST(Ros2Config, DefaultsAreValidAndTheSectionIsRead) {
  EXPECT_TRUE(validate_config(FirmwareConfig{}).has_value());
  const auto config = parse_config(
      "[ros2]\nmode = \"on\"\ndomain_id = 42\nnamespace = \"/chair1\"\n"
      "untimed_path_topic = \"plan\"\ncorrection_source = \"pose\"\n"
      "max_requests_per_s = 10\nodom_pose_variance = [0.01, 0.02, 0.05]\n"
      "odom_twist_variance = [0.004, 0.0001, 0.09]\n");
  ASSERT_TRUE(config.has_value()) << config.error().message();
  EXPECT_EQ(config->ros2.mode, Ros2Mode::on);
  EXPECT_EQ(config->ros2.domain_id, 42);
  EXPECT_STREQ(config->ros2.node_namespace.data(), "/chair1");
  EXPECT_STREQ(config->ros2.untimed_path_topic.data(), "plan");
  EXPECT_EQ(config->ros2.correction_source, Ros2CorrectionSource::pose);
  EXPECT_EQ(config->ros2.max_requests_per_s, 10);
  EXPECT_EQ(config->ros2.odom_pose_variance, (std::array<double, 3>{0.01, 0.02, 0.05}));
  EXPECT_EQ(config->ros2.odom_twist_variance, (std::array<double, 3>{0.004, 0.0001, 0.09}));
}

TEST(Ros2Config, BadValuesAreRefusedWithTheKeyAndTheRule) {
  EXPECT_EQ(error_of("[ros2]\ndomain_id = 233\n"), "ros2.domain_id = 233 is outside [0, 232]");
  EXPECT_EQ(error_of("[ros2]\nodom_topic = \"od om\"\n"),
            "ros2.odom_topic = \"od om\" may hold only A-Z, a-z, 0-9, '_' and '/'");
  EXPECT_EQ(error_of("[ros2]\nmap_frame = \"/map\"\n"),
            "ros2.map_frame = \"/map\" starts with '/' (tf2 frame ids have none)");
  EXPECT_EQ(error_of("[ros2]\nodom_topic = \"\"\n"),
            "ros2.odom_topic = \"\" must be 1 to 63 characters");
  EXPECT_NE(error_of("[ros2]\nodom_topic = \"" + std::string(64, 'a') + "\"\n")
                .find("\" must be 1 to 63 characters"),
            std::string::npos);
  EXPECT_NE(error_of("[ros2]\nodom_frame = \"map\"\n").find("three different frames"),
            std::string::npos);
  EXPECT_EQ(error_of("[ros2]\nresults_topic = \"/odom\"\n"),
            "ros2.odom_topic and ros2.results_topic are both the topic /odom: give each its own");
  // The same topic reached through the namespace and absolutely.
  EXPECT_EQ(error_of("[ros2]\nnamespace = \"/c\"\ntimed_path_topic = \"/c/tclf/path\"\n"),
            "ros2.timed_path_topic and ros2.untimed_path_topic are both the topic /c/tclf/path: "
            "give each its own");
  EXPECT_NE(
      error_of(
          "[loop]\nperiod_ms = 20\n[timeouts]\nodometry_ms = 40\n[ros2]\nodom_period_ms = 10\n")
          .find("ros2.odom_period_ms = 10 is shorter than loop.period_ms = 20"),
      std::string::npos);
  // A variance of 0 claims exact odometry (a fuser would trust it over everything else).
  EXPECT_NE(
      error_of("[ros2]\nodom_pose_variance = [0.001, 0.001, 0]\n").find("ros2.odom_pose_variance"),
      std::string::npos);
  EXPECT_NE(error_of("[ros2]\nbogus = 1\n").find("unknown key ros2.bogus"), std::string::npos);
}

TEST(Ros2Config, PoseTopicMayBeAnythingWhenTfIsTheSource) {
  // pose_topic is not read with correction_source = "tf": it may name another endpoint's topic.
  EXPECT_EQ(error_of("[ros2]\npose_topic = \"odom\"\n"), "(accepted)");
  EXPECT_NE(error_of("[ros2]\ncorrection_source = \"pose\"\npose_topic = \"odom\"\n")
                .find("are both the topic /odom"),
            std::string::npos);
}

}  // namespace
