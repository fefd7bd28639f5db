#pragma once
// Minimizing input (Definition 3): k̄ = argmin_{ũ in Ũ(t,e)} L_g̃V·ũ (36), k̄ = 0 where L_g̃V = 0.
// Equivalently u* = argmin_{u in U(x)} L_g̃V·u and k̄ = u* − u_r. By Lemma 5 and Proposition 1,
// u* is the unique point on the boundary of U(x) where the KKT conditions (40)–(41) hold:
//   c + λ ∇G(u) = 0,  G(u) = 0,  λ > 0      (c = L_g̃V).
//
// minimizing_input() uses the constraint's closed form when it has one (minimize_linear), else
// minimizing_input_generic(): Newton's method on the KKT system, started from the boundary point
// on the ray u_r − t c, each Newton point re-projected radially onto the boundary (from u_r, which
// is interior by Assumption 2 / Lemma 1 (H2')), with the objective c·u as merit function. The
// number of iterations, line-search steps and boundary searches is bounded, so is the worst-case
// time.
//
// Whatever happens (closed form or not, converged or not), the result satisfies
// G(x, u_r + k̄) <= 0 exactly as computed in double: a last bisection along the ray from ũ = 0
// keeps the admissible end. (When u_r itself is outside U, against Assumption 2, the ray starts
// at u = 0, inside U by (H2).)
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <string_view>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

enum class SolverStatus : std::uint8_t {
  closed_form,     // the constraint's minimize_linear was used
  converged,       // KKT residual <= tolerance
  max_iterations,  // iteration bound hit (result is admissible, maybe not optimal)
  zero_gradient,   // L_g̃V = 0 (or not finite): k̄ = 0 by Definition 3
};

[[nodiscard]] std::string_view to_string(SolverStatus status);

// Worst case per call: max_iterations × 2 directions × line_search_steps boundary searches of at
// most ray_iterations + 64 evaluations of G. Typical: 3–12 iterations, one search each.
struct SolverOptions {
  int max_iterations = 30;         // Newton iterations on the KKT system
  double kkt_tolerance = 1e-12;    // on ‖ĉ + λ∇G(u)‖ with ĉ = c/‖c‖
  int line_search_steps = 16;      // step halvings per direction and iteration
  int ray_iterations = 80;         // root-finding steps per boundary search
  double fd_relative_step = 1e-5;  // Hessian by central differences of grad_u
};

template <int M>
struct MinimizingInput {
  Vec<M> k_bar = Vec<M>::Zero();
  SolverStatus status = SolverStatus::zero_gradient;
  int iterations = 0;
  double kkt_residual = 0.0;  // ‖ĉ + λ∇G(u_r + k̄)‖, λ = max(0, −ĉ·∇G/‖∇G‖²)
};

