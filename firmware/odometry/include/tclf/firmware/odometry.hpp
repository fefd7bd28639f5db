#pragma once
// Wheel odometry of a differential drive from absolute wheel angles, as diff_drive_controller's
// Odometry: a plain class, exact arc integration with a straight-line (midpoint) fallback when
// the heading change is tiny. A jump larger than the wheel-speed limit allows is a fault, not
// motion. The drive profile turns its encoder units (wrapped ticks, CiA 402 increments, ODrive
// turns) into unwrapped wheel angles at the wheel (drive_profile.hpp).
#include <array>
#include <cstdint>

namespace tclf::firmware {

struct Pose2d {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
};

struct OdometryParams {
  double wheel_radius_m = 0.1325;
  double track_m = 0.496;
  // The finest step of the wheel angles [rad] (one encoder tick at the wheel).
  double position_resolution_rad = 2.0 * 3.14159265358979323846 / 4096.0;
  double max_wheel_speed_radps = 12.6;
  // Allowed |Δangle| = max wheel speed × (max(dt_rx, 0) + sample_period_s) × margin (+ 2 steps),
  // or the same over this and the previous receive interval for the two steps together.
  double plausibility_margin = 1.5;
  // The drives sample at this period (the profile's position_sample_period_ns: WheelOdometry,
  // CiA 402 SYNC or ODrive encoder-estimate period); receive times can bunch up (bus load, a
  // late read), so one period is allowed as jitter on top of the receive interval, and the speed
  // estimate never uses a dt shorter than this.
  double sample_period_s = 0.01;
};

enum class OdometryUpdate : std::uint8_t {
  ok,
  first_sample,  // angles latched, nothing integrated yet
  bad_dt,        // dt not finite: ignored (dt <= 0 counts as 0: same receive stamp)
  implausible,   // |Δangle| beyond the physical limit: rejected, angles re-latched
};

class DiffDriveOdometry {
 public:
  explicit DiffDriveOdometry(const OdometryParams& params);

  // Start from a pose; the next update latches the wheel angles.
  void reset(const Pose2d& pose);

  // New absolute wheel angles [rad], measured dt_s after the previous ones.
  OdometryUpdate update(double left_rad, double right_rad, double dt_s) {
    return update(left_rad, right_rad, dt_s, dt_s);
  }
  // span_s >= dt_s: the longest a wheel can have turned between the two samples, when a sample's
  // wheels came in frames received apart (from the previous sample's first frame to this one's
  // last); the plausibility bound uses it, the speed estimate dt_s.
  OdometryUpdate update(double left_rad, double right_rad, double dt_s, double span_s);

  [[nodiscard]] const Pose2d& pose() const { return pose_; }
  [[nodiscard]] double linear_mps() const { return linear_mps_; }
  [[nodiscard]] double angular_radps() const { return angular_radps_; }
  [[nodiscard]] double left_wheel_radps() const { return left_radps_; }
  [[nodiscard]] double right_wheel_radps() const { return right_radps_; }
  [[nodiscard]] std::uint64_t rejected_count() const { return rejected_; }

  // Pure integration step (exposed for tests): advance pose by arc length ds and heading dθ.
  static Pose2d integrate(const Pose2d& pose, double ds_m, double dtheta_rad);

 private:
  [[nodiscard]] double max_turn_rad(double interval_s) const;
  void forget_previous_step();

  OdometryParams params_;
  Pose2d pose_{};
  bool have_angles_ = false;
  double last_left_rad_ = 0.0;
  double last_right_rad_ = 0.0;
  double previous_span_s_ = 0.0;  // the last accepted step's receive span and wheel steps
  double previous_d_left_rad_ = 0.0;
  double previous_d_right_rad_ = 0.0;
  double linear_mps_ = 0.0;
  double angular_radps_ = 0.0;
  double left_radps_ = 0.0;
  double right_radps_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace tclf::firmware
