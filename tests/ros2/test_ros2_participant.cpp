// The participant against a DDS peer playing the ROS 2 side (on loopback, a domain of the test's
// own): paths and corrections in, handed to the sink or refused with a result; odometry, tf,
// diagnostics and results out. The peer uses the generated types and its own QoS code.
#include <gtest/gtest.h>

#include <cmath>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

#include "dds_peer.hpp"
#include "diagnostic_msgs/msg/DiagnosticArray.h"
#include "geometry_msgs/msg/PoseWithCovarianceStamped.h"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "tclf/ros2/participant.hpp"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"
#include "tf2_msgs/msg/TFMessage.h"

namespace {

using namespace tclf::ros2;
using namespace tclf::ros2::test;
using tclf::firmware::Ros2Config;

class RecordingSink : public ReferenceSink {
 public:
  void on_path(const PathRequest& p) override { add(p); }
  void on_correction(const PoseCorrection& c) override {
    const std::lock_guard lock(mutex_);
    corrections_.push_back(c);
    thread_ = std::this_thread::get_id();
  }
  std::size_t paths() {
    const std::lock_guard lock(mutex_);
    return paths_.size();
  }
  PathRequest path(std::size_t i) {
    const std::lock_guard lock(mutex_);
    return *paths_.at(i);
  }
  std::vector<PoseCorrection> corrections() {
    const std::lock_guard lock(mutex_);
    return corrections_;
  }
  std::thread::id thread() {
    const std::lock_guard lock(mutex_);
    return thread_;
  }

 private:
  void add(const PathRequest& p) {
    const std::lock_guard lock(mutex_);
    paths_.push_back(std::make_unique<PathRequest>(p));
    thread_ = std::this_thread::get_id();
  }
  std::mutex mutex_;
  std::vector<std::unique_ptr<PathRequest>> paths_;
  std::vector<PoseCorrection> corrections_;
  std::thread::id thread_{};
};

// A Path with n poses along x, 1 s apart, in frame (poses in "map").
struct PathSample {
  explicit PathSample(std::size_t n, const char* frame = "map", std::int32_t sec = 1000) {
    poses.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      poses[i].header = {{sec + static_cast<std::int32_t>(i), 0}, s("map")};
      poses[i].pose.position = {static_cast<double>(i), 0.5, 0.0};
      poses[i].pose.orientation = {0.0, 0.0, 0.0, 1.0};
    }
    msg.header = {{sec, 123}, s(frame)};
    msg.poses = {static_cast<std::uint32_t>(n), static_cast<std::uint32_t>(n), poses.data(), false};
  }
  std::vector<geometry_msgs_msg_dds__PoseStamped_> poses;
  nav_msgs_msg_dds__Path_ msg{};
};

class ParticipantTest : public ::testing::Test {
 protected:
  void SetUp() override {
    require_loopback_config();
    config.mode = tclf::firmware::Ros2Mode::on;
    config.domain_id = test_domain();
    config.diagnostics_period_ms = 100;
    config.max_requests_per_s = 100;
    ASSERT_TRUE(peer.ok());
  }
  void start() {
    auto made = Ros2Participant::create(config, sink, outbox);
    ASSERT_TRUE(made.has_value()) << made.error().message();
    participant = std::move(*made);
    ASSERT_TRUE(participant->start().has_value());
  }
  void TearDown() override {
    if (participant) participant->stop();
  }
  bool wait_stats(const std::function<bool(const Ros2Stats&)>& pred) {
    return wait_until([&] { return pred(participant->stats()); });
  }

  Ros2Config config;
  RecordingSink sink;
  Outbox outbox;
  Peer peer{test_domain()};
  std::unique_ptr<Ros2Participant> participant;
};

TEST_F(ParticipantTest, TheTopicsAreRos2s) {
  config.node_namespace = tclf::firmware::ros2_name("/chair1");
  start();
  EXPECT_STREQ(participant->dds_topic(Endpoint::timed_path), "rt/chair1/tclf/timed_path");
  EXPECT_STREQ(participant->dds_topic(Endpoint::untimed_path), "rt/chair1/tclf/path");
  EXPECT_STREQ(participant->dds_topic(Endpoint::timed_path_append),
               "rt/chair1/tclf/timed_path_append");
  EXPECT_STREQ(participant->dds_topic(Endpoint::untimed_path_append), "rt/chair1/tclf/path_append");
  EXPECT_STREQ(participant->dds_topic(Endpoint::tf_in), "rt/tf");
  EXPECT_STREQ(participant->dds_topic(Endpoint::pose_in), "");  // correction_source = tf
  EXPECT_STREQ(participant->dds_topic(Endpoint::odom), "rt/chair1/odom");
  EXPECT_STREQ(participant->dds_topic(Endpoint::diagnostics), "rt/diagnostics");
  EXPECT_STREQ(participant->dds_topic(Endpoint::results), "rt/chair1/tclf/request_results");
}

