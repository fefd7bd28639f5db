#pragma once
// Time-varying error system ė = f̃(t,e) + g̃(t,e) ũ (3) with e = x − x_d, ũ = u − u_r.
// The time dependence enters only through the reference (x_d(t), u_r(t)).
#include "tclf/core/reference.hpp"
#include "tclf/core/system.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

// f̃(t,e) = f(e + x_d) − f(x_d) + [g(e + x_d) − g(x_d)] u_r (4).
template <InputAffineSystem S>
[[nodiscard]] Vec<S::N> f_tilde(const S& sys, const Reference<S::N, S::M>& ref,
                                const Vec<S::N>& e) {
  const Vec<S::N> x = e + ref.x_d;
  return sys.f(x) - sys.f(ref.x_d) + (sys.g(x) - sys.g(ref.x_d)) * ref.u_r;  // (4)
}

// g̃(t,e) = g(e + x_d) (5).
template <InputAffineSystem S>
[[nodiscard]] Mat<S::N, S::M> g_tilde(const S& sys, const Reference<S::N, S::M>& ref,
                                      const Vec<S::N>& e) {
  return sys.g(e + ref.x_d);  // (5)
}

// Tracking error e = x − x_d.
template <int N, int M>
[[nodiscard]] Vec<N> tracking_error(const Vec<N>& x, const Reference<N, M>& ref) {
  return x - ref.x_d;
}

}  // namespace tclf
