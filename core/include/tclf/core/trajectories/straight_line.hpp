#pragma once
// Constant-speed straight line: the simplest reference, and the one a wheelchair drives most.
#include <cmath>

#include "tclf/core/reference.hpp"

namespace tclf {

class StraightLineTrajectory {
 public:
  static constexpr int N = 3;
  static constexpr int M = 2;

  struct Params {
    double start_x_m = 0.0;
    double start_y_m = 0.0;
    double heading_rad = 0.0;
    double speed_mps = 0.5;
    double duration_s = 10.0;
  };

  StraightLineTrajectory() = default;
  explicit StraightLineTrajectory(const Params& params) : params_(params) {}

  [[nodiscard]] Reference<3, 2> reference(double t_s) const {
    const double c = std::cos(params_.heading_rad);
    const double s = std::sin(params_.heading_rad);
    const double v = params_.speed_mps;
    Reference<3, 2> ref;
    ref.x_d << params_.start_x_m + v * t_s * c, params_.start_y_m + v * t_s * s,
        params_.heading_rad;
    ref.x_d_dot << v * c, v * s, 0.0;
    ref.u_r << v, 0.0;  // x_d_ddot and u_r_dot stay zero
    return ref;
  }

  [[nodiscard]] double duration_s() const { return params_.duration_s; }
  [[nodiscard]] const Params& params() const { return params_; }

 private:
  Params params_{};
};
static_assert(Trajectory<StraightLineTrajectory, 3, 2>);

}  // namespace tclf
