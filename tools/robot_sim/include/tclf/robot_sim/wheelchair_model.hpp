#pragma once
// The simulated wheelchair: a differential-drive plant stepped with step(command, dt), separate
// from any bus code (the ArduPilot SITL::Aircraft::update idea), so one model serves the virtual
// bus, vcan0 and lock-step tests.
//
// What it models, per wheel: the drive's own speed clamp (symmetric, per wheel), a first-order
// motor lag, wheel slip (ground speed = (1 - slip) * wheel surface speed), encoder quantisation
// into 24-bit wrapped tick counters as the protocol carries them, odometry noise (a seeded PRNG
// on the encoder increments: deterministic) and a scale error per wheel on those increments. The
// true pose is integrated with exact arcs over sub-steps of at most 1 ms.
#include <cstdint>
#include <random>

#include "tclf/protocol/messages.hpp"  // the 24-bit tick counters of WheelOdometry

namespace tclf::robot_sim {

struct WheelchairParams {
  double wheel_radius_m = 0.1325;  // WHILL Model CR class
  double track_m = 0.496;
  std::uint32_t encoder_ticks_per_rev = 4096;
  // The drive's own per-wheel limit (it clamps whatever it is told, and reports it): 12.6 rad/s
  // is 6 km/h of wheel surface speed. The 6 km/h forward / 2 km/h reverse chair limits are the
  // controller's job (the input constraint), not the drive's.
  double max_wheel_speed_radps = 12.6;
  double motor_time_constant_s = 0.05;  // 0 = no lag
  double odom_noise = 0.0;              // relative std of each encoder increment (0.01 = 1 %)
  double slip = 0.0;  // fraction of wheel surface speed lost to slip, both wheels, 0..<1
  // Odometry scale error per wheel: the encoder reports (1 + error) × the wheel's turn over the
  // ground (a wheel radius the firmware has wrong, a worn or soft tyre). 0 = exact.
  double odom_scale_error_left = 0.0;
  double odom_scale_error_right = 0.0;
  std::uint64_t seed = 1;
};

struct WheelCommand {
  double left_wheel_radps = 0.0;
  double right_wheel_radps = 0.0;
};

struct Pose2 {
  double x_m = 0.0;
  double y_m = 0.0;
  double theta_rad = 0.0;
};

class WheelchairModel {
 public:
  explicit WheelchairModel(const WheelchairParams& params, Pose2 initial_pose = {});

  // Advance by dt_s with the wheel speed setpoints held constant (zero-order hold).
  void step(const WheelCommand& command, double dt_s);

  // Extra slip on top of params.slip, e.g. a wet patch: left/right fractions 0..<1.
  void set_slip_burst(double left_slip, double right_slip);
  void reset_pose(Pose2 pose);

  [[nodiscard]] const Pose2& pose() const { return pose_; }  // ground truth
  [[nodiscard]] double left_wheel_radps() const { return left_radps_; }
  [[nodiscard]] double right_wheel_radps() const { return right_radps_; }
  // Encoder counters, 24-bit wrapped (what WheelOdometry carries).
  [[nodiscard]] std::uint32_t left_ticks() const { return wrap(left_ticks_); }
  [[nodiscard]] std::uint32_t right_ticks() const { return wrap(right_ticks_); }
  // Unwrapped counters (tests).
  [[nodiscard]] std::int64_t left_ticks_unwrapped() const { return left_ticks_; }
  [[nodiscard]] std::int64_t right_ticks_unwrapped() const { return right_ticks_; }
  // Encoder-side wheel angles (odometry noise included, not quantised): what a servo drive's
  // motor encoder sees through the gear (the CiA 402 and ODrive front ends of RobotSimNode).
  [[nodiscard]] double left_angle_rad() const { return left_angle_rad_; }
  [[nodiscard]] double right_angle_rad() const { return right_angle_rad_; }
  [[nodiscard]] double time_s() const { return time_s_; }
  [[nodiscard]] std::uint64_t clamped_commands() const { return clamped_commands_; }
  [[nodiscard]] const WheelchairParams& params() const { return params_; }

 private:
  static std::uint32_t wrap(std::int64_t ticks) {
    return static_cast<std::uint32_t>(static_cast<std::uint64_t>(ticks) &
                                      protocol::kTickCounterMask);
  }
  double clamp_wheel(double radps);
  void substep(double left_cmd, double right_cmd, double dt_s);

  WheelchairParams params_;
  Pose2 pose_;
  double time_s_ = 0.0;
  double left_radps_ = 0.0;  // actual wheel speeds after the motor lag
  double right_radps_ = 0.0;
  double left_angle_rad_ = 0.0;  // encoder-side wheel angle (with noise), quantised into ticks
  double right_angle_rad_ = 0.0;
  std::int64_t left_ticks_ = 0;
  std::int64_t right_ticks_ = 0;
  double burst_left_slip_ = 0.0;
  double burst_right_slip_ = 0.0;
  std::uint64_t clamped_commands_ = 0;
  // Per-run constants of the sub-step, computed once instead of every sub-step (the SIL calls
  // step() with the same few sub-step lengths over and over): same expressions, same values.
  double ticks_per_rad_ = 0.0;
  double lag_h_s_ = -1.0;     // sub-step length the two lag factors below are for (-1: none yet)
  double lag_decay_ = 0.0;    // e^{-h/tau}
  double lag_gain_ = 0.0;     // tau (1 - e^{-h/tau})
  double heading_cos_ = 1.0;  // cos and sin of pose_.theta_rad during step()
  double heading_sin_ = 0.0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
};

}  // namespace tclf::robot_sim