TEST_F(ParticipantTest, PathsReachTheSinkOnTheParticipantsThread) {
  start();
  const dds_entity_t timed = peer.writer("rt/tclf/timed_path", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t untimed = peer.writer("rt/tclf/path", &nav_msgs_msg_dds__Path__desc);
  ASSERT_TRUE(Peer::matched(timed, true) && Peer::matched(untimed, true));
  PathSample three(3);
  ASSERT_EQ(dds_write(timed, &three.msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.paths() == 1; }));
  PathRequest p = sink.path(0);
  EXPECT_EQ(p.kind, RequestKind::timed);
  EXPECT_EQ(p.request_seq, 1u);
  EXPECT_EQ(p.stamp, (RosTime{1000, 123}));
  EXPECT_EQ(p.start, (RosTime{1000, 0}));
  ASSERT_EQ(p.count, 3u);
  EXPECT_EQ(p.poses[2].t_s, 2.0);
  EXPECT_EQ(p.poses[2].x_m, 2.0);
  EXPECT_NE(sink.thread(), std::this_thread::get_id());
  ASSERT_EQ(dds_write(untimed, &three.msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.paths() == 2; }));
  p = sink.path(1);
  EXPECT_EQ(p.kind, RequestKind::untimed);
  EXPECT_EQ(p.request_seq, 2u);
  EXPECT_EQ(p.cruise_mps, config.cruise_speed_mps);
  EXPECT_TRUE(wait_stats([](const Ros2Stats& st) {
    return st.timed_path.accepted == 1 && st.untimed_path.accepted == 1;
  }));
}

// The append variants carry their kind and mode append; an empty Path reaches the sink (the front
// end makes it a cancel), on any path topic.
TEST_F(ParticipantTest, AppendTopicsAppendAndAnEmptyPathIsPassedOn) {
  start();
  const dds_entity_t timed =
      peer.writer("rt/tclf/timed_path_append", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t untimed = peer.writer("rt/tclf/path_append", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t replace = peer.writer("rt/tclf/path", &nav_msgs_msg_dds__Path__desc);
  ASSERT_TRUE(Peer::matched(timed, true) && Peer::matched(untimed, true) &&
              Peer::matched(replace, true));
  PathSample three(3), none(0);
  ASSERT_EQ(dds_write(timed, &three.msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.paths() == 1; }));
  ASSERT_EQ(dds_write(untimed, &three.msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.paths() == 2; }));
  ASSERT_EQ(dds_write(replace, &none.msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.paths() == 3; }));
  const PathRequest t = sink.path(0), u = sink.path(1), c = sink.path(2);
  EXPECT_EQ(t.kind, RequestKind::timed);
  EXPECT_EQ(t.mode, PathMode::append);
  EXPECT_EQ(t.count, 3u);
  EXPECT_EQ(u.kind, RequestKind::untimed);
  EXPECT_EQ(u.mode, PathMode::append);
  EXPECT_EQ(c.mode, PathMode::replace);
  EXPECT_EQ(c.count, 0u);
  EXPECT_EQ(c.stamp, (RosTime{1000, 123}));
  EXPECT_TRUE(wait_stats([](const Ros2Stats& st) {
    return st.timed_path.accepted == 1 && st.untimed_path.accepted == 2;
  }));
}

