#include "tclf/firmware/odometry.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>

#include "tclf/core/angle.hpp"

namespace tclf::firmware {

DiffDriveOdometry::DiffDriveOdometry(const OdometryParams& params) : params_(params) {}

void DiffDriveOdometry::reset(const Pose2d& pose) {
  pose_ = pose;
  have_angles_ = false;
  forget_previous_step();
  linear_mps_ = 0.0;
  angular_radps_ = 0.0;
  left_radps_ = 0.0;
  right_radps_ = 0.0;
}

double DiffDriveOdometry::max_turn_rad(double interval_s) const {
  return params_.max_wheel_speed_radps * (interval_s + params_.sample_period_s) *
             params_.plausibility_margin +
         2.0 * params_.position_resolution_rad;
}

void DiffDriveOdometry::forget_previous_step() {
  previous_span_s_ = 0.0;
  previous_d_left_rad_ = 0.0;
  previous_d_right_rad_ = 0.0;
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
  next.theta_rad = wrap_angle(pose.theta_rad + dtheta_rad);
  return next;
}

OdometryUpdate DiffDriveOdometry::update(double left_rad, double right_rad, double dt_s,
                                         double span_s) {
  if (!std::isfinite(left_rad) || !std::isfinite(right_rad)) {
    have_angles_ = false;  // re-latch on the next finite sample
    forget_previous_step();
    ++rejected_;
    return OdometryUpdate::implausible;
  }
  if (!have_angles_) {
    last_left_rad_ = left_rad;
    last_right_rad_ = right_rad;
    have_angles_ = true;
    forget_previous_step();
    return OdometryUpdate::first_sample;
  }
  if (!std::isfinite(dt_s)) {
    return OdometryUpdate::bad_dt;
  }
  const double d_left = left_rad - last_left_rad_;
  const double d_right = right_rad - last_right_rad_;
  last_left_rad_ = left_rad;
  last_right_rad_ = right_rad;

  // A wheel cannot turn faster than its limit: a bigger jump is a glitch or a reset of the
  // counter, and integrating it would teleport the pose. dt_s is between *receive* stamps; the
  // drive samples every sample_period_s, so bus jitter can make the receive interval up to one
  // sample period shorter than the sampled one (frames bunched after a late one). A frame that
  // is late by more than that moves the lost time into the interval before it: the two steps
  // together still fit the two receive intervals, so either bound admits the step.
  const double dt_rx_s = std::max(dt_s, 0.0);
  const double span_rx_s = std::max(span_s, dt_rx_s);
  const double max_step_rad = max_turn_rad(span_rx_s);
  const double max_pair_rad = max_turn_rad(previous_span_s_ + span_rx_s);
  const auto plausible = [&](double step_rad, double previous_step_rad) {
    return std::abs(step_rad) <= max_step_rad ||
           std::abs(previous_step_rad) + std::abs(step_rad) <= max_pair_rad;
  };
  if (!plausible(d_left, previous_d_left_rad_) || !plausible(d_right, previous_d_right_rad_)) {
    forget_previous_step();
    ++rejected_;
    return OdometryUpdate::implausible;
  }
  previous_span_s_ = span_rx_s;
  previous_d_left_rad_ = d_left;
  previous_d_right_rad_ = d_right;

  const double ds_m = 0.5 * params_.wheel_radius_m * (d_left + d_right);
  const double dtheta = params_.wheel_radius_m * (d_right - d_left) / params_.track_m;
  pose_ = integrate(pose_, ds_m, dtheta);
  // Speed estimate: never over less than one sample period (bunched frames carry a full period).
  const double dt_motion_s = std::max(dt_rx_s, params_.sample_period_s);
  left_radps_ = d_left / dt_motion_s;
  right_radps_ = d_right / dt_motion_s;
  linear_mps_ = ds_m / dt_motion_s;
  angular_radps_ = dtheta / dt_motion_s;
  return OdometryUpdate::ok;
}

}  // namespace tclf::firmware
