// tclf-nav's client against the ROS 2 transport's own participant (the controller's side, in the
// same process, on loopback in a domain of the test's own): a path is answered by the result that
// carries its stamp, accepted or refused; a correction arrives as the correction_source takes it;
// watch prints what the controller publishes.
#include <gtest/gtest.h>

#include <cmath>
#include <mutex>
#include <vector>

#include "dds_test_support.hpp"
#include "tclf/nav/client.hpp"
#include "tclf/ros2/participant.hpp"

namespace {

using namespace tclf;
using tclf::ros2::test::require_loopback_config;
using tclf::ros2::test::test_domain;
using tclf::ros2::test::wait_until;

// The controller's side: accepts a path unless it starts beyond x = 100 m (refused as outside the
// envelope), as ReferenceFrontEnd answers through the outbox.
class ControllerSink : public ros2::ReferenceSink {
 public:
  explicit ControllerSink(ros2::Outbox& outbox) : outbox_(outbox) {}
  void on_path(const ros2::PathRequest& p) override { answer(p); }
  void on_correction(const ros2::PoseCorrection& c) override {
    const std::lock_guard lock(mutex);
    corrections.push_back(c);
  }
  std::mutex mutex;
  std::vector<ros2::PathPose> last_poses;
  ros2::RequestKind last_kind{};
  ros2::PathMode last_mode{};
  std::vector<ros2::PoseCorrection> corrections;

 private:
  void answer(const ros2::PathRequest& p) {
    ros2::RequestResult r;
    r.request_stamp = p.stamp;
    r.request_seq = p.request_seq;
    r.kind = p.kind;
    r.accepted = p.count == 0 || p.poses[0].x_m < 100.0;  // empty: a cancel
    r.trajectory_id = r.accepted ? 40 + p.request_seq : 0;
    r.reason_code = r.accepted ? 0 : 20;
    ros2::copy_text(r.reason, r.accepted ? "ok" : "outside_envelope");
    ros2::copy_text(r.message, r.accepted ? "" : "speed above [envelope] v_max_mps");
    {
      const std::lock_guard lock(mutex);
      last_poses.assign(p.poses.begin(), p.poses.begin() + static_cast<long>(p.count));
      last_kind = p.kind;
      last_mode = p.mode;
    }
    outbox_.post_result(r);
  }
  ros2::Outbox& outbox_;
};

class NavClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    require_loopback_config();
    config.mode = firmware::Ros2Mode::on;
    config.domain_id = test_domain();
    config.node_namespace = firmware::ros2_name("/chair");
    config.odom_period_ms = 10;
    config.max_requests_per_s = 100;
  }
  void start() {
    auto made = ros2::Ros2Participant::create(config, sink, outbox);
    ASSERT_TRUE(made.has_value()) << made.error().message();
    controller = std::move(*made);
    ASSERT_TRUE(controller->start().has_value());
    auto opened = nav::Client::open(config);
    ASSERT_TRUE(opened.has_value()) << opened.error();
    client = std::move(*opened);
  }
  void TearDown() override {
    if (controller) controller->stop();
  }
  nav::PathFile path(const char* csv) {
    auto parsed = nav::parse_path_text(csv, nav::PathFormat::csv, "test.csv");
    EXPECT_TRUE(parsed.has_value()) << parsed.error();
    return parsed.value_or(nav::PathFile{});
  }

  firmware::Ros2Config config;
  ros2::Outbox outbox;
  ControllerSink sink{outbox};
  std::unique_ptr<ros2::Ros2Participant> controller;
  std::unique_ptr<nav::Client> client;
};

