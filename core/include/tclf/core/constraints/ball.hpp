#pragma once
// Norm constraints. G is written as (fraction of the limit)² − 1: the same set as ‖u‖² − β² of
// (15)/(82) and (28)/(85), on the scale that Intersection expects of its members.
#include <cmath>
#include <expected>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

// ‖u‖ <= β (15)/(82).
template <int N_, int M_>
struct BallConstraint {
  static constexpr int N = N_;
  static constexpr int M = M_;
  double beta = 1.0;

  [[nodiscard]] static std::expected<BallConstraint, Error> make(double beta) {
    if (!(beta > 0.0) || !std::isfinite(beta)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument, "ball constraint: beta = %g, need a finite beta > 0", beta));
    }
    return BallConstraint{beta};
  }

  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<M>& u) const {
    return u.squaredNorm() / (beta * beta) - 1.0;  // (82), scaled by 1/β²
  }
  [[nodiscard]] Vec<M> grad_u(const Vec<N>& /*x*/, const Vec<M>& u) const {
    return (2.0 / (beta * beta)) * u;
  }
  [[nodiscard]] Mat<M, M> hessian_u(const Vec<N>& /*x*/, const Vec<M>& /*u*/) const {
    return (2.0 / (beta * beta)) * Mat<M, M>::Identity();
  }
  // argmin_{‖u‖<=β} c·u = −β c/‖c‖ (43)/(97).
  [[nodiscard]] Vec<M> minimize_linear(const Vec<N>& /*x*/, const Vec<M>& c) const {
    return -beta * detail::unit_direction(c);  // (43)
  }
};

// ‖u − center‖ <= β, the centre-shifted norm constraint (28)/(85). (H2) needs ‖center‖ < β.
template <int N_, int M_>
struct ShiftedBallConstraint {
  static constexpr int N = N_;
  static constexpr int M = M_;
  Vec<M> center = Vec<M>::Zero();
  double beta = 1.0;

  [[nodiscard]] static std::expected<ShiftedBallConstraint, Error> make(const Vec<M>& center,
                                                                        double beta) {
    if (!(beta > 0.0) || !std::isfinite(beta) || !center.allFinite()) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "shifted ball constraint: beta = %g, need a finite beta > 0 and a finite centre", beta));
    }
    if (!(center.norm() < beta)) {
      return std::unexpected(Error::make(ErrorCode::assumption_violated,
                                         "shifted ball constraint: |centre| = %g >= beta = %g, "
                                         "so u = 0 is not inside U (H2); move the centre inwards",
                                         center.norm(), beta));
    }
    return ShiftedBallConstraint{center, beta};
  }

  [[nodiscard]] double G(const Vec<N>& /*x*/, const Vec<M>& u) const {
    return (u - center).squaredNorm() / (beta * beta) - 1.0;  // (28)
  }
  [[nodiscard]] Vec<M> grad_u(const Vec<N>& /*x*/, const Vec<M>& u) const {
    return (2.0 / (beta * beta)) * (u - center);
  }
  [[nodiscard]] Mat<M, M> hessian_u(const Vec<N>& /*x*/, const Vec<M>& /*u*/) const {
    return (2.0 / (beta * beta)) * Mat<M, M>::Identity();
  }
  // argmin c·u = center − β c/‖c‖ (97) with u_r as the centre.
  [[nodiscard]] Vec<M> minimize_linear(const Vec<N>& /*x*/, const Vec<M>& c) const {
    return center - beta * detail::unit_direction(c);  // (97)
  }
};

}  // namespace tclf
