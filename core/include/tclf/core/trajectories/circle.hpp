#pragma once
// The circular reference of the paper's simulation (99).
#include <cmath>

#include "tclf/core/reference.hpp"

namespace tclf {

// x_d(t) = (r sin ωt, −r cos ωt, ωt), u_r = (r ω, ω)  (99). Starts at (0, −r) heading +x and turns
// counter-clockwise for ω > 0 (ω < 0 gives u1r < 0, which validate_reference rejects).
class CircleTrajectory {
 public:
  static constexpr int N = 3;
  static constexpr int M = 2;

  struct Params {
    double radius_m = 2.0;                   // Sec. 6.3
    double omega_radps = 0.785398163397448;  // π/4, Sec. 6.3
    double duration_s = 20.0;
  };

  CircleTrajectory() = default;
  explicit CircleTrajectory(const Params& params) : params_(params) {}

  [[nodiscard]] Reference<3, 2> reference(double t_s) const {
    const double r = params_.radius_m;
    const double w = params_.omega_radps;
    const double s = std::sin(w * t_s);
    const double c = std::cos(w * t_s);
    Reference<3, 2> ref;
    ref.x_d << r * s, -r * c, w * t_s;  // (99)
    ref.x_d_dot << r * w * c, r * w * s, w;
    ref.x_d_ddot << -r * w * w * s, r * w * w * c, 0.0;
    ref.u_r << r * w, w;  // (99)
    ref.u_r_dot.setZero();
    return ref;
  }

  [[nodiscard]] double duration_s() const { return params_.duration_s; }
  [[nodiscard]] const Params& params() const { return params_; }

 private:
  Params params_{};
};
static_assert(Trajectory<CircleTrajectory, 3, 2>);

}  // namespace tclf
