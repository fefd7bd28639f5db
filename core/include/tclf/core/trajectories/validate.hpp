#pragma once
// Load-time check of a unicycle reference against Assumption 2 (u_r(t) strictly inside U, with a
// margin) and the robot's standing assumption u1r(t) ≥ γ > 0 (Sec. 6.1), plus Assumption 1's
// consistency ẋ_d = g(x_d) u_r (2). Run it once when a trajectory is loaded, never in the loop.
#include <cmath>
#include <expected>

#include "tclf/core/error.hpp"
#include "tclf/core/reference.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

template <class Traj, class Constraint>
requires Trajectory<Traj, 3, 2> && requires(const Constraint& c, const Vec<3>& x, const Vec<2>& u) {
  { c.G(x, u) } -> std::convertible_to<double>;
}
[[nodiscard]] std::expected<void, Error> validate_reference(const Traj& traj,
                                                            const Constraint& constraint,
                                                            double gamma_mps, double margin,
                                                            double dt_s) {
  const double duration_s = static_cast<double>(traj.duration_s());
  if (!(dt_s > 0.0) || !std::isfinite(dt_s)) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "validation step dt = %g s must be positive", dt_s));
  }
  if (!(gamma_mps > 0.0) || !(margin >= 0.0)) {
    return std::unexpected(
        Error::make(ErrorCode::invalid_argument,
                    "need gamma > 0 m/s and margin >= 0, got gamma = %g m/s and margin = %g",
                    gamma_mps, margin));
  }
  if (!(duration_s >= 0.0) || !std::isfinite(duration_s)) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "trajectory duration %g s is not a finite time >= 0",
                                       duration_s));
  }
  const long steps = static_cast<long>(std::ceil(duration_s / dt_s));
  for (long i = 0; i <= steps; ++i) {
    const double t_s = std::fmin(static_cast<double>(i) * dt_s, duration_s);  // ends at T exactly
    const Reference<3, 2> ref = traj.reference(t_s);
    if (!ref.x_d.allFinite() || !ref.x_d_dot.allFinite() || !ref.x_d_ddot.allFinite() ||
        !ref.u_r.allFinite() || !ref.u_r_dot.allFinite()) {
      return std::unexpected(Error::make(ErrorCode::assumption_violated,
                                         "at t = %.2f s the reference is not finite (NaN or Inf)",
                                         t_s));
    }
    if (!(ref.u_r(0) >= gamma_mps)) {
      return std::unexpected(
          Error::make(ErrorCode::assumption_violated,
                      "at t = %.2f s the reference speed %.3g m/s is below gamma = %.3g m/s", t_s,
                      ref.u_r(0), gamma_mps));
    }
    // (2) for the unicycle (83): ẋ_d = (u1r cos x3d, u1r sin x3d, u2r).
    const Vec<3> g_u(ref.u_r(0) * std::cos(ref.x_d(2)), ref.u_r(0) * std::sin(ref.x_d(2)),
                     ref.u_r(1));
    const double mismatch = (ref.x_d_dot - g_u).norm();
    if (!(mismatch <= 1e-6 * (1.0 + ref.x_d_dot.norm()))) {
      return std::unexpected(Error::make(
          ErrorCode::assumption_violated,
          "at t = %.2f s the reference is inconsistent: |x_d_dot - g(x_d) u_r| = %.3g (2); "
          "the heading must be the direction of travel",
          t_s, mismatch));
    }
    const double G = static_cast<double>(constraint.G(ref.x_d, ref.u_r));
    if (!(G <= -margin)) {
      return std::unexpected(
          Error::make(ErrorCode::assumption_violated,
                      "at t = %.2f s u_r = (%.3g, %.3g) is not inside U with margin %.3g: G = %.3g",
                      t_s, ref.u_r(0), ref.u_r(1), margin, G));
    }
  }
  return {};
}

}  // namespace tclf
