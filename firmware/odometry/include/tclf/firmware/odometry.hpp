#pragma once
// Wheel odometry of a differential drive from wrapped encoder ticks, as diff_drive_controller's
// Odometry: a plain class, exact arc integration with a straight-line (midpoint) fallback when
// the heading change is tiny. A tick jump larger than the wheel-speed limit allows is a fault,
// not motion.
#include <array>
#include <cstdint>

namespace tclf::firmware {

// Signed difference of two counters that wrap at 2^bits (24 for the drive's odometry frame).
constexpr std::int32_t wrapped_delta(std::uint32_t current, std::uint32_t previous,
                                     unsigned bits = 24) {
  const std::uint32_t modulus_mask = (bits >= 32) ? 0xFFFFFFFFu : ((1u << bits) - 1u);
  const std::uint32_t raw = (current - previous) & modulus_mask;
  const std::uint32_t half = 1u << (bits - 1u);
  return (raw >= half) ? static_cast<std::int32_t>(raw) - static_cast<std::int32_t>(half) -
                             static_cast<std::int32_t>(half)
                       : static_cast<std::int32_t>(raw);
}

struct Pose2d {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
};

struct OdometryParams {
  double wheel_radius_m = 0.1325;
  double track_m = 0.496;
  std::int32_t ticks_per_rev = 4096;
  double max_wheel_speed_radps = 12.6;
  // Allowed |Δticks| = max wheel speed × (max(dt_rx, 0) + sample_period_s) × margin (+ 2 ticks).
  double plausibility_margin = 1.5;
  // The sender samples at this period (the WheelOdometry period); receive times can bunch up
  // (bus load, a late read), so one period is allowed as jitter on top of the receive interval,
  // and the speed estimate never uses a dt shorter than this.
  double sample_period_s = 0.01;
};

enum class OdometryUpdate : std::uint8_t {
  ok,
  first_sample,  // ticks latched, nothing integrated yet
  bad_dt,        // dt not finite: ignored (dt <= 0 counts as 0: same receive stamp)
  implausible,   // |Δticks| beyond the physical limit: rejected, ticks re-latched
};

class DiffDriveOdometry {
 public:
  explicit DiffDriveOdometry(const OdometryParams& params);

  // Start from a pose; the next update latches the tick counters.
  void reset(const Pose2d& pose);

  // New counter values (24-bit wrapped) measured dt_s after the previous ones.
  OdometryUpdate update(std::uint32_t left_ticks, std::uint32_t right_ticks, double dt_s);

  [[nodiscard]] const Pose2d& pose() const { return pose_; }
  [[nodiscard]] double linear_mps() const { return linear_mps_; }
  [[nodiscard]] double angular_radps() const { return angular_radps_; }
  [[nodiscard]] double left_wheel_radps() const { return left_radps_; }
  [[nodiscard]] double right_wheel_radps() const { return right_radps_; }
  [[nodiscard]] std::uint64_t rejected_count() const { return rejected_; }

  // Pure integration step (exposed for tests): advance pose by arc length ds and heading dθ.
  static Pose2d integrate(const Pose2d& pose, double ds_m, double dtheta_rad);

 private:
  OdometryParams params_;
  double rad_per_tick_ = 0.0;
  Pose2d pose_{};
  bool have_ticks_ = false;
  std::uint32_t last_left_ = 0;
  std::uint32_t last_right_ = 0;
  double linear_mps_ = 0.0;
  double angular_radps_ = 0.0;
  double left_radps_ = 0.0;
  double right_radps_ = 0.0;
  std::uint64_t rejected_ = 0;
};

}  // namespace tclf::firmware
