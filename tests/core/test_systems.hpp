#pragma once
// Small systems and TCLFs for the core tests.
#include <cmath>
#include <random>

#include "tclf/core/all.hpp"

namespace tclf::testing {

// ẋ = a x + u in R^K: unstable drift (a > 0), full actuation. With V = ½‖e‖²,
// f̃ = a e, so ω1 = a‖e‖² and L_g̃V = e. Q = q‖e‖².
template <int K>
struct DriftIntegrator {
  static constexpr int N = K;
  static constexpr int M = K;
  double a = 0.5;
  [[nodiscard]] Vec<K> f(const Vec<K>& x) const { return a * x; }
  [[nodiscard]] Mat<K, K> g(const Vec<K>& /*x*/) const { return Mat<K, K>::Identity(); }
};

template <int K>
struct HalfSquareTclf {
  static constexpr int N = K;
  static constexpr int M = K;
  DriftIntegrator<K> sys;
  double q = 0.1;
  [[nodiscard]] TclfValues<K> evaluate(double /*t_s*/, const Vec<K>& e,
                                       const Reference<K, K>& ref) const {
    return tclf_values_from_gradient(sys, ref, e, 0.5 * e.squaredNorm(), 0.0, e);
  }
  [[nodiscard]] double Q(const Vec<K>& e) const { return q * e.squaredNorm(); }
};

// A reference state at one instant that satisfies (2): ẋ_d = a x_d + u_r.
template <int K>
Reference<K, K> make_reference(const DriftIntegrator<K>& sys, const Vec<K>& x_d,
                               const Vec<K>& u_r) {
  Reference<K, K> ref;
  ref.x_d = x_d;
  ref.u_r = u_r;
  ref.x_d_dot = sys.f(x_d) + u_r;
  ref.x_d_ddot = sys.a * ref.x_d_dot;
  return ref;
}

// An ellipsoid in R^3 without a closed form (exercises the generic solver).
struct Ellipsoid3 {
  static constexpr int N = 3;
  static constexpr int M = 3;
  Vec<3> center = Vec<3>(0.2, -0.1, 0.05);
  Vec<3> semi_axes = Vec<3>(1.0, 0.5, 2.0);
  [[nodiscard]] double G(const Vec<3>& /*x*/, const Vec<3>& u) const {
    return (u - center).cwiseQuotient(semi_axes).squaredNorm() - 1.0;
  }
  [[nodiscard]] Vec<3> grad_u(const Vec<3>& /*x*/, const Vec<3>& u) const {
    return 2.0 * (u - center).cwiseQuotient(semi_axes.cwiseProduct(semi_axes));
  }
  [[nodiscard]] Mat<3, 3> hessian_u(const Vec<3>& /*x*/, const Vec<3>& /*u*/) const {
    return Vec<3>(2.0 * semi_axes.cwiseProduct(semi_axes).cwiseInverse()).asDiagonal();
  }
};

template <int K>
Vec<K> random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> normal;
  Vec<K> v;
  do {
    for (int i = 0; i < K; ++i) {
      v(i) = normal(rng);
    }
  } while (v.norm() < 1e-6);
  return v.normalized();
}

// Largest admissible point on the ray anchor + r·dir (bisection, feasible end).
template <class C>
Vec<C::M> radial_boundary(const C& c, const Vec<C::N>& x, const Vec<C::M>& anchor,
                          const Vec<C::M>& dir) {
  double lo = 0.0;
  double hi = 1.0;
  while (c.G(x, Vec<C::M>(anchor + hi * dir)) <= 0.0) {
    lo = hi;
    hi *= 2.0;
  }
  Vec<C::M> best = anchor + lo * dir;
  for (int i = 0; i < 200 && hi - lo > 1e-13 * hi; ++i) {
    const double mid = 0.5 * (lo + hi);
    const Vec<C::M> u = anchor + mid * dir;
    if (c.G(x, u) <= 0.0) {
      lo = mid;
      best = u;
    } else {
      hi = mid;
    }
  }
  return best;
}

// A random point strictly inside U(x): a random fraction (<= max_fraction) of the way from 0 to
// the boundary in a random direction.
template <class C>
Vec<C::M> random_interior(const C& c, const Vec<C::N>& x, std::mt19937_64& rng,
                          double max_fraction = 0.9) {
  std::uniform_real_distribution<double> fraction(0.0, max_fraction);
  const Vec<C::M> edge = radial_boundary(c, x, Vec<C::M>::Zero(), random_unit<C::M>(rng));
  return fraction(rng) * edge;
}

}  // namespace tclf::testing
