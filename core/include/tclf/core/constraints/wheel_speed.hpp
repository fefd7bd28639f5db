#pragma once
// Per-wheel speed limits of a differential drive, u = (v, ω). The rim speeds are
//   w_R = v + (b/2) ω,   w_L = v − (b/2) ω      (b: track width),
// each limited to s = r_w ω_wheel_max. The true set |w_R|, |w_L| <= s is a diamond in (v, ω):
// convex, but neither strictly convex nor C¹, so (H1) fails and the minimiser jumps between
// corners. WheelSpeedDiamond is that exact set, for checking only.
//
// WheelSpeedConstraint is the smooth, strictly convex inner approximation
//   G = ‖(w_R, w_L)/s‖_p − 1,   p >= 2 (default 16).
// ‖z‖_p <= 1 lies inside the square ‖z‖_∞ <= 1 and touches it only at the face centres (one
// wheel at its limit, the other at rest). The worst loss is on the diagonals of the wheel square,
// |w_R| = |w_L|, i.e. straight driving and turning on the spot: there the largest admissible
// speed is 2^(−1/p) of the true one (p = 16: 95.8 %, p = 8: 91.7 %, p = 4: 84.1 %).
// ‖·‖_p has a kink at z = 0 only (gradient set to 0 there); that point is interior and never on
// the boundary where the minimising input lives.
#include <algorithm>
#include <cmath>
#include <expected>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

struct DifferentialDriveGeometry {
  double track_width_m = 0.5;
  double wheel_radius_m = 0.15;
  double wheel_speed_max_radps = 10.0;

  [[nodiscard]] double rim_speed_max_mps() const { return wheel_radius_m * wheel_speed_max_radps; }
  // (w_R, w_L) / s.
  [[nodiscard]] Vec<2> normalized_wheel_speeds(const Vec<2>& u) const {
    const double s = rim_speed_max_mps();
    const double half_b = 0.5 * track_width_m;
    return Vec<2>((u(0) + half_b * u(1)) / s, (u(0) - half_b * u(1)) / s);
  }
  [[nodiscard]] std::expected<void, Error> validate(const char* who) const {
    if (!detail::positive_finite(track_width_m) || !detail::positive_finite(wheel_radius_m) ||
        !detail::positive_finite(wheel_speed_max_radps)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "%s: track width = %g m, wheel radius = %g m, wheel speed max = %g rad/s; all must be "
          "finite and > 0",
          who, track_width_m, wheel_radius_m, wheel_speed_max_radps));
    }
    return {};
  }
};

// Exact diamond, G = max(|w_R|, |w_L|)/s − 1. Not C¹: use it to check commands, not to control.
template <int N_>
struct WheelSpeedDiamond {
  static constexpr int N = N_;
  static constexpr int M = 2;
  DifferentialDriveGeometry geometry;

  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<2>& u) const {
    return geometry.normalized_wheel_speeds(u).cwiseAbs().maxCoeff() - 1.0;
  }
};

template <int N_>
struct WheelSpeedConstraint {
  static constexpr int N = N_;
  static constexpr int M = 2;
  DifferentialDriveGeometry geometry;
  double p = 16.0;