namespace detail {

template <int M>
struct RayBoundary {
  Vec<M> u;  // anchor + t·dir with G(x, u) <= 0 (the admissible end of the bracket)
  double t;
  bool bounded;  // false: no boundary found within 2^64 of the first guess (H3 violated)
};

// Boundary of U(x) on the ray anchor + t·dir, t > 0, for an anchor with G < 0. Along the ray G is
// convex with G(0) < 0, so there is one crossing. Bracket it by doubling, then Illinois false
// position (bisection when the interpolant leaves the bracket or G is NaN).
template <ConvexConstraint C>
[[nodiscard]] RayBoundary<C::M> boundary_on_ray(const C& con, const Vec<C::N>& x,
                                                const Vec<C::M>& anchor, const Vec<C::M>& dir,
                                                double t_guess, int max_iterations) {
  double t_lo = 0.0;
  Vec<C::M> u_lo = anchor;
  double g_lo = con.G(x, anchor);
  double t_hi = (t_guess > 0.0 && std::isfinite(t_guess)) ? t_guess : 1.0;
  Vec<C::M> u_hi = anchor + t_hi * dir;
  double g_hi = con.G(x, u_hi);
  for (int expansions = 0; g_hi <= 0.0 && expansions < 64; ++expansions) {
    t_lo = t_hi;
    u_lo = u_hi;
    g_lo = g_hi;
    t_hi *= 2.0;
    u_hi = anchor + t_hi * dir;
    g_hi = con.G(x, u_hi);
  }
  if (g_hi <= 0.0) {
    return {u_hi, t_hi, false};
  }
  int kept = 0;  // −1: the last two steps replaced lo, +1: replaced hi (Illinois bookkeeping)
  for (int i = 0; i < max_iterations && g_lo != 0.0; ++i) {
    double t = 0.5 * (t_lo + t_hi);
    if (std::isfinite(g_hi) && g_lo < 0.0) {
      const double interpolated = t_lo - g_lo * (t_hi - t_lo) / (g_hi - g_lo);
      if (interpolated > t_lo && interpolated < t_hi) {
        t = interpolated;
      }
    }
    if (!(t > t_lo && t < t_hi)) {
      break;  // bracket at machine resolution
    }
    const Vec<C::M> u = anchor + t * dir;
    const double g = con.G(x, u);
    if (g <= 0.0) {
      t_lo = t;
      u_lo = u;
      g_lo = g;
      if (kept == -1) {
        g_hi *= 0.5;
      }
      kept = -1;
    } else {
      t_hi = t;
      g_hi = g;
      if (kept == 1) {
        g_lo *= 0.5;
      }
      kept = 1;
    }
    if (t_hi - t_lo <= 4.0 * std::numeric_limits<double>::epsilon() * t_hi) {
      break;
    }
  }
  return {u_lo, t_lo, true};
}

template <ConvexConstraint C>
[[nodiscard]] Mat<C::M, C::M> hessian_u(const C& con, const Vec<C::N>& x, const Vec<C::M>& u,
                                        double scale, double relative_step) {
  if constexpr (HasAnalyticHessian<C>) {
    (void)scale;
    (void)relative_step;
    return con.hessian_u(x, u);
  } else {
    Mat<C::M, C::M> h;
    for (int j = 0; j < C::M; ++j) {
      const double step = relative_step * std::max(scale, std::abs(u(j)));
      Vec<C::M> up = u;
      Vec<C::M> down = u;
      up(j) += step;
      down(j) -= step;
      h.col(j) = (con.grad_u(x, up) - con.grad_u(x, down)) / (up(j) - down(j));
    }
    return 0.5 * (h + h.transpose());
  }
}

// ‖ĉ + λ∇G‖ with the least-squares multiplier, clipped to λ >= 0 (41).
template <ConvexConstraint C>
[[nodiscard]] double kkt_residual(const C& con, const Vec<C::N>& x, const Vec<C::M>& u,
                                  const Vec<C::M>& c_unit, double& lambda, Vec<C::M>& grad) {
  grad = con.grad_u(x, u);
  const double gg = grad.squaredNorm();
  if (!(gg > 0.0) || !std::isfinite(gg)) {
    lambda = 0.0;
    return 1.0;
  }
  lambda = std::max(0.0, -c_unit.dot(grad) / gg);
  return (c_unit + lambda * grad).norm();  // (40)
}

// k̄ with G(x, u_r + k̄) <= 0 as computed: k̄ itself if admissible, else the admissible end of a
// bisection along ũ = s k̄ from ũ = 0 (or along u = s (u_r + k̄) from u = 0 if u_r is outside).
template <ConvexConstraint C>
[[nodiscard]] Vec<C::M> admissible_k_bar(const C& con, const Vec<C::N>& x, const Vec<C::M>& u_r,
                                         const Vec<C::M>& k_bar) {
  if (satisfies(con, x, Vec<C::M>(u_r + k_bar))) {
    return k_bar;
  }
  const bool from_u_r = satisfies(con, x, u_r);
  const Vec<C::M> u_end = u_r + k_bar;
  auto candidate = [&](double s) -> Vec<C::M> {
    return from_u_r ? Vec<C::M>(s * k_bar) : Vec<C::M>(s * u_end - u_r);
  };
  Vec<C::M> best = candidate(0.0);  // ũ = 0, or u_r + (−u_r) = 0 exactly
  double lo = 0.0;
  double hi = 1.0;
  for (int i = 0; i < 64; ++i) {
    const double mid = 0.5 * (lo + hi);
    if (!(mid > lo && mid < hi)) {
      break;
    }
    const Vec<C::M> k = candidate(mid);
    if (satisfies(con, x, Vec<C::M>(u_r + k))) {
      lo = mid;
      best = k;
    } else {
      hi = mid;
    }
  }
  return best;
}

template <int M>
[[nodiscard]] bool is_zero_or_bad(const Vec<M>& LgV) {
  return !LgV.allFinite() || (LgV.array() == 0.0).all();
}

}  // namespace detail

