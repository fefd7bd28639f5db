#pragma once
// Reference (desired) trajectory of Assumption 1: x_d is C², u_r is C¹, and together they satisfy
// ẋ_d = f(x_d) + g(x_d) u_r (2).
#include <concepts>

#include "tclf/core/types.hpp"

namespace tclf {

template <int N, int M>
struct Reference {
  Vec<N> x_d = Vec<N>::Zero();       // desired state x_d(t)
  Vec<N> x_d_dot = Vec<N>::Zero();   // ẋ_d(t)
  Vec<N> x_d_ddot = Vec<N>::Zero();  // ẍ_d(t)
  Vec<M> u_r = Vec<M>::Zero();       // reference input u_r(t)
  Vec<M> u_r_dot = Vec<M>::Zero();   // u̇_r(t)
};

// A trajectory is anything that yields a Reference at time t [s].
template <class T, int N, int M>
concept Trajectory = requires(const T& traj, double t_s) {
  { traj.reference(t_s) } -> std::same_as<Reference<N, M>>;
  { traj.duration_s() } -> std::convertible_to<double>;
};

}  // namespace tclf
