#include "tclf/firmware/odometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <numbers>

namespace tclf::firmware {

DiffDriveOdometry::DiffDriveOdometry(const OdometryParams& params)
    : params_(params),
      rad_per_tick_(2.0 * std::numbers::pi / static_cast<double>(params.ticks_per_rev)) {}

void DiffDriveOdometry::reset(const Pose2d& pose) {
  pose_ = pose;
  have_ticks_ = false;
  linear_mps_ = 0.0;
  angular_radps_ = 0.0;
  left_radps_ = 0.0;
  right_radps_ = 0.0;
}

Pose2d DiffDriveOdometry::integrate(const Pose2d& pose, double ds_m, double dtheta_rad) {
  Pose2d next = pose;
  if (std::abs(dtheta_rad) < 1e-9) {
    // Straight-line fallback (second-order midpoint): the arc radius ds/dθ is ill-conditioned.
    const double mid = pose.theta_rad + 0.5 * dtheta_rad;
    next.x_m += ds_m * std::cos(mid);
    next.y_m += ds_m * std::sin(mid);
  } else {
    // Exact arc: constant v and ω over the interval, radius r = ds/dθ.
    const double radius = ds_m / dtheta_rad;
    const double theta_next = pose.theta_rad + dtheta_rad;
    next.x_m += radius * (std::sin(theta_next) - std::sin(pose.theta_rad));
    next.y_m -= radius * (std::cos(theta_next) - std::cos(pose.theta_rad));
  }
  next.theta_rad = std::remainder(pose.theta_rad + dtheta_rad, 2.0 * std::numbers::pi);
  return next;
}

OdometryUpdate DiffDriveOdometry::update(std::uint32_t left_ticks, std::uint32_t right_ticks,
                                         double dt_s) {
  if (!have_ticks_) {
    last_left_ = left_ticks;
    last_right_ = right_ticks;
    have_ticks_ = true;
    return OdometryUpdate::first_sample;
  }
  if (!std::isfinite(dt_s)) {
    return OdometryUpdate::bad_dt;
  }
  const std::int32_t d_left = wrapped_delta(left_ticks, last_left_);
  const std::int32_t d_right = wrapped_delta(right_ticks, last_right_);
  last_left_ = left_ticks;
  last_right_ = right_ticks;

  // A wheel cannot turn faster than its limit: a bigger jump is a glitch or a reset of the
  // counter, and integrating it would teleport the pose. dt_s is between *receive* stamps; the
  // drive samples every sample_period_s, so bus jitter can make the receive interval up to one
  // sample period shorter than the sampled one (frames bunched after a late one).
  const double dt_rx_s = std::max(dt_s, 0.0);
  const double max_ticks = params_.max_wheel_speed_radps * (dt_rx_s + params_.sample_period_s) *
                               params_.plausibility_margin / rad_per_tick_ +
                           2.0;
  if (std::abs(static_cast<double>(d_left)) > max_ticks ||
      std::abs(static_cast<double>(d_right)) > max_ticks) {
    ++rejected_;
    return OdometryUpdate::implausible;
  }

  const double left_rad = static_cast<double>(d_left) * rad_per_tick_;
  const double right_rad = static_cast<double>(d_right) * rad_per_tick_;
  const double ds_m = 0.5 * params_.wheel_radius_m * (left_rad + right_rad);
  const double dtheta = params_.wheel_radius_m * (right_rad - left_rad) / params_.track_m;
  pose_ = integrate(pose_, ds_m, dtheta);
  // Speed estimate: never over less than one sample period (bunched frames carry a full period).
  const double dt_motion_s = std::max(dt_rx_s, params_.sample_period_s);
  left_radps_ = left_rad / dt_motion_s;
  right_radps_ = right_rad / dt_motion_s;
  linear_mps_ = ds_m / dt_motion_s;
  angular_radps_ = dtheta / dt_motion_s;
  return OdometryUpdate::ok;
}

}  // namespace tclf::firmware
