#pragma once
// Figure-eight reference: the lemniscate of Gerono, p(t) = c + R(ψ) (a sin Ωt, a sin Ωt cos Ωt).
// Its speed a Ω sqrt(cos² Ωt + cos² 2Ωt) never vanishes: cos Ωt = 0 forces cos 2Ωt = −1, and the
// minimum over a period is a |Ω| sqrt(7)/4 (at cos² Ωt = 3/8); the maximum is a |Ω| sqrt(2).
// Its heading turns both ways and stays within [−5π/4, π/4] + ψ for Ω > 0, so it is unwrapped
// in closed form around −π/2 + ψ (+π/2 + ψ for Ω < 0, which runs the path backwards).
#include <cmath>

#include "tclf/core/reference.hpp"
#include "tclf/core/trajectories/flatness.hpp"

namespace tclf {

class LemniscateTrajectory {
 public:
  static constexpr int N = 3;
  static constexpr int M = 2;

  struct Params {
    double center_x_m = 0.0;
    double center_y_m = 0.0;
    double amplitude_m = 2.0;                // a: half the width of the eight
    double omega_radps = 0.25;               // Ω: one lap takes 2π/Ω
    double rotation_rad = 0.0;               // ψ: orientation of the eight's long axis
    double duration_s = 25.132741228718345;  // one lap at Ω = 0.25
  };

  LemniscateTrajectory() = default;
  explicit LemniscateTrajectory(const Params& params) : params_(params) {}

  [[nodiscard]] Reference<3, 2> reference(double t_s) const {
    const double a = params_.amplitude_m;
    const double w = params_.omega_radps;
    const double s1 = std::sin(w * t_s);
    const double c1 = std::cos(w * t_s);
    const double s2 = std::sin(2.0 * w * t_s);
    const double c2 = std::cos(2.0 * w * t_s);
    FlatOutputs local;
    local.p << a * s1, 0.5 * a * s2;
    local.p_dot << a * w * c1, a * w * c2;
    local.p_ddot << -a * w * w * s1, -2.0 * a * w * w * s2;
    local.p_dddot << -a * w * w * w * c1, -4.0 * a * w * w * w * c2;

    const double cr = std::cos(params_.rotation_rad);
    const double sr = std::sin(params_.rotation_rad);
    Mat<2, 2> rot;
    rot << cr, -sr, sr, cr;
    FlatOutputs world;
    world.p = rot * local.p;
    world.p(0) += params_.center_x_m;
    world.p(1) += params_.center_y_m;
    world.p_dot = rot * local.p_dot;
    world.p_ddot = rot * local.p_ddot;
    world.p_dddot = rot * local.p_dddot;

    const double center_rad = (w >= 0.0 ? -kHalfPi : kHalfPi) + params_.rotation_rad;
    return reference_from_flat_outputs(world, heading_around(world.p_dot, center_rad));
  }

  [[nodiscard]] double duration_s() const { return params_.duration_s; }
  [[nodiscard]] const Params& params() const { return params_; }

 private:
  static constexpr double kHalfPi = 1.5707963267948966;
  Params params_{};
};
static_assert(Trajectory<LemniscateTrajectory, 3, 2>);

}  // namespace tclf
