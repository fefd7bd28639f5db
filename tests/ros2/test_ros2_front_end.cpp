// The ROS 2 front end on a running loop (the harness's lock-step loop, no DDS): paths handed to
// ReferenceFrontEnd reach the loop through ReferenceService and each gets its result in the
// Outbox, with the firmware's reason when refused; a path does not enable an IDLE chair; a tf
// map -> odom correction reaches the loop's corrector as exactly that map -> odom; LoopFeed
// posts odometry and diagnostics at their periods. All of it under the allocation counter; and
// the loop's thread allocates nothing while a real participant (ControllerNode) exchanges paths,
// results and odometry with a DDS peer on loopback.
#include <gtest/gtest.h>

#include <atomic>
#include <cmath>
#include <memory>
#include <thread>
#include <vector>

#include "../firmware/loop_harness.hpp"
#include "alloc_counter.hpp"
#include "dds_peer.hpp"
#include "nav_msgs/msg/Odometry.h"
#include "nav_msgs/msg/Path.h"
#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/firmware/localization/correction_channel.hpp"
#include "tclf/firmware/reference/reference_service.hpp"
#include "tclf/ros2/controller_node.hpp"
#include "tclf/ros2/loop_feed.hpp"
#include "tclf/ros2/reference_front_end.hpp"
#include "tclf_msgs/msg/TrajectoryRequestResult.h"

namespace {

using namespace tclf::ros2;
using namespace tclf::ros2::test;
namespace fw = tclf::firmware;

// An untimed path of n points 1 m apart from (x, y) along heading h (about 20 KB: heap).
std::unique_ptr<PathRequest> straight(std::uint32_t seq, double x, double y, double h, int n) {
  auto path = std::make_unique<PathRequest>();
  path->kind = RequestKind::untimed;
  path->request_seq = seq;
  path->stamp = {100, seq};
  path->cruise_mps = 0.5;
  path->count = static_cast<std::size_t>(n);
  for (int i = 0; i < n; ++i) {
    path->poses[static_cast<std::size_t>(i)] = {0.0, x + i * std::cos(h), y + i * std::sin(h), 0.0,
                                                false};
  }
  return path;
}

// What a front end needs around a harness loop.
struct Rig {
  explicit Rig(const fw::FirmwareConfig& config,
               RosClock::RealtimeSource realtime = &realtime_now_ns)
      : config_(config),
        h(config),
        service(fw::ReferenceService::create(config, h.loop().reference_channel())),
        corrections(fw::LocalizationParams{}, *h.loop().correction_channel()),
        front(*service, &corrections, outbox, odometry, RosClock(h.clock(), realtime),
              config.localization.max_age_ms * 1'000'000),
        feed(config_, h.loop(), outbox, odometry, RosClock(h.clock(), realtime), nullptr) {}

  fw::CycleReport tick() {
    const fw::CycleReport r = h.tick();
    fw::CycleTiming timing;
    timing.deadline_ns = r.now_ns;
    timing.woke_ns = r.now_ns + 20'000;
    timing.end_ns = timing.woke_ns + r.compute_ns;
    feed.on_cycle(timing);
    return r;
  }

