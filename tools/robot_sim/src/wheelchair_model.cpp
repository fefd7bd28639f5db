#include "tclf/robot_sim/wheelchair_model.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "tclf/core/angle.hpp"

namespace tclf::robot_sim {

namespace {
constexpr double kMaxSubstepS = 0.001;
// Below this half-turn per sub-step (the chair turns at most ~3.4e-3 rad per half 1 ms sub-step)
// sin and cos are summed from their Taylor series; the first term left out is below 3e-22 of
// the value, far under the 1.1e-16 rounding of a double.
constexpr double kSeriesMaxRad = 1e-2;

// floor to an integer without the libm call; the same value for |x| < 2^63.
std::int64_t floor_to_int(double x) {
  const auto t = static_cast<std::int64_t>(x);
  return static_cast<double>(t) > x ? t - 1 : t;
}
}  // namespace

WheelchairModel::WheelchairModel(const WheelchairParams& params, Pose2 initial_pose)
    : params_(params),
      pose_(initial_pose),
      ticks_per_rad_(params.encoder_ticks_per_rev / (2.0 * std::numbers::pi)),
      rng_(params.seed) {}

void WheelchairModel::set_slip_burst(double left_slip, double right_slip) {
  burst_left_slip_ = std::clamp(left_slip, 0.0, 0.95);
  burst_right_slip_ = std::clamp(right_slip, 0.0, 0.95);
}

void WheelchairModel::reset_pose(Pose2 pose) { pose_ = pose; }

double WheelchairModel::clamp_wheel(double radps) {
  // A real drive limits each wheel to its rated speed whatever it is told.
  const double max_radps = params_.max_wheel_speed_radps;
  if (!std::isfinite(radps)) {
    ++clamped_commands_;
    return 0.0;
  }
  const double clamped = std::clamp(radps, -max_radps, max_radps);
  if (std::abs(clamped - radps) > 1e-9) ++clamped_commands_;
  return clamped;
}

void WheelchairModel::step(const WheelCommand& command, double dt_s) {
  if (!(dt_s > 0.0)) return;
  const double left_cmd = clamp_wheel(command.left_wheel_radps);
  const double right_cmd = clamp_wheel(command.right_wheel_radps);
  const int n = std::max(1, static_cast<int>(std::ceil(dt_s / kMaxSubstepS - 1e-9)));
  const double h = dt_s / n;
  // The heading's cos and sin, carried through the sub-steps by angle addition: one sincos per
  // step instead of two trigonometric calls per sub-step.
  heading_cos_ = std::cos(pose_.theta_rad);
  heading_sin_ = std::sin(pose_.theta_rad);
  for (int i = 0; i < n; ++i) substep(left_cmd, right_cmd, h);
  time_s_ += dt_s;
}

void WheelchairModel::substep(double left_cmd, double right_cmd, double dt_s) {
  // First-order lag, discretised exactly: w(t+h) = c + (w - c) e^{-h/tau}. The wheel angle
  // advances by the exact integral of w over the sub-step.
  double left_dangle = 0.0;
  double right_dangle = 0.0;
  const double tau = params_.motor_time_constant_s;
  if (tau > 0.0) {
    if (dt_s != lag_h_s_) {
      lag_h_s_ = dt_s;
      lag_decay_ = std::exp(-dt_s / tau);
      lag_gain_ = tau * (1.0 - lag_decay_);
    }
    const double decay = lag_decay_;
    const double gain = lag_gain_;
    left_dangle = left_cmd * dt_s + (left_radps_ - left_cmd) * gain;
    right_dangle = right_cmd * dt_s + (right_radps_ - right_cmd) * gain;
    left_radps_ = left_cmd + (left_radps_ - left_cmd) * decay;
    right_radps_ = right_cmd + (right_radps_ - right_cmd) * decay;
  } else {
    left_radps_ = left_cmd;
    right_radps_ = right_cmd;
    left_dangle = left_cmd * dt_s;
    right_dangle = right_cmd * dt_s;
  }

  // Ground motion: the wheel surface moves r * dangle, slip loses a fraction of it.
  const double r = params_.wheel_radius_m;
  const double left_ground_m = (1.0 - params_.slip - burst_left_slip_) * r * left_dangle;
  const double right_ground_m = (1.0 - params_.slip - burst_right_slip_) * r * right_dangle;
  const double ds = 0.5 * (left_ground_m + right_ground_m);
  const double dtheta = (right_ground_m - left_ground_m) / params_.track_m;
  // Exact arc: the chord 2 (ds / dθ) sin(dθ/2) = ds sinc(dθ/2), along the heading θ + dθ/2.
  const double half = 0.5 * dtheta;
  if (std::abs(half) < kSeriesMaxRad) {
    const double h2 = half * half;
    const double sinc_half = 1.0 - h2 / 6.0 * (1.0 - h2 / 20.0 * (1.0 - h2 / 42.0));
    const double cos_half = 1.0 - h2 / 2.0 * (1.0 - h2 / 12.0 * (1.0 - h2 / 30.0));
    const double sin_half = half * sinc_half;
    const double chord = ds * sinc_half;
    // (cos, sin)(θ + dθ/2), then (θ + dθ): two rotations by dθ/2.
    const double mid_cos = heading_cos_ * cos_half - heading_sin_ * sin_half;
    const double mid_sin = heading_sin_ * cos_half + heading_cos_ * sin_half;
    pose_.x_m += chord * mid_cos;
    pose_.y_m += chord * mid_sin;
    heading_cos_ = mid_cos * cos_half - mid_sin * sin_half;
    heading_sin_ = mid_sin * cos_half + mid_cos * sin_half;
    pose_.theta_rad = wrap_angle(pose_.theta_rad + dtheta);
  } else {
    const double chord = ds * std::sin(half) / half;
    pose_.x_m += chord * std::cos(pose_.theta_rad + half);
    pose_.y_m += chord * std::sin(pose_.theta_rad + half);
    pose_.theta_rad = wrap_angle(pose_.theta_rad + dtheta);
    heading_cos_ = std::cos(pose_.theta_rad);
    heading_sin_ = std::sin(pose_.theta_rad);
  }

  // Encoders see the wheel rotation (not the ground), with each wheel's scale error and noise on
  // each increment.
  left_dangle *= 1.0 + params_.odom_scale_error_left;
  right_dangle *= 1.0 + params_.odom_scale_error_right;
  if (params_.odom_noise > 0.0) {
    left_dangle *= 1.0 + params_.odom_noise * noise_(rng_);
    right_dangle *= 1.0 + params_.odom_noise * noise_(rng_);
  }
  left_angle_rad_ += left_dangle;
  right_angle_rad_ += right_dangle;
  left_ticks_ = floor_to_int(left_angle_rad_ * ticks_per_rad_);
  right_ticks_ = floor_to_int(right_angle_rad_ * ticks_per_rad_);
}

}  // namespace tclf::robot_sim
