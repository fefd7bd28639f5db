#pragma once
// Classical fourth-order Runge–Kutta step with the input held constant over the step
// (zero-order hold, as a sampled controller applies it).
#include "tclf/core/system.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

template <InputAffineSystem S>
[[nodiscard]] Vec<S::N> rk4_step(const S& sys, const Vec<S::N>& x, const Vec<S::M>& u,
                                 double dt_s) {
  const Vec<S::N> k1 = state_derivative(sys, x, u);
  const Vec<S::N> k2 = state_derivative(sys, Vec<S::N>(x + (0.5 * dt_s) * k1), u);
  const Vec<S::N> k3 = state_derivative(sys, Vec<S::N>(x + (0.5 * dt_s) * k2), u);
  const Vec<S::N> k4 = state_derivative(sys, Vec<S::N>(x + dt_s * k3), u);
  return x + (dt_s / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
}

}  // namespace tclf