TEST_F(NavClientTest, APathIsAnsweredByTheResultWithItsStamp) {
  start();
  // The topics are the controller's [ros2] names under its namespace.
  EXPECT_EQ(client->dds_topic(ros2::Endpoint::timed_path), "rt/chair/tclf/timed_path");

  const nav::PathFile timed = path("t,x,y,theta\n0,0,0,0\n2,1,0,0.5\n4,2,0.5,0.5\n");
  const ros2::RosTime stamp{1'700'000'000, 250};
  ASSERT_TRUE(client->send_path(timed, stamp, std::chrono::seconds(5)).has_value());
  const auto accepted = client->wait_result(stamp, std::chrono::seconds(5));
  ASSERT_TRUE(accepted.has_value());
  EXPECT_TRUE(accepted->accepted);
  EXPECT_EQ(accepted->trajectory_id, 40 + accepted->request_seq);
  EXPECT_EQ(accepted->kind, 1);
  {
    const std::lock_guard lock(sink.mutex);
    ASSERT_EQ(sink.last_poses.size(), 3U);
    EXPECT_NEAR(sink.last_poses[1].t_s, 2.0, 1e-9);  // the file's t, through the pose stamps
    EXPECT_NEAR(sink.last_poses[2].y_m, 0.5, 1e-12);
    EXPECT_TRUE(sink.last_poses[2].has_heading);
    EXPECT_NEAR(sink.last_poses[2].heading_rad, 0.5, 1e-12);
  }

  // An untimed path goes to the untimed topic; the refusal comes back with its reason. A second
  // tclf-nav gets the earlier answer first (the results are transient local) and must not take
  // it for its own.
  auto second = nav::Client::open(config);
  ASSERT_TRUE(second.has_value()) << second.error();
  const nav::PathFile far = path("x,y\n200,0\n201,0\n");
  const ros2::RosTime stamp2{1'700'000'001, 0};
  ASSERT_TRUE((*second)->send_path(far, stamp2, std::chrono::seconds(5)).has_value());
  const auto refused = (*second)->wait_result(stamp2, std::chrono::seconds(5));
  ASSERT_TRUE(refused.has_value());
  EXPECT_FALSE(refused->accepted);
  EXPECT_EQ(refused->kind, 2);
  EXPECT_EQ(refused->reason, "outside_envelope");
  EXPECT_EQ(refused->reason_code, 20);
  EXPECT_EQ(refused->message, "speed above [envelope] v_max_mps");
  const std::lock_guard lock(sink.mutex);
  EXPECT_EQ(sink.last_kind, ros2::RequestKind::untimed);
  EXPECT_FALSE(sink.last_poses[0].has_heading);  // no theta: the zero quaternion
}

// send-path --append goes to the append variant of the path's topic; cancel is an empty Path,
// answered as a path is.
TEST_F(NavClientTest, AnAppendGoesToTheAppendTopicAndACancelIsAnEmptyPath) {
  start();
  EXPECT_EQ(client->dds_topic(
                nav::Client::path_endpoint(path("x,y\n0,0\n1,0\n"), ros2::PathMode::append)),
            "rt/chair/tclf/path_append");
  const nav::PathFile timed = path("t,x,y\n0,1,0\n2,2,0\n");
  const ros2::RosTime stamp{1'700'000'010, 0};
  ASSERT_TRUE(
      client->send_path(timed, stamp, std::chrono::seconds(5), ros2::PathMode::append).has_value());
  const auto appended = client->wait_result(stamp, std::chrono::seconds(5));
  ASSERT_TRUE(appended.has_value());
  EXPECT_TRUE(appended->accepted);
  {
    const std::lock_guard lock(sink.mutex);
    EXPECT_EQ(sink.last_kind, ros2::RequestKind::timed);
    EXPECT_EQ(sink.last_mode, ros2::PathMode::append);
    EXPECT_EQ(sink.last_poses.size(), 2U);
  }
  const ros2::RosTime stamp2{1'700'000'011, 0};
  ASSERT_TRUE(client->send_cancel(stamp2, std::chrono::seconds(5)).has_value());
  const auto cancelled = client->wait_result(stamp2, std::chrono::seconds(5));
  ASSERT_TRUE(cancelled.has_value());
  EXPECT_TRUE(cancelled->accepted);
  EXPECT_EQ(cancelled->request_seq, appended->request_seq + 1);
  const std::lock_guard lock(sink.mutex);
  EXPECT_TRUE(sink.last_poses.empty());
}

TEST_F(NavClientTest, APoseGoesOnPoseTopicWithItsCovariance) {
  config.correction_source = firmware::Ros2CorrectionSource::pose;
  start();
  const auto sent = client->send_pose({1.5, -2.0, 0.75, 0.01, 0.04}, std::chrono::seconds(5));
  ASSERT_TRUE(sent.has_value()) << sent.error();
  ASSERT_TRUE(wait_until([&] {
    const std::lock_guard lock(sink.mutex);
    return !sink.corrections.empty();
  }));
  const std::lock_guard lock(sink.mutex);
  const ros2::PoseCorrection& c = sink.corrections.back();
  EXPECT_EQ(c.kind, ros2::CorrectionKind::base_in_map);
  EXPECT_NEAR(c.x_m, 1.5, 1e-12);
  EXPECT_NEAR(c.y_m, -2.0, 1e-12);
  EXPECT_NEAR(c.heading_rad, 0.75, 1e-12);
  EXPECT_DOUBLE_EQ(c.covariance[0], 0.01);
  EXPECT_DOUBLE_EQ(c.covariance[4], 0.01);
  EXPECT_DOUBLE_EQ(c.covariance[8], 0.04);
}

TEST_F(NavClientTest, WithTfThePoseBecomesMapToOdomFromTheControllersOdometry) {
  config.correction_source = firmware::Ros2CorrectionSource::tf;
  start();
  ros2::OdometrySample odom;
  odom.stamp = ros2::ros_now();
  odom.x_m = 1.0;
  odom.y_m = 0.5;
  odom.heading_rad = 0.3;
  outbox.post_odometry(odom);
  const auto sent = client->send_pose({3.0, 2.0, 1.3, 0.0, 0.0}, std::chrono::seconds(5));
  ASSERT_TRUE(sent.has_value()) << sent.error();
  ASSERT_TRUE(wait_until([&] {
    const std::lock_guard lock(sink.mutex);
    return !sink.corrections.empty();
  }));
  const std::lock_guard lock(sink.mutex);
  const ros2::PoseCorrection& c = sink.corrections.back();
  EXPECT_EQ(c.kind, ros2::CorrectionKind::map_to_odom);
  EXPECT_EQ(c.stamp, odom.stamp);  // the odometry's own stamp
  // map_T_odom * odom_T_base is the pose that was sent.
  const double ct = std::cos(c.heading_rad), st = std::sin(c.heading_rad);
  EXPECT_NEAR(c.x_m + ct * odom.x_m - st * odom.y_m, 3.0, 1e-9);
  EXPECT_NEAR(c.y_m + st * odom.x_m + ct * odom.y_m, 2.0, 1e-9);
  EXPECT_NEAR(c.heading_rad + odom.heading_rad, 1.3, 1e-9);
}

TEST_F(NavClientTest, WatchPrintsOdometryAndResultsAsJsonLines) {
  start();
  ros2::OdometrySample odom;
  odom.x_m = 0.25;
  odom.v_mps = 0.5;
  outbox.post_odometry(odom);
  ros2::RequestResult r;
  r.request_seq = 7;
  r.accepted = false;
  r.reason_code = 81;
  ros2::copy_text(r.reason, "malformed");
  ros2::copy_text(r.message, "a \"quoted\" word");
  outbox.post_result(r);
  bool odom_seen = false, result_seen = false;
  client->watch(0, std::chrono::seconds(5), [&](const std::string& line) -> bool {
    EXPECT_EQ(line.front(), '{');
    EXPECT_EQ(line.back(), '}');
    if (line.starts_with("{\"type\":\"odom\"")) {
      odom_seen = odom_seen || line.find("\"x\":0.25,") != std::string::npos;
    }
    if (line.starts_with("{\"type\":\"result\"")) {
      result_seen = line.find("\"request_seq\":7,") != std::string::npos &&
                    line.find("\"message\":\"a \\\"quoted\\\" word\"") != std::string::npos;
    }
    if (!odom_seen) outbox.post_odometry(odom);
    return !(odom_seen && result_seen);
  });
  EXPECT_TRUE(odom_seen);
  EXPECT_TRUE(result_seen);
}

TEST(NavClientAlone, WithoutAControllerThereIsNoReader) {
  require_loopback_config();
  firmware::Ros2Config config;
  config.domain_id = test_domain();
  auto client = nav::Client::open(config);
  ASSERT_TRUE(client.has_value()) << client.error();
  auto parsed = nav::parse_path_text("0,0\n1,0\n", nav::PathFormat::csv, "p.csv");
  ASSERT_TRUE(parsed.has_value());
  const auto sent = (*client)->send_path(*parsed, ros2::ros_now(), std::chrono::milliseconds(200));
  ASSERT_FALSE(sent.has_value());
  EXPECT_NE(sent.error().find("no reader on rt/tclf/path within 200 ms"), std::string::npos)
      << sent.error();
}

}  // namespace
