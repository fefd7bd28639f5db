#pragma once
// A state-dependent constraint U(x): a slow zone. The speed limit drops smoothly from v_far to
// v_near around a point (a doorway, a lift), so the set depends on the position (x1, x2):
//   v_max(x) = v_far − (v_far − v_near) exp(−‖p − p_zone‖²/r²),   p = (x1, x2),
//   G(x, u) = (v/v_max(x))² + (ω/ω_max)² − 1.
// G is C^∞ in (x, u) and strictly convex in u, as (H1) asks; v_max(x) >= v_near > 0 gives (H2).
#include <cmath>
#include <expected>

#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

template <int N_>
struct SpeedScheduledConstraint {
  static_assert(N_ >= 2, "the state must start with the position (x1, x2)");
  static constexpr int N = N_;
  static constexpr int M = 2;
  Vec<2> zone_center_m = Vec<2>::Zero();
  double zone_radius_m = 1.0;
  double v_far_mps = 1.0;
  double v_near_mps = 0.3;
  double omega_max_radps = 1.0;

  [[nodiscard]] static std::expected<SpeedScheduledConstraint, Error> make(
      const Vec<2>& zone_center_m, double zone_radius_m, double v_far_mps, double v_near_mps,
      double omega_max_radps) {
    if (!zone_center_m.allFinite() || !detail::positive_finite(zone_radius_m) ||
        !detail::positive_finite(v_far_mps) || !detail::positive_finite(v_near_mps) ||
        !detail::positive_finite(omega_max_radps) || v_near_mps > v_far_mps) {
      return std::unexpected(
          Error::make(ErrorCode::invalid_argument,
                      "speed-scheduled constraint: radius = %g m, v_far = %g m/s, v_near = %g m/s, "
                      "omega_max = %g rad/s; need all finite and > 0 and v_near <= v_far",
                      zone_radius_m, v_far_mps, v_near_mps, omega_max_radps));
    }
    return SpeedScheduledConstraint{zone_center_m, zone_radius_m, v_far_mps, v_near_mps,
                                    omega_max_radps};
  }

  [[nodiscard]] double v_max_mps(const Vec<N>& x) const {
    const Vec<2> d = x.template head<2>() - zone_center_m;
    const double closeness = std::exp(-d.squaredNorm() / (zone_radius_m * zone_radius_m));
    return v_far_mps - (v_far_mps - v_near_mps) * closeness;
  }
  [[nodiscard]] detail::AxisEllipse shape(const Vec<N>& x) const {
    return {Vec<2>::Zero(), Vec<2>(v_max_mps(x), omega_max_radps)};
  }
  [[nodiscard]] double G(const Vec<N>& x, const Vec<2>& u) const { return shape(x).G(u); }
  [[nodiscard]] Vec<2> grad_u(const Vec<N>& x, const Vec<2>& u) const { return shape(x).grad(u); }
  [[nodiscard]] Mat<2, 2> hessian_u(const Vec<N>& x, const Vec<2>& /*u*/) const {
    return shape(x).hessian();
  }
  [[nodiscard]] Vec<2> minimize_linear(const Vec<N>& x, const Vec<2>& c) const {
    return shape(x).minimize_linear(c);
  }
};

}  // namespace tclf
