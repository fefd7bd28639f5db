#include "tclf/ros2/reference_front_end.hpp"

#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/core/trajectories/runtime_trajectory.hpp"

namespace tclf::ros2 {

static_assert(kMaxPathPoses == kMaxReferencePoints,
              "a path the transport takes must fit a run-time reference");

namespace {

// The firmware's request from a decoded path. Empty: a cancel (the running reference slows to
// a stop along its path). Timed: t from the pose stamps (PathPose::t_s, from 0), headings where
// the pose has one; untimed: the points at the cruise speed.
void fill_request(const PathRequest& path, firmware::ReferenceRequest& out) {
  out.sequence = path.request_seq;
  out.trajectory_id = path.request_seq;
  out.count = path.count;
  if (path.count == 0) {
    out.kind = firmware::RequestKind::cancel;
    out.mode = firmware::StartMode::cancel;
    return;
  }
  out.mode =
      path.mode == PathMode::append ? firmware::StartMode::append : firmware::StartMode::replace;
  if (path.kind == RequestKind::timed) {
    out.kind = firmware::RequestKind::timed;
    for (std::size_t i = 0; i < path.count; ++i) {
      const PathPose& p = path.poses[i];
      out.points_timed[i] = {p.t_s, p.x_m, p.y_m, p.heading_rad, p.has_heading};
    }
    return;
  }
  out.kind = firmware::RequestKind::path;
  out.cruise_mps = path.cruise_mps;
  out.end_mps = 0.0;  // v_min of E at the last point
  for (std::size_t i = 0; i < path.count; ++i) {
    out.points_path[i] = {path.poses[i].x_m, path.poses[i].y_m};
  }
}

}  // namespace

ReferenceFrontEnd::ReferenceFrontEnd(firmware::ReferenceService& service,
                                     firmware::CorrectionService* corrections, Outbox& outbox,
                                     LatestValue<LoopOdometry>& odometry, RosClock clock,
                                     std::int64_t max_correction_age_ns)
    : service_(&service),
      corrections_(corrections),
      outbox_(&outbox),
      odometry_(&odometry),
      clock_(clock),
      max_correction_age_ns_(max_correction_age_ns) {}

void ReferenceFrontEnd::on_path(const PathRequest& path) {
  fill_request(path, request_);
  const firmware::ReferenceAnswer answer = service_->submit(request_);
  RequestResult result;
  result.request_stamp = path.stamp;
  result.request_seq = path.request_seq;
  result.kind = path.kind;
  result.accepted = answer.has_value();
  if (answer) {
    // A cancel slows the running reference, which keeps its id (ReferenceStatus): none here.
    const bool cancel = request_.mode == firmware::StartMode::cancel;
    result.trajectory_id = cancel ? 0 : request_.trajectory_id;
    copy_text(result.reason, "ok");
    if (cancel) copy_text(result.message, "cancel: the chair slows to a stop along its path");
    count(paths_accepted_);
  } else {
    result.reason_code = static_cast<std::uint8_t>(answer.error().reason);
    copy_text(result.reason, tclf::to_string(answer.error().reason));
    copy_text(result.message, answer.error().message());
    count(paths_refused_);
  }
  (void)outbox_->post_result(result);  // a full queue is counted by the outbox
}

void ReferenceFrontEnd::on_correction(const PoseCorrection& correction) {
  if (corrections_ == nullptr) {
    count(corrections_localization_off_);
    return;
  }
  const std::int64_t stamp_ns = to_ns(correction.stamp);
  if (clock_.ros_now_ns() - stamp_ns > max_correction_age_ns_) {
    count(corrections_too_old_);
    return;
  }
  firmware::PoseCorrection out;
  out.sequence = ++correction_sequence_;
  const firmware::Pose2d given{correction.x_m, correction.y_m, correction.heading_rad};
  if (correction.kind == CorrectionKind::map_to_odom) {
    (void)odometry_->take(last_odometry_);  // keeps the last one when nothing newer came
    if (!last_odometry_.valid) {
      count(corrections_no_odom_);
      return;
    }
    out.stamp_ns = last_odometry_.stamp_ns;
    out.map_pose = firmware::compose(given, last_odometry_.odom);
  } else {
    out.stamp_ns = clock_.to_loop_ns(correction.stamp);
    out.map_pose = given;
    // The (x, y, yaw) block, row-major 3 x 3, as the upper triangle xx, xy, xθ, yy, yθ, θθ.
    const std::array<double, 9>& c = correction.covariance;
    out.covariance = {c[0], c[1], c[2], c[4], c[5], c[8]};
  }
  const firmware::CorrectionRefusal refusal = corrections_->submit(out);
  count(refusal == firmware::CorrectionRefusal::none ? corrections_submitted_
                                                     : corrections_refused_);
}

FrontEndStats ReferenceFrontEnd::stats() const {
  const auto get = [](const std::atomic<std::uint64_t>& c) {
    return c.load(std::memory_order_relaxed);
  };
  return {get(paths_accepted_),
          get(paths_refused_),
          get(corrections_submitted_),
          get(corrections_refused_),
          get(corrections_no_odom_),
          get(corrections_too_old_),
          get(corrections_localization_off_)};
}

}  // namespace tclf::ros2