// The generic KKT solver, usable for any constraint (also ones with a closed form, for checking).
template <ConvexConstraint C>
[[nodiscard]] MinimizingInput<C::M> minimizing_input_generic(const C& con, const Vec<C::N>& x,
                                                             const Vec<C::M>& u_r,
                                                             const Vec<C::M>& LgV,
                                                             const SolverOptions& options = {}) {
  constexpr int M = C::M;
  MinimizingInput<M> out;
  if (detail::is_zero_or_bad(LgV)) {
    out.kkt_residual = LgV.allFinite() ? 0.0 : std::numeric_limits<double>::infinity();
    return out;  // Definition 3: k̄ = 0 where L_g̃V = 0
  }
  const Vec<M> c = detail::unit_direction(LgV);  // same minimiser, scale-free residual
  out.status = SolverStatus::max_iterations;

  Vec<M> anchor;
  if (static_cast<double>(con.G(x, u_r)) < 0.0) {
    anchor = u_r;  // ũ = 0, interior by Lemma 1 (H2')
  } else if (static_cast<double>(con.G(x, Vec<M>::Zero())) < 0.0) {
    anchor = Vec<M>::Zero();  // Assumption 2 fails; u = 0 is interior by (H2)
  } else {
    out.k_bar = -u_r;  // no interior point known: command u = 0 (stop)
    out.kkt_residual = std::numeric_limits<double>::infinity();
    return out;
  }

  // Start: the boundary point on the ray anchor − t ĉ, the optimum if U were a ball around it.
  auto start = detail::boundary_on_ray(con, x, anchor, Vec<M>(-c), 1.0, options.ray_iterations);
  Vec<M> u = start.u;
  const double scale = std::max(start.t, std::numeric_limits<double>::min());
  double lambda = 0.0;
  Vec<M> grad;
  double residual = detail::kkt_residual(con, x, u, c, lambda, grad);

  int iteration = 0;
  while (start.bounded && residual > options.kkt_tolerance && iteration < options.max_iterations) {
    ++iteration;
    // Newton step on [ĉ + λ∇G; G] = 0: [λH ∇G; ∇Gᵀ 0] [du; dλ] = −[ĉ + λ∇G; G].
    Mat<M + 1, M + 1> kkt = Mat<M + 1, M + 1>::Zero();
    kkt.template topLeftCorner<M, M>() =
        lambda * detail::hessian_u(con, x, u, scale, options.fd_relative_step);
    kkt.template topRightCorner<M, 1>() = grad;
    kkt.template bottomLeftCorner<1, M>() = grad.transpose();
    Vec<M + 1> rhs;
    rhs.template head<M>() = -(c + lambda * grad);
    rhs(M) = -static_cast<double>(con.G(x, u));
    // No rank cut-off: on nearly flat parts of the boundary (large p-norms, log-sum-exp faces)
    // λH is tiny along the face and the Newton step must be long, not truncated to zero.
    Eigen::FullPivLU<Mat<M + 1, M + 1>> lu(kkt);
    lu.setThreshold(0.0);
    const Vec<M + 1> step = lu.solve(rhs);
    Vec<M> du = step.template head<M>();
    const Vec<M> tangent = -(c + lambda * grad);  // the descent direction along the boundary
    const double tangent_norm = tangent.norm();
    const Vec<M> tangential =
        tangent_norm > 0.0 ? Vec<M>(tangent * ((u - anchor).norm() / tangent_norm)) : tangent;
    if (!du.allFinite() || !(du.norm() > 0.0)) {
      du = tangential;
    }
    // Trust region: cap the step at the distance to the anchor before the line search.
    const double max_step = (u - anchor).norm();
    const double du_norm = du.norm();
    if (du_norm > max_step && max_step > 0.0) {
      du *= max_step / du_norm;
    }

    // Merit: the objective ĉ·u over boundary points (radial re-projection keeps G <= 0). A trial
    // must also keep λ > 0 (41): a long step can land on the far side of the boundary, where the
    // objective can be lower than here but ∇G points along ĉ. If the Newton direction fails, the
    // tangential descent direction −(ĉ + λ∇G) is tried.
    const double merit = c.dot(u);
    const double noise =
        16.0 * std::numeric_limits<double>::epsilon() * (std::abs(merit) + (u - anchor).norm());
    bool accepted = false;
    for (int attempt = 0; attempt < 2 && !accepted; ++attempt) {
      const Vec<M> direction = attempt == 0 ? du : tangential;
      double alpha = 1.0;
      for (int ls = 0; ls < options.line_search_steps && !accepted; ++ls, alpha *= 0.5) {
        const Vec<M> ray = u + alpha * direction - anchor;
        const double length = ray.norm();
        if (!(length > 0.0) || !std::isfinite(length)) {
          continue;
        }
        const auto trial = detail::boundary_on_ray(con, x, anchor, Vec<M>(ray / length), length,
                                                   options.ray_iterations);
        double trial_lambda = 0.0;
        Vec<M> trial_grad;
        const double trial_residual =
            detail::kkt_residual(con, x, trial.u, c, trial_lambda, trial_grad);
        const double trial_merit = c.dot(trial.u);
        if (trial.bounded && trial_lambda > 0.0 &&
            (trial_merit < merit || (trial_merit <= merit + noise && trial_residual < residual))) {
          u = trial.u;
          lambda = trial_lambda;
          grad = trial_grad;
          residual = trial_residual;
          accepted = true;
        }
      }
    }
    if (!accepted) {
      break;  // no progress at rounding level: u is as good as double resolves
    }
  }

  out.iterations = iteration;
  out.kkt_residual = residual;
  out.status =
      residual <= options.kkt_tolerance ? SolverStatus::converged : SolverStatus::max_iterations;
  out.k_bar = detail::admissible_k_bar(con, x, u_r, Vec<M>(u - u_r));
  return out;
}

// Definition 3 (54): the closed form when the constraint has one, else the generic solver.
template <ConvexConstraint C>
[[nodiscard]] MinimizingInput<C::M> minimizing_input(const C& con, const Vec<C::N>& x,
                                                     const Vec<C::M>& u_r, const Vec<C::M>& LgV,
                                                     const SolverOptions& options = {}) {
  if constexpr (HasClosedFormMinimizer<C>) {
    MinimizingInput<C::M> out;
    if (detail::is_zero_or_bad(LgV)) {
      out.kkt_residual = LgV.allFinite() ? 0.0 : std::numeric_limits<double>::infinity();
      return out;
    }
    const Vec<C::M> u_star = con.minimize_linear(x, LgV);  // e.g. (43), (97)
    out.status = SolverStatus::closed_form;
    out.k_bar = detail::admissible_k_bar(con, x, u_r, Vec<C::M>(u_star - u_r));
    double lambda = 0.0;
    Vec<C::M> grad;
    out.kkt_residual = detail::kkt_residual(con, x, Vec<C::M>(u_r + out.k_bar),
                                            detail::unit_direction(LgV), lambda, grad);
    return out;
  } else {
    return minimizing_input_generic(con, x, u_r, LgV, options);
  }
}

}  // namespace tclf