TEST_F(ParticipantTest, RefusedPathsAreAnsweredAndCounted) {
  start();
  const dds_entity_t timed = peer.writer("rt/tclf/timed_path", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t results =
      peer.reader("rt/tclf/request_results", &tclf_msgs_msg_dds__TrajectoryRequestResult__desc,
                  {true, true, 10});
  ASSERT_TRUE(Peer::matched(timed, true) && Peer::matched(results, false));
  PathSample nan(2, "map", 2000);
  nan.poses[1].pose.position.y = std::nan("");
  PathSample odom(2, "odom", 3000);
  PathSample long_path(kMaxPathPoses + 88, "map", 4000);
  for (PathSample* p : {&nan, &odom, &long_path}) ASSERT_EQ(dds_write(timed, &p->msg), 0);
  struct Expected {
    std::int32_t sec;
    std::uint8_t code;
    const char* reason;
    const char* text;
  };
  const Expected expected[] = {{2000, 4, "non_finite", "pose 1 has a NaN"},
                               {3000, 80, "unknown_frame", "frame_id \"odom\""},
                               {4000, 3, "too_many_points", "the path has 600 poses"}};
  std::size_t seen = 0;
  ASSERT_TRUE(Peer::take_until<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
      results, [&](const tclf_msgs_msg_dds__TrajectoryRequestResult_& r) {
        const Expected& e = expected[seen];
        EXPECT_EQ(r.request_stamp.sec, e.sec);
        EXPECT_EQ(r.request_stamp.nanosec, 123u);
        EXPECT_FALSE(r.accepted);
        EXPECT_EQ(r.request_kind, 1);
        EXPECT_EQ(r.reason_code, e.code);
        EXPECT_STREQ(r.reason, e.reason);
        EXPECT_NE(std::string(r.message).find(e.text), std::string::npos) << r.message;
        EXPECT_STREQ(r.header.frame_id, "map");
        return ++seen == 3;
      }));
  EXPECT_EQ(sink.paths(), 0u);
  EXPECT_TRUE(wait_stats([](const Ros2Stats& st) {
    const InputStats& t = st.timed_path;
    return t.received == 3 && t.non_finite == 1 && t.unknown_frame == 1 && t.too_many_points == 1 &&
           t.accepted == 0 && st.results.published == 3;
  }));
}

// Accepts every path at once, through the outbox (as the firmware's front end answers).
class AcceptingSink : public ReferenceSink {
 public:
  explicit AcceptingSink(Outbox& outbox) : outbox_(&outbox) {}
  void on_path(const PathRequest& p) override {
    RequestResult r;
    r.request_stamp = p.stamp;
    r.request_seq = p.request_seq;
    r.trajectory_id = p.request_seq;
    r.kind = p.kind;
    r.accepted = true;
    copy_text(r.reason, "ok");
    ASSERT_TRUE(outbox_->post_result(r));
  }
  void on_correction(const PoseCorrection&) override {}

 private:
  Outbox* outbox_;
};

// Every answer, the transport's refusals too, goes out through the outbox, in the order of the
// requests: three paths already waiting when the thread starts are taken in one pass.
TEST_F(ParticipantTest, ResultsGoOutInTheOrderOfTheRequests) {
  AcceptingSink accepting(outbox);
  auto made = Ros2Participant::create(config, accepting, outbox);
  ASSERT_TRUE(made.has_value()) << made.error().message();
  const dds_entity_t timed = peer.writer("rt/tclf/timed_path", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t results =
      peer.reader("rt/tclf/request_results", &tclf_msgs_msg_dds__TrajectoryRequestResult__desc,
                  {true, true, 10});
  ASSERT_TRUE(Peer::matched(timed, true) && Peer::matched(results, false));
  PathSample good(2, "map", 1000);
  PathSample bad(2, "odom", 2000);
  PathSample good_again(2, "map", 3000);
  for (PathSample* p : {&good, &bad, &good_again}) ASSERT_EQ(dds_write(timed, &p->msg), 0);
  ASSERT_EQ(dds_wait_for_acks(timed, DDS_SECS(10)), 0);  // all three in the reader's history
  ASSERT_TRUE((*made)->start().has_value());
  std::vector<std::int32_t> order;
  EXPECT_TRUE(Peer::take_until<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
      results, [&](const tclf_msgs_msg_dds__TrajectoryRequestResult_& r) {
        order.push_back(r.request_stamp.sec);
        return order.size() == 3;
      }));
  (*made)->stop();
  EXPECT_EQ(order, (std::vector<std::int32_t>{1000, 2000, 3000}));
}

