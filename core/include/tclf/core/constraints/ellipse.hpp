#pragma once
// Axis-aligned ellipses in (v, ω): a speed limit and a turn-rate limit that trade off smoothly.
// G = ((v − v_c)/a)² + (ω/ω_max)² − 1, closed-form minimiser u = centre − D²c/‖Dc‖ with
// D = diag(a, ω_max) (substitute u = centre + D z, ‖z‖ <= 1, and use (43)).
#include <cmath>
#include <expected>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/types.hpp"

namespace tclf {
namespace detail {

struct AxisEllipse {
  Vec<2> center;
  Vec<2> semi_axes;

  [[nodiscard]] double G(const Vec<2>& u) const {
    return (u - center).cwiseQuotient(semi_axes).squaredNorm() - 1.0;
  }
  [[nodiscard]] Vec<2> grad(const Vec<2>& u) const {
    return 2.0 * (u - center).cwiseQuotient(semi_axes.cwiseProduct(semi_axes));
  }
  [[nodiscard]] Mat<2, 2> hessian() const {
    return Vec<2>(2.0 * semi_axes.cwiseProduct(semi_axes).cwiseInverse()).asDiagonal();
  }
  [[nodiscard]] Vec<2> minimize_linear(const Vec<2>& c) const {
    const Vec<2> dc = detail::unit_direction(c).cwiseProduct(semi_axes);  // D c (scaled)
    const double norm = dc.norm();
    if (!(norm > 0.0)) {
      return center;
    }
    return center - semi_axes.cwiseProduct(dc) / norm;  // centre − D²c/‖Dc‖
  }
};

inline bool positive_finite(double value) { return value > 0.0 && std::isfinite(value); }

}  // namespace detail

// (v/v_max)² + (ω/ω_max)² <= 1, u = (v, ω).
template <int N_>
struct EllipseConstraint {
  static constexpr int N = N_;
  static constexpr int M = 2;
  double v_max_mps = 1.0;
  double omega_max_radps = 1.0;

  [[nodiscard]] static std::expected<EllipseConstraint, Error> make(double v_max_mps,
                                                                    double omega_max_radps) {
    if (!detail::positive_finite(v_max_mps) || !detail::positive_finite(omega_max_radps)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "ellipse constraint: v_max = %g m/s, omega_max = %g rad/s; both must be finite and > 0",
          v_max_mps, omega_max_radps));
    }
    return EllipseConstraint{v_max_mps, omega_max_radps};
  }

  [[nodiscard]] detail::AxisEllipse shape() const {
    return {Vec<2>::Zero(), Vec<2>(v_max_mps, omega_max_radps)};
  }
  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<2>& u) const { return shape().G(u); }
  [[nodiscard]] Vec<2> grad_u(const Vec<N>& /*x*/, const Vec<2>& u) const {
    return shape().grad(u);
  }
  [[nodiscard]] Mat<2, 2> hessian_u(const Vec<N>& /*x*/, const Vec<2>& /*u*/) const {
    return shape().hessian();
  }
  [[nodiscard]] Vec<2> minimize_linear(const Vec<N>& /*x*/, const Vec<2>& c) const {
    return shape().minimize_linear(c);
  }
};

// Asymmetric speed limits as in Example 2 (18)–(23): −v_rev <= v <= v_fwd, |ω| <= ω_max.
// The interval [−v_rev, v_fwd] has centre b = (v_fwd − v_rev)/2 and half-width
// (v_fwd + v_rev)/2 (21)–(22), so the set is the ellipse centred at (b, 0):
//   ((v − b)/((v_fwd + v_rev)/2))² + (ω/ω_max)² <= 1  (23).
// (The paper's b has the opposite sign, b = (a̲ − ā)/2, and writes |u + b|.) It reaches v_fwd and
// −v_rev only at ω = 0 and ω_max only at v = b.
template <int N_>
struct AsymmetricSpeedConstraint {
  static constexpr int N = N_;
  static constexpr int M = 2;
  double v_fwd_mps = 1.0;
  double v_rev_mps = 0.5;
  double omega_max_radps = 1.0;

  [[nodiscard]] static std::expected<AsymmetricSpeedConstraint, Error> make(
      double v_fwd_mps, double v_rev_mps, double omega_max_radps) {
    if (!detail::positive_finite(v_fwd_mps) || !detail::positive_finite(v_rev_mps) ||
        !detail::positive_finite(omega_max_radps)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "asymmetric speed constraint: v_fwd = %g m/s, v_rev = %g m/s, omega_max = %g rad/s; "
          "all must be finite and > 0 (v_rev is the magnitude of the reverse limit, and u = 0 "
          "must be inside U (H2))",
          v_fwd_mps, v_rev_mps, omega_max_radps));
    }
    return AsymmetricSpeedConstraint{v_fwd_mps, v_rev_mps, omega_max_radps};
  }

  [[nodiscard]] double b() const { return 0.5 * (v_fwd_mps - v_rev_mps); }           // (21)
  [[nodiscard]] double half_width() const { return 0.5 * (v_fwd_mps + v_rev_mps); }  // (22)
  [[nodiscard]] detail::AxisEllipse shape() const {
    return {Vec<2>(b(), 0.0), Vec<2>(half_width(), omega_max_radps)};
  }
  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<2>& u) const {
    return shape().G(u);  // (23)
  }
  [[nodiscard]] Vec<2> grad_u(const Vec<N>& /*x*/, const Vec<2>& u) const {
    return shape().grad(u);
  }
  [[nodiscard]] Mat<2, 2> hessian_u(const Vec<N>& /*x*/, const Vec<2>& /*u*/) const {
    return shape().hessian();
  }
  [[nodiscard]] Vec<2> minimize_linear(const Vec<N>& /*x*/, const Vec<2>& c) const {
    return shape().minimize_linear(c);
  }
};

}  // namespace tclf