  fw::FirmwareConfig config_;
  fw::testing::LoopHarness h;
  std::expected<fw::ReferenceService, tclf::Error> service;
  fw::CorrectionService corrections;
  Outbox outbox;
  LatestValue<LoopOdometry> odometry;
  ReferenceFrontEnd front;
  LoopFeed feed;
};

fw::FirmwareConfig front_end_config() {
  fw::FirmwareConfig config = fw::testing::runtime_config();
  config.localization.mode = fw::LocalizationMode::report;
  config.localization.blend_ms = 0;  // applied at once: the map -> odom is checked exactly
  config.ros2.odom_period_ms = 20;
  config.ros2.diagnostics_period_ms = 1000;
  return config;
}

TEST(Ros2FrontEnd, PathsCorrectionsAndTheFeedAllocateNothing) {
  auto rig = std::make_unique<Rig>(front_end_config());
  ASSERT_TRUE(rig->service.has_value());
  ASSERT_TRUE(rig->h.start_tracking());
  for (int i = 0; i < 100; ++i) rig->tick();
  const fw::CycleReport start = rig->h.loop().last_report();
  const double x = start.pose[0], y = start.pose[1], th = start.pose[2];
  // Built before the counter: decoding is the participant's.
  const auto near = straight(7, x, y, th, 6);
  const auto far = straight(9, x + 20.0, y, th, 6);  // replace_too_far
  PoseCorrection tf;
  tf.kind = CorrectionKind::map_to_odom;
  tf.stamp = ros_now();
  tf.x_m = 0.01;
  tf.y_m = -0.01;
  tf.heading_rad = 0.005;

  RequestResult accepted, refused;
  bool got_accepted = false, got_refused = false;
  int odometry_posts = 0, diagnostics_posts = 0;
  bool tracking_reported = false;
  double max_v_mps = 0.0;
  OdometrySample odom;
  ControllerDiagnostics diag;
  fw::CycleReport r;
  {
    tclf::test::AllocationCounter counter;
    rig->front.on_path(*near);
    got_accepted = rig->outbox.take_result(accepted);
    for (int i = 0; i < 2000; ++i) {
      r = rig->tick();
      if (i == 500) rig->front.on_correction(tf);
      if (i == 1000) rig->front.on_path(*far);
      if (rig->outbox.take_odometry(odom)) {
        ++odometry_posts;
        max_v_mps = std::max(max_v_mps, odom.v_mps);
      }
      if (rig->outbox.take_diagnostics(diag)) {
        ++diagnostics_posts;
        tracking_reported = tracking_reported || std::string_view(diag.state.data()) == "TRACKING";
      }
    }
    got_refused = rig->outbox.take_result(refused);
    EXPECT_EQ(counter.count(), 0u) << "the front end or the loop feed allocated on the heap";
  }
  ASSERT_TRUE(got_accepted);
  EXPECT_TRUE(accepted.accepted);
  EXPECT_EQ(accepted.request_seq, 7u);
  EXPECT_EQ(accepted.trajectory_id, 7u);
  EXPECT_EQ(accepted.kind, RequestKind::untimed);
  EXPECT_EQ(accepted.request_stamp, (RosTime{100, 7}));
  ASSERT_TRUE(got_refused);
  EXPECT_FALSE(refused.accepted);
  EXPECT_EQ(refused.reason_code, static_cast<std::uint8_t>(tclf::ReferenceReason::replace_too_far));
  EXPECT_STREQ(refused.reason.data(), "replace_too_far");
  EXPECT_NE(refused.message[0], '\0');
  // The loop runs the accepted one (the refused one changed nothing).
  EXPECT_TRUE(r.reference.runtime_active);
  EXPECT_EQ(r.reference.active_id, 7u);
  EXPECT_EQ(r.reference.last_refusal, tclf::ReferenceReason::replace_too_far);
  // The tf correction arrived as that map -> odom.
  EXPECT_EQ(r.localization.counters.accepted, 1u);
  EXPECT_NEAR(r.localization.map_to_odom.x_m, 0.01, 1e-9);
  EXPECT_NEAR(r.localization.map_to_odom.y_m, -0.01, 1e-9);
  EXPECT_NEAR(r.localization.map_to_odom.theta_rad, 0.005, 1e-9);
  // 2000 cycles of 10 ms: odometry every 20 ms, diagnostics every second.
  EXPECT_NEAR(odometry_posts, 1000, 2);
  EXPECT_NEAR(diagnostics_posts, 20, 1);
  // The last report: the 5 m path is done by then (IDLE), no fault.
  EXPECT_TRUE(tracking_reported);
  EXPECT_STREQ(diag.state.data(), tclf::firmware::to_string(r.state));
  EXPECT_EQ(diag.fault_count, 0u);
  EXPECT_STREQ(diag.certificate.data(), "certified");
  EXPECT_LE(diag.loop.cycles, rig->h.loop().stats().cycles);
  EXPECT_GT(diag.loop.cycles + 100, rig->h.loop().stats().cycles);
  // Odometry is the odom frame's: the wheel odometry, not the corrected map pose.
  EXPECT_NEAR(odom.x_m, rig->h.loop().odometry().pose().x_m, 0.05);
  EXPECT_GT(max_v_mps, 0.3);
  // The covariance diagonals of [ros2] odom_pose_variance and odom_twist_variance; what planar
  // odometry does not measure (z, roll, pitch) as unknown.
  const auto& pose = rig->config_.ros2.odom_pose_variance;
  const auto& twist = rig->config_.ros2.odom_twist_variance;
  EXPECT_EQ(odom.pose_variance, (std::array<double, 6>{pose[0], pose[1], 1e6, 1e6, 1e6, pose[2]}));
  EXPECT_EQ(odom.twist_variance,
            (std::array<double, 6>{twist[0], twist[1], 1e6, 1e6, 1e6, twist[2]}));
  EXPECT_GT(pose[0], 0.0);
}

TEST(Ros2FrontEnd, APathDoesNotEnableTheChair) {
  auto rig = std::make_unique<Rig>(front_end_config());
  ASSERT_TRUE(rig->service.has_value());
  for (int i = 0; i < 50; ++i) rig->tick();
  const fw::CycleReport start = rig->h.loop().last_report();
  ASSERT_EQ(start.state, fw::ControllerState::idle);
  const auto path = straight(3, start.pose[0], start.pose[1], start.pose[2], 6);
  rig->front.on_path(*path);
  RequestResult result;
  ASSERT_TRUE(rig->outbox.take_result(result));
  EXPECT_TRUE(result.accepted) << result.message.data();
  fw::CycleReport r;
  for (int i = 0; i < 300; ++i) r = rig->tick();
  // Enable stays a SupervisorCommand on CAN: the chair waits in IDLE with zero commands.
  EXPECT_EQ(r.state, fw::ControllerState::idle);
  EXPECT_EQ(r.command[0], 0.0);
  EXPECT_EQ(r.command[1], 0.0);
  EXPECT_EQ(rig->h.drive().max_v_mps, 0.0);
}

// A planner streams legs: the second comes in on an append topic while the first runs and starts
// where the first ends (5 m from the chair: a replace would be replace_too_far); an empty path
// then cancels: the chair slows along the path to a stop (STOPPING, IDLE, zero commands).
TEST(Ros2FrontEnd, AnAppendContinuesTheLegAndAnEmptyPathCancels) {
  auto rig = std::make_unique<Rig>(front_end_config());
  ASSERT_TRUE(rig->service.has_value());
  ASSERT_TRUE(rig->h.start_tracking());
  for (int i = 0; i < 100; ++i) rig->tick();
  const fw::CycleReport start = rig->h.loop().last_report();
  const double x = start.pose[0], y = start.pose[1], th = start.pose[2];
  const auto leg1 = straight(11, x, y, th, 6);
  auto leg2 = straight(12, x + 5.0 * std::cos(th), y + 5.0 * std::sin(th), th, 6);
  leg2->mode = PathMode::append;
  auto cancel = straight(13, 0.0, 0.0, 0.0, 0);
  cancel->mode = PathMode::append;
  RequestResult first, second, cancelled;
  rig->front.on_path(*leg1);
  ASSERT_TRUE(rig->outbox.take_result(first));
  ASSERT_TRUE(first.accepted) << first.message.data();
  for (int i = 0; i < 200; ++i) rig->tick();
  rig->front.on_path(*leg2);
  ASSERT_TRUE(rig->outbox.take_result(second));
  EXPECT_TRUE(second.accepted) << second.reason.data() << ": " << second.message.data();
  EXPECT_EQ(second.trajectory_id, 12u);
  fw::CycleReport r;
  bool ran_leg2 = false;
  for (int i = 0; i < 1200 && !ran_leg2; ++i) {
    r = rig->tick();
    ran_leg2 = r.reference.active_id == 12u && r.state == fw::ControllerState::tracking;
  }
  ASSERT_TRUE(ran_leg2) << "the appended leg did not follow the first";
  rig->front.on_path(*cancel);
  ASSERT_TRUE(rig->outbox.take_result(cancelled));
  EXPECT_TRUE(cancelled.accepted) << cancelled.reason.data() << ": " << cancelled.message.data();
  EXPECT_EQ(cancelled.trajectory_id, 0u);  // the slowed reference keeps its id, 12
  bool stopping = false;
  for (int i = 0; i < 1500 && r.state != fw::ControllerState::idle; ++i) {
    r = rig->tick();
    stopping = stopping || r.state == fw::ControllerState::stopping;
  }
  EXPECT_TRUE(stopping);
  EXPECT_EQ(r.state, fw::ControllerState::idle);
  EXPECT_EQ(r.command[0], 0.0);
  EXPECT_EQ(r.command[1], 0.0);
  const fw::Pose2d at = rig->h.loop().odometry().pose();
  EXPECT_LT(std::hypot(at.x_m - x, at.y_m - y), 9.0) << "it did not stop before leg 2's end";
}

TEST(Ros2FrontEnd, FaultsAreReportedByTheirTableNames) {
  auto rig = std::make_unique<Rig>(front_end_config());
  ASSERT_TRUE(rig->h.start_tracking());
  rig->h.supervisor(tclf::protocol::SupervisorAction::estop);
  ControllerDiagnostics diag;
  bool got = false;
  for (int i = 0; i < 250; ++i) {
    rig->tick();
    got = rig->outbox.take_diagnostics(diag) || got;
  }
  ASSERT_TRUE(got);
  EXPECT_STREQ(diag.state.data(), "FAULT");
  EXPECT_EQ(diag.state_level, DiagLevel::error);
  ASSERT_GE(diag.fault_count, 1u);
  bool estop = false;
  for (std::size_t i = 0; i < diag.fault_count; ++i) {
    estop = estop || std::string_view(diag.faults[i].data()) == "estop";
  }
  EXPECT_TRUE(estop);
}

// ROS time of the next test, moved by the test: a chair without an RTC boots near 1970 and
// NTP steps its CLOCK_REALTIME once the network is up.
std::atomic<std::int64_t> front_end_ros_now_ns{0};
std::int64_t front_end_realtime() { return front_end_ros_now_ns.load(); }

TEST(Ros2FrontEnd, AnNtpStepAfterStartUpMovesNoStampAndNoCorrection) {
  constexpr std::int64_t kMs = 1'000'000;
  front_end_ros_now_ns = 12'000 * kMs;
  auto rig = std::make_unique<Rig>(front_end_config(), &front_end_realtime);
  ASSERT_TRUE(rig->service.has_value());
  const std::int64_t period_ns = rig->h.loop().period_ns();
  const auto tick = [&] {
    const fw::CycleReport r = rig->tick();
    front_end_ros_now_ns += period_ns;
    return r;
  };
  for (int i = 0; i < 50; ++i) tick();
  front_end_ros_now_ns += 1'798'000'000'000 * kMs;  // the step: 1970 + 12 s to 2026
  OdometrySample odom;
  ControllerDiagnostics diag;
  bool got_odom = false, got_diag = false;
  for (int i = 0; i < 120; ++i) {
    tick();
    if (rig->outbox.take_odometry(odom)) got_odom = true;
    if (rig->outbox.take_diagnostics(diag)) got_diag = true;
  }
  // Stamped in the stepped ROS time (within the period the rig's feed lags its clock).
  ASSERT_TRUE(got_odom && got_diag);
  const std::int64_t now_ns = front_end_ros_now_ns.load();
  EXPECT_LE(std::abs(to_ns(odom.stamp) - now_ns), 3 * period_ns);
  EXPECT_LE(std::abs(to_ns(diag.stamp) - now_ns), 3'000 * kMs);  // posted once a second
  // An amcl_pose of 50 ms ago, where the idle chair is: on the loop clock 50 ms back, so the
  // loop's corrector takes it (a start-up offset would put it 57 years in the future).
  const tclf::firmware::Pose2d at = rig->h.loop().odometry().pose();
  PoseCorrection amcl;
  amcl.kind = CorrectionKind::base_in_map;
  amcl.stamp = from_ns(front_end_ros_now_ns.load() - 50 * kMs);
  amcl.x_m = at.x_m;
  amcl.y_m = at.y_m;
  amcl.heading_rad = at.theta_rad;
  amcl.covariance = {0.01, 0, 0, 0, 0.01, 0, 0, 0, 0.001};
  {
    tclf::test::AllocationCounter counter;
    rig->front.on_correction(amcl);
    EXPECT_EQ(counter.count(), 0u);
  }
  fw::CycleReport r;
  for (int i = 0; i < 5; ++i) r = tick();
  EXPECT_EQ(rig->front.stats().corrections_submitted, 1u);
  EXPECT_EQ(r.localization.counters.accepted, 1u);
  EXPECT_EQ(r.localization.counters.refused_total(), 0u)
      << tclf::firmware::to_string(r.localization.counters.last_refusal);
}

// A nav_msgs/msg/Path in "map" of n poses 1 m apart from (x, y) along heading h.
struct PathMessage {
  PathMessage(double x, double y, double h, int n) : poses(static_cast<std::size_t>(n)) {
    for (std::size_t i = 0; i < poses.size(); ++i) {
      const double d = static_cast<double>(i);
      poses[i].header = {{1000, 0}, s("map")};
      poses[i].pose.position = {x + d * std::cos(h), y + d * std::sin(h), 0.0};
      poses[i].pose.orientation = {0.0, 0.0, std::sin(h / 2), std::cos(h / 2)};
    }
    const auto count = static_cast<std::uint32_t>(poses.size());
    msg.header = {{1000, 1}, s("map")};
    msg.poses = {count, count, poses.data(), false};
  }
  std::vector<geometry_msgs_msg_dds__PoseStamped_> poses;
  nav_msgs_msg_dds__Path_ msg{};
};

TEST(Ros2FrontEnd, TheLoopThreadAllocatesNothingWhileDdsRuns) {
  require_loopback_config();
  fw::FirmwareConfig config = front_end_config();
  config.ros2.mode = fw::Ros2Mode::on;
  config.ros2.domain_id = test_domain();
  fw::testing::LoopHarness h(config);
  auto node = ControllerNode::create(config, h.loop(), h.clock());
  ASSERT_TRUE(node.has_value()) << node.error().message();
  Peer peer{test_domain()};
  ASSERT_TRUE(peer.ok());
  const dds_entity_t plan = peer.writer("rt/tclf/path", &nav_msgs_msg_dds__Path__desc);
  const dds_entity_t odom = peer.reader("rt/odom", &nav_msgs_msg_dds__Odometry__desc);
  const dds_entity_t results =
      peer.reader("rt/tclf/request_results", &tclf_msgs_msg_dds__TrajectoryRequestResult__desc,
                  {true, true, 10});
  ASSERT_TRUE((*node)->start().has_value());
  fw::CycleObserver* feed = (*node)->observer(nullptr);
  ASSERT_TRUE(Peer::matched(plan, true));
  // From IDLE (a replace needs no start condition there), so the path's answer does not depend
  // on how far the chair moved while DDS delivered it; enabled once it is answered.
  const fw::CycleReport start = h.loop().last_report();
  PathMessage path(start.pose[0], start.pose[1], start.pose[2], 6);
  // The peer writes from a thread of its own: only the loop's thread is counted.
  std::atomic<bool> send{false};
  std::thread sender([&] {
    while (!send.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
    EXPECT_EQ(dds_write(plan, &path.msg), 0);
  });
  fw::CycleReport r;
  std::uint64_t allocations = 0;
  {
    tclf::test::ThreadAllocationCounter counter;
    int answered_at = -1;
    for (int i = 0; i < 1500 && (answered_at < 0 || i < answered_at + 300); ++i) {
      r = h.tick();
      fw::CycleTiming timing;
      timing.deadline_ns = r.now_ns;
      timing.woke_ns = r.now_ns;
      timing.end_ns = r.now_ns + r.compute_ns;
      feed->on_cycle(timing);
      if (i == 20) send.store(true);
      if (answered_at < 0 && r.reference.last_sequence != 0) {
        answered_at = i;
        h.supervisor(tclf::protocol::SupervisorAction::enable);
      }
      // Real time for the participant's thread to take the path and the outbox.
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    allocations = counter.count();
  }
  sender.join();
  (*node)->stop();
  EXPECT_EQ(allocations, 0u) << "the loop's thread allocated with the ROS 2 node running";
  EXPECT_TRUE(r.reference.runtime_active) << "the path never reached the loop";
  EXPECT_EQ(r.reference.active_id, 1u);  // the participant's first request
  EXPECT_TRUE(Peer::take_until<tclf_msgs_msg_dds__TrajectoryRequestResult_>(
      results, [](const auto& m) { return m.accepted; }));
  EXPECT_TRUE(Peer::take_until<nav_msgs_msg_dds__Odometry_>(
      odom, [](const auto& m) { return std::string_view(m.header.frame_id) == "odom"; }));
  EXPECT_EQ(r.state, fw::ControllerState::tracking);
}

}  // namespace