TEST_F(ParticipantTest, TheMapToOdomCorrectionFromAThousandTransforms) {
  start();
  const dds_entity_t tf =
      peer.writer("rt/tf", &tf2_msgs_msg_dds__TFMessage__desc, {true, false, 100});
  ASSERT_TRUE(Peer::matched(tf, true));
  std::vector<geometry_msgs_msg_dds__TransformStamped_> t(1000);
  for (auto& x : t) {
    x.header = {{500, 0}, s("odom")};
    x.child_frame_id = s("wheel");
    x.transform.rotation.w = 1.0;
  }
  t[700].header.frame_id = s("map");
  t[700].child_frame_id = s("odom");
  t[700].transform.translation = {3.0, -1.0, 0.0};
  t[700].transform.rotation = {0.0, 0.0, std::sin(0.25), std::cos(0.25)};
  tf2_msgs_msg_dds__TFMessage_ msg{{1000, 1000, t.data(), false}};
  ASSERT_EQ(dds_write(tf, &msg), 0);
  ASSERT_TRUE(wait_until([&] { return sink.corrections().size() == 1; }));
  const PoseCorrection c = sink.corrections()[0];
  EXPECT_EQ(c.kind, CorrectionKind::map_to_odom);
  EXPECT_EQ(c.stamp, (RosTime{500, 0}));
  EXPECT_EQ(c.x_m, 3.0);
  EXPECT_NEAR(c.heading_rad, 0.5, 1e-12);
  // The same stamp again is stale; a message without map → odom is not ours.
  ASSERT_EQ(dds_write(tf, &msg), 0);
  t[700].header.frame_id = s("odom");
  ASSERT_EQ(dds_write(tf, &msg), 0);
  EXPECT_TRUE(wait_stats([](const Ros2Stats& st) {
    return st.correction.received == 3 && st.correction.stale == 1 && st.correction.not_ours == 1 &&
           st.correction.accepted == 1;
  }));
  EXPECT_EQ(sink.corrections().size(), 1u);
}

TEST_F(ParticipantTest, TheCorrectionFromALatchedAmclPose) {
  config.correction_source = tclf::firmware::Ros2CorrectionSource::pose;
  // Published before the participant exists: transient local, as nav2_amcl's amcl_pose.
  const dds_entity_t pose = peer.writer(
      "rt/amcl_pose", &geometry_msgs_msg_dds__PoseWithCovarianceStamped__desc, {true, true, 1});
  geometry_msgs_msg_dds__PoseWithCovarianceStamped_ msg{};
  msg.header = {{42, 7}, s("map")};
  msg.pose.pose.position = {1.5, 2.5, 0.0};
  msg.pose.pose.orientation = {0.0, 0.0, 0.0, 1.0};
  msg.pose.covariance[0] = 0.1;
  msg.pose.covariance[35] = 0.2;
  ASSERT_EQ(dds_write(pose, &msg), 0);
  start();
  ASSERT_TRUE(wait_until([&] { return sink.corrections().size() == 1; }));
  const PoseCorrection c = sink.corrections()[0];
  EXPECT_EQ(c.kind, CorrectionKind::base_in_map);
  EXPECT_EQ(c.stamp, (RosTime{42, 7}));
  EXPECT_EQ(c.x_m, 1.5);
  EXPECT_EQ(c.covariance[0], 0.1);
  EXPECT_EQ(c.covariance[8], 0.2);
  EXPECT_STREQ(participant->dds_topic(Endpoint::tf_in), "");
}

