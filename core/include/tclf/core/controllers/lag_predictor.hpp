#pragma once
// Compensation of the drive's speed lag by state prediction: a Smith predictor (O. J. M. Smith,
// "Closer control of loops with dead time", Chem. Eng. Prog. 53(5), 1957) in the form used for
// nonlinear plants with input delay, "predictor feedback" (M. Krstic, Delay Compensation for
// Nonlinear, Adaptive, and PDE Systems, Birkhäuser 2009, Ch. 2): the control law is evaluated at
// the state the plant will be in when the command takes effect, x̂(t + τ), against x_d(t + τ).
//
// The drive follows its command through a first-order lag, u̇_a = (u − u_a)/τ, per wheel and so
// also in (v, ω) (a linear map). For ωτ ≪ 1, 1/(τs + 1) = e^{−τs} + O((τs)²): the lag acts like a
// delay of τ, which is the prediction horizon. The model's speed u_a is driven by the commands
// actually sent (not measured: odometry speeds are quantised differences), and x̂(t + τ) is the
// unicycle (81) integrated from the measured pose with u_a relaxing toward the last command.
//
// Safety does not depend on the prediction: the command computed from x̂ goes through the loop's
// usual path (G(x, u) ≤ 0 at the measured x, the rate limiter inside U, the decoded-frame check).
// No heap, no exceptions; a non-finite input gives a non-finite output (the loop faults on it).
#include <cmath>

#include "tclf/core/types.hpp"

namespace tclf {

class MotorLagPredictor {
 public:
  static constexpr int kSubsteps = 4;  // RK4 steps over the horizon (τ = 50 ms: 12.5 ms each)

  MotorLagPredictor() = default;
  // lag_s ≤ 0 (or not finite): off, predict() returns x unchanged.
  explicit MotorLagPredictor(double lag_s)
      : lag_s_(std::isfinite(lag_s) && lag_s > 0.0 ? lag_s : 0.0) {}

  [[nodiscard]] bool enabled() const { return lag_s_ > 0.0; }
  [[nodiscard]] double lag_s() const { return lag_s_; }
  // The model's estimate of the drive's actual (v [m/s], ω [rad/s]).
  [[nodiscard]] const Vec<2>& speed_estimate() const { return u_actual_; }

  // The drive at rest (or at a known speed), e.g. when tracking starts.
  void reset(const Vec<2>& u_actual = Vec<2>::Zero()) { u_actual_ = u_actual; }

  // One period of the sent command u held (zero-order hold), discretised exactly:
  // u_a ← u + (u_a − u) e^{−dt/τ}.
  void advance(const Vec<2>& u_sent, double dt_s) {
    if (!enabled()) {
      u_actual_ = u_sent;
      return;
    }
    u_actual_ = u_sent + (u_actual_ - u_sent) * std::exp(-dt_s / lag_s_);
  }

  // x̂(t + τ) from the measured x(t) = (x1, x2, x3), with the drive's speed
  // u_a(s) = u_hold + (u_a(t) − u_hold) e^{−s/τ}: u_hold is the command in force (the last one
  // sent), the best guess of the commands still to come over the horizon.
  [[nodiscard]] Vec<3> predict(const Vec<3>& x, const Vec<2>& u_hold) const {
    if (!enabled()) return x;
    const Vec<2> gap = u_actual_ - u_hold;
    const auto f = [&](double s, const Vec<3>& state) {
      const Vec<2> u = u_hold + gap * std::exp(-s / lag_s_);
      return Vec<3>(u(0) * std::cos(state(2)), u(0) * std::sin(state(2)), u(1));  // (81)
    };
    const double h = lag_s_ / kSubsteps;
    Vec<3> state = x;
    for (int i = 0; i < kSubsteps; ++i) {
      const double s = h * i;
      const Vec<3> k1 = f(s, state);
      const Vec<3> k2 = f(s + 0.5 * h, state + 0.5 * h * k1);
      const Vec<3> k3 = f(s + 0.5 * h, state + 0.5 * h * k2);
      const Vec<3> k4 = f(s + h, state + h * k3);
      state += (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    return state;
  }

 private:
  double lag_s_ = 0.0;
  Vec<2> u_actual_ = Vec<2>::Zero();
};

}  // namespace tclf
