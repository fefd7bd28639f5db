#pragma once
// Tracking control Lyapunov function (Definition 1, Assumption 3). A TCLF type has
// `static constexpr int N, M`, `evaluate(t, e, ref)` returning V, ω1 = ∂V/∂t + L_f̃V (12) and
// L_g̃V (8) at one point, and the positive definite Q(e) of Assumption 3 (33).
#include <concepts>

#include "tclf/core/error_system.hpp"
#include "tclf/core/reference.hpp"
#include "tclf/core/system.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

template <int M>
struct TclfValues {
  double V = 0;                 // V(t, e)
  double omega1 = 0;            // ω1 = ∂V/∂t + L_f̃V (12)
  Vec<M> LgV = Vec<M>::Zero();  // L_g̃V = (∂V/∂e) g̃ (8), as a column
};

template <class T>
concept TrackingClf = requires(const T& v, double t, const Vec<T::N>& e,
                               const Reference<T::N, T::M>& ref) {
  requires T::N >
  0 && T::M > 0;
  { v.evaluate(t, e, ref) } -> std::same_as<TclfValues<T::M>>;
  { v.Q(e) } -> std::convertible_to<double>;
};

// V̇ along ė = f̃ + g̃ũ: V̇ = ω1 + L_g̃V·ũ (the objective of (36) plus the constant ω1).
template <int M>
[[nodiscard]] double V_dot(const TclfValues<M>& values, const Vec<M>& u_tilde) {
  return values.omega1 + values.LgV.dot(u_tilde);
}

// Builds TclfValues from the partial derivatives of V and the system maps, for TCLFs written by
// hand: ω1 = ∂V/∂t + (∂V/∂e) f̃ (12), L_g̃V = (∂V/∂e) g̃ (8). dV_de is the gradient (a column).
template <InputAffineSystem S>
[[nodiscard]] TclfValues<S::M> tclf_values_from_gradient(const S& sys,
                                                         const Reference<S::N, S::M>& ref,
                                                         const Vec<S::N>& e, double V, double dV_dt,
                                                         const Vec<S::N>& dV_de) {
  TclfValues<S::M> out;
  out.V = V;
  out.omega1 = dV_dt + dV_de.dot(f_tilde(sys, ref, e));  // (12)
  out.LgV = g_tilde(sys, ref, e).transpose() * dV_de;    // (8)
  return out;
}

}  // namespace tclf