TEST_F(ParticipantTest, OdometryTfDiagnosticsAndResultsReachAPeer) {
  start();
  const dds_entity_t odom = peer.reader("rt/odom", &nav_msgs_msg_dds__Odometry__desc);
  const dds_entity_t tf =
      peer.reader("rt/tf", &tf2_msgs_msg_dds__TFMessage__desc, {true, false, 100});
  const dds_entity_t diag =
      peer.reader("rt/diagnostics", &diagnostic_msgs_msg_dds__DiagnosticArray__desc);
  const dds_entity_t results =
      peer.reader("rt/tclf/request_results", &tclf_msgs_msg_dds__TrajectoryRequestResult__desc);
  for (const dds_entity_t r : {odom, tf, diag, results}) ASSERT_TRUE(Peer::matched(r, false));
  OdometrySample o;
  o.stamp = {77, 0};
  o.x_m = 1.0;
  o.heading_rad = 0.5;
  o.v_mps = 0.4;
  outbox.post_odometry(o);
  EXPECT_TRUE(Peer::take_until<nav_msgs_msg_dds__Odometry_>(odom, [](const auto& m) {
    return m.header.stamp.sec == 77 && std::string(m.header.frame_id) == "odom" &&
           std::string(m.child_frame_id) == "base_link" && m.pose.pose.position.x == 1.0 &&
           std::abs(m.pose.pose.orientation.z - std::sin(0.25)) < 1e-12 &&
           m.twist.twist.linear.x == 0.4;
  }));
  EXPECT_TRUE(Peer::take_until<tf2_msgs_msg_dds__TFMessage_>(tf, [](const auto& m) {
    return m.transforms._length == 1 && m.transforms._buffer[0].header.stamp.sec == 77 &&
           std::string(m.transforms._buffer[0].child_frame_id) == "base_link";
  }));
  ControllerDiagnostics d;
  d.stamp = {88, 5};  // the loop's: published with it, not re-stamped on a schedule of its own
  copy_text(d.state, "TRACKING");
  d.fault_count = 1;
  copy_text(d.faults[0], "odometry_timeout");
  d.state_level = DiagLevel::warn;
  outbox.post_diagnostics(d);
  EXPECT_TRUE(Peer::take_until<diagnostic_msgs_msg_dds__DiagnosticArray_>(diag, [](const auto& m) {
    if (m.status._length < 6) return false;
    const auto& state = m.status._buffer[0];
    const auto& faults = m.status._buffer[1];
    return m.header.stamp.sec == 88 && m.header.stamp.nanosec == 5 &&
           std::string(state.name) == "tclf: controller" && state.level == 1 &&
           std::string(state.message) == "TRACKING" && faults.level == 2 &&
           faults.values._length == 1 &&
           std::string(faults.values._buffer[0].key) == "odometry_timeout" &&
           std::string(m.status._buffer[5].name) == "tclf: ros2 transport";
  }));
  RequestResult r;
  r.request_seq = 9;
  r.trajectory_id = 3;
  r.accepted = true;
  copy_text(r.reason, "ok");
  ASSERT_TRUE(outbox.post_result(r));
  EXPECT_TRUE(Peer::take_until<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
      results,
      [](const auto& m) { return m.request_seq == 9 && m.trajectory_id == 3 && m.accepted; }));
}

TEST_F(ParticipantTest, DiagnosticsAreStaleWithoutReportsFromTheLoop) {
  start();
  const dds_entity_t diag =
      peer.reader("rt/diagnostics", &diagnostic_msgs_msg_dds__DiagnosticArray__desc);
  ASSERT_TRUE(Peer::matched(diag, false));
  EXPECT_TRUE(Peer::take_until<diagnostic_msgs_msg_dds__DiagnosticArray_>(diag, [](const auto& m) {
    return m.status._length == 6 && m.status._buffer[0].level == 3 &&
           std::string(m.status._buffer[0].message) == "no report from the control loop";
  }));
}

// A burst above ros2.max_requests_per_s: the first few are taken, the rest dropped unread.
TEST_F(ParticipantTest, ABurstOfPathsIsRateLimited) {
  config.max_requests_per_s = 5;
  start();
  const dds_entity_t timed =
      peer.writer("rt/tclf/timed_path", &nav_msgs_msg_dds__Path__desc, {true, false, 100});
  ASSERT_TRUE(Peer::matched(timed, true));
  PathSample p(2);
  const auto begin = std::chrono::steady_clock::now();
  for (int i = 0; i < 40; ++i) ASSERT_EQ(dds_write(timed, &p.msg), 0);
  // The reader keeps the last 10 (rclcpp's default depth): at least that many arrive.
  ASSERT_TRUE(wait_stats([](const Ros2Stats& st) { return st.timed_path.received >= 10; }));
  std::uint64_t received = 0;
  ASSERT_TRUE(wait_until([&] {  // until nothing more arrives for 200 ms
    const std::uint64_t before = participant->stats().timed_path.received;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
    received = participant->stats().timed_path.received;
    return received == before;
  }));
  const double elapsed_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - begin).count();
  const Ros2Stats st = participant->stats();
  EXPECT_EQ(st.timed_path.accepted + st.timed_path.rate_limited, received);
  EXPECT_GT(st.timed_path.rate_limited, 0u);
  // The bucket holds 5 and refills at 5 per second, however long the burst took to arrive.
  EXPECT_LE(static_cast<double>(st.timed_path.accepted), 5.0 + 5.0 * elapsed_s + 1.0);
  EXPECT_GE(st.timed_path.accepted, 5u);
  EXPECT_EQ(sink.paths(), st.timed_path.accepted);
}

}  // namespace