  [[nodiscard]] static std::expected<WheelSpeedConstraint, Error> make(
      const DifferentialDriveGeometry& geometry, double p = 16.0) {
    if (auto valid = geometry.validate("wheel speed constraint"); !valid) {
      return std::unexpected(valid.error());
    }
    if (!(p >= 2.0) || !(p <= 64.0)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "wheel speed constraint: p = %g; use 2 <= p <= 64 (larger p is closer to the diamond "
          "but flatter, which slows the generic solver and amplifies rounding)",
          p));
    }
    return WheelSpeedConstraint{geometry, p};
  }

  // ‖z‖_p computed as m (Σ (|z_i|/m)^p)^(1/p), m = max |z_i|: no overflow for any finite z.
  [[nodiscard]] double p_norm(const Vec<2>& z) const {
    const double m = z.cwiseAbs().maxCoeff();
    if (!(m > 0.0) || !std::isfinite(m)) {
      return m;  // 0, inf or NaN
    }
    const double sum = std::pow(std::abs(z(0)) / m, p) + std::pow(std::abs(z(1)) / m, p);
    return m * std::pow(sum, 1.0 / p);
  }

  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<2>& u) const {
    return p_norm(geometry.normalized_wheel_speeds(u)) - 1.0;
  }

  // ∂G/∂u = Aᵀ ∂‖z‖_p/∂z / s with z = A u/s, A = [1 b/2; 1 −b/2],
  // ∂‖z‖_p/∂z_i = sign(z_i) (|z_i|/‖z‖_p)^(p−1).
  [[nodiscard]] Vec<2> grad_u(const Vec<N>& /*x*/, const Vec<2>& u) const {
    const Vec<2> z = geometry.normalized_wheel_speeds(u);
    const Vec<2> dz = grad_z(z);
    return chain(dz);
  }

  // ∂²‖z‖_p/∂z_i∂z_j = (p − 1)/‖z‖_p (δ_ij (|z_i|/‖z‖_p)^(p−2) − g_i g_j), then Aᵀ H A / s².
  [[nodiscard]] Mat<2, 2> hessian_u(const Vec<N>& /*x*/, const Vec<2>& u) const {
    const Vec<2> z = geometry.normalized_wheel_speeds(u);
    const double n = p_norm(z);
    if (!(n > 0.0) || !std::isfinite(n)) {
      return Mat<2, 2>::Zero();
    }
    const Vec<2> g = grad_z(z);
    Mat<2, 2> hz = -g * g.transpose();
    for (int i = 0; i < 2; ++i) {
      hz(i, i) += std::pow(std::abs(z(i)) / n, p - 2.0);
    }
    hz *= (p - 1.0) / n;
    const Mat<2, 2> a = a_over_s();
    return a.transpose() * hz * a;
  }

  // argmin c·u: with u = s A⁻¹ z, c·u = s d·z, d = A⁻ᵀc, and argmin_{‖z‖_p<=1} d·z is
  // z_i = −sign(d_i) |d_i|^(q−1)/‖d‖_q^(q−1), q = p/(p − 1) (Hölder equality).
  [[nodiscard]] Vec<2> minimize_linear(const Vec<N>& /*x*/, const Vec<2>& c) const {
    const double b = geometry.track_width_m;
    Vec<2> d(0.5 * c(0) + c(1) / b, 0.5 * c(0) - c(1) / b);
    const double m = d.cwiseAbs().maxCoeff();
    if (!(m > 0.0) || !std::isfinite(m)) {
      return Vec<2>::Zero();
    }
    d /= m;
    const double q = p / (p - 1.0);
    const double dq = std::pow(std::pow(std::abs(d(0)), q) + std::pow(std::abs(d(1)), q), 1.0 / q);
    Vec<2> z;
    for (int i = 0; i < 2; ++i) {
      z(i) = -std::copysign(std::pow(std::abs(d(i)) / dq, q - 1.0), d(i));
    }
    const double s = geometry.rim_speed_max_mps();
    return Vec<2>(s * 0.5 * (z(0) + z(1)), s * (z(0) - z(1)) / b);
  }

 private:
  [[nodiscard]] Vec<2> grad_z(const Vec<2>& z) const {
    const double n = p_norm(z);
    if (!(n > 0.0) || !std::isfinite(n)) {
      return Vec<2>::Zero();
    }
    Vec<2> g;
    for (int i = 0; i < 2; ++i) {
      g(i) = std::copysign(std::pow(std::abs(z(i)) / n, p - 1.0), z(i));
    }
    return g;
  }
  [[nodiscard]] Mat<2, 2> a_over_s() const {
    const double s = geometry.rim_speed_max_mps();
    const double half_b = 0.5 * geometry.track_width_m;
    Mat<2, 2> a;
    a << 1.0 / s, half_b / s, 1.0 / s, -half_b / s;
    return a;
  }
  [[nodiscard]] Vec<2> chain(const Vec<2>& dz) const { return a_over_s().transpose() * dz; }
};

}  // namespace tclf
