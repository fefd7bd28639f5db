#include "tclf/core/trajectories/waypoint_spline.hpp"

#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <numbers>

#include "tclf/core/trajectories/flatness.hpp"

namespace tclf {
namespace {

using Knots = std::array<double, WaypointSplineTrajectory::kMaxWaypoints>;

// Knot unknowns of the quintic spline through (t_i, v_i): s_i = p̈(t_i) and q_i = p⁗(t_i). On
// [t_i, t_i + h] with w = τ/h, w̄ = 1 − w, p⁗ is linear in τ, p̈ is the cubic with p̈(0) = s_i,
// p̈(h) = s_{i+1}, and
//   p = v_i w̄ + v_{i+1} w + h²/6 [s_i (w̄³ − w̄) + s_{i+1} (w³ − w)]
//       + h⁴/360 [q_i (3w̄⁵ − 10w̄³ + 7w̄) + q_{i+1} (3w⁵ − 10w³ + 7w)],
// so p, p̈ and p⁗ are continuous by construction. At each interior knot, continuity of ṗ and p⃛
// gives two equations in (s, q) of the neighbouring knots; at the ends s = 0 and p⃛ = 0. That is a
// block-tridiagonal system in z_i = (s_i, q_i) (2×2 blocks), solved by block Thomas elimination
// (block LU, Golub & Van Loan, Matrix Computations, 4th ed., Sec. 4.5.1). make() checks the
// continuity it produced afterwards, so a badly conditioned solve is rejected, not used.
struct KnotDerivatives {
  Knots s{};  // p̈ at the knots
  Knots q{};  // p⁗ at the knots
};

bool quintic_knot_derivatives(const Knots& t, const Knots& v, std::size_t n, KnotDerivatives& out) {
  using Mat2 = Mat<2, 2>;
  using Vec2 = Vec<2>;
  std::array<Mat2, WaypointSplineTrajectory::kMaxWaypoints> c_prime{};  // B'_i⁻¹ C_i
  std::array<Vec2, WaypointSplineTrajectory::kMaxWaypoints> r_prime{};  // B'_i⁻¹ r'_i
  for (std::size_t i = 0; i < n; ++i) {
    // Row 0 of knot i: ṗ continuity (or s = 0 at an end); row 1: p⃛ continuity (or p⃛ = 0).
    Mat2 a = Mat2::Zero();  // coefficients of z_{i−1}
    Mat2 b = Mat2::Zero();  // of z_i
    Mat2 c = Mat2::Zero();  // of z_{i+1}
    Vec2 r = Vec2::Zero();
    const bool has_left = i > 0;
    const bool has_right = i + 1 < n;
    const double h0 = has_left ? t[i] - t[i - 1] : 0.0;
    const double h1 = has_right ? t[i + 1] - t[i] : 0.0;
    if (has_left && has_right) {
      const double d0 = (v[i] - v[i - 1]) / h0;
      const double d1 = (v[i + 1] - v[i]) / h1;
      a(0, 0) = h0 / 6.0;
      a(0, 1) = -7.0 * h0 * h0 * h0 / 360.0;
      b(0, 0) = (h0 + h1) / 3.0;
      b(0, 1) = -8.0 * (h0 * h0 * h0 + h1 * h1 * h1) / 360.0;
      c(0, 0) = h1 / 6.0;
      c(0, 1) = -7.0 * h1 * h1 * h1 / 360.0;
      r(0) = d1 - d0;
    } else {
      b(0, 0) = 1.0;  // s = 0: p̈ = 0 at the ends
    }
    // p⃛(t_i⁻) = (s_i − s_{i−1})/h0 + h0 (q_{i−1} + 2 q_i)/6,
    // p⃛(t_i⁺) = (s_{i+1} − s_i)/h1 − h1 (2 q_i + q_{i+1})/6; equal inside, each 0 at an end.
    if (has_left) {
      a(1, 0) = -1.0 / h0;
      a(1, 1) = h0 / 6.0;
      b(1, 0) += 1.0 / h0;
      b(1, 1) += h0 / 3.0;
    }
    if (has_right) {
      c(1, 0) = -1.0 / h1;
      c(1, 1) = h1 / 6.0;
      b(1, 0) += 1.0 / h1;
      b(1, 1) += h1 / 3.0;
    }
    if (has_left) {
      b -= a * c_prime[i - 1];
      r -= a * r_prime[i - 1];
    }
    const double det = b.determinant();
    if (!std::isfinite(det) || std::abs(det) < 1e-300) return false;
    const Mat2 b_inv = b.inverse();
    c_prime[i] = b_inv * c;
    r_prime[i] = b_inv * r;
  }
  Vec2 z = r_prime[n - 1];
  out.s[n - 1] = z(0);
  out.q[n - 1] = z(1);
  for (std::size_t i = n - 1; i-- > 0;) {
    z = r_prime[i] - c_prime[i] * z;
    out.s[i] = z(0);
    out.q[i] = z(1);
  }
  return true;
}

}  // namespace

std::expected<WaypointSplineTrajectory, Error> WaypointSplineTrajectory::make(
    std::span<const Waypoint> waypoints) {
  const std::size_t n = waypoints.size();
  if (n < 2 || n > kMaxWaypoints) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "a waypoint spline needs 2 to %zu waypoints, got %zu",
                                       kMaxWaypoints, n));
  }
  for (std::size_t i = 0; i < n; ++i) {
    const Waypoint& w = waypoints[i];
    if (!std::isfinite(w.t_s) || !std::isfinite(w.x_m) || !std::isfinite(w.y_m)) {
      return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                         "waypoint %zu is not finite: (t, x, y) = (%g, %g, %g)", i,
                                         w.t_s, w.x_m, w.y_m));
    }
    if (i > 0 && !(w.t_s > waypoints[i - 1].t_s)) {
      return std::unexpected(Error::make(
          ErrorCode::invalid_argument,
          "waypoint times must increase strictly: waypoint %zu at t = %.3f s follows t = %.3f s", i,
          w.t_s, waypoints[i - 1].t_s));
    }
  }
  if (waypoints[0].t_s != 0.0) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "the first waypoint must be at t = 0 s, got t = %.3f s",
                                       waypoints[0].t_s));
  }

  WaypointSplineTrajectory traj;
  traj.count_ = n;
  Knots xs{};
  Knots ys{};
  for (std::size_t i = 0; i < n; ++i) {
    traj.times_s_[i] = waypoints[i].t_s;
    xs[i] = waypoints[i].x_m;
    ys[i] = waypoints[i].y_m;
  }
  KnotDerivatives dx;
  KnotDerivatives dy;
  if (!quintic_knot_derivatives(traj.times_s_, xs, n, dx) ||
      !quintic_knot_derivatives(traj.times_s_, ys, n, dy)) {
    return std::unexpected(Error::make(ErrorCode::invalid_argument,
                                       "the quintic spline system is singular for these waypoint "
                                       "times; space the waypoints more evenly"));
  }
  // Power-basis coefficients from the derivatives at τ = 0 (see quintic_knot_derivatives).
  const auto coefficients = [](double v0, double v1, double s0, double s1, double q0, double q1,
                               double h) {
    Quintic c;
    c.a = v0;
    c.b = (v1 - v0) / h - h * (2.0 * s0 + s1) / 6.0 + h * h * h * (8.0 * q0 + 7.0 * q1) / 360.0;
    c.c = 0.5 * s0;
    c.d = ((s1 - s0) / h - h * (2.0 * q0 + q1) / 6.0) / 6.0;
    c.e = q0 / 24.0;
    c.f = (q1 - q0) / (120.0 * h);
    return c;
  };
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = traj.times_s_[i + 1] - traj.times_s_[i];
    traj.x_[i] = coefficients(xs[i], xs[i + 1], dx.s[i], dx.s[i + 1], dx.q[i], dx.q[i + 1], h);
    traj.y_[i] = coefficients(ys[i], ys[i + 1], dy.s[i], dy.s[i + 1], dy.q[i], dy.q[i + 1], h);
  }
  // The elimination has no pivoting across blocks: check that what it produced is C⁴ and
  // interpolates, relative to the size of each derivative.
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = traj.times_s_[i + 1] - traj.times_s_[i];
    for (const auto* poly : {&traj.x_[i], &traj.y_[i]}) {
      const double end =
          poly->a + h * (poly->b + h * (poly->c + h * (poly->d + h * (poly->e + h * poly->f))));
      const double target = poly == &traj.x_[i] ? xs[i + 1] : ys[i + 1];
      const double scale = 1.0 + std::abs(target) + std::abs(poly->a);
      bool ok = std::abs(end - target) <= 1e-9 * scale;
      if (i + 2 < n) {
        const Quintic& next = poly == &traj.x_[i] ? traj.x_[i + 1] : traj.y_[i + 1];
        const std::array<double, 4> left = {
            poly->b +
                h * (2.0 * poly->c + h * (3.0 * poly->d + h * (4.0 * poly->e + h * 5.0 * poly->f))),
            2.0 * poly->c + h * (6.0 * poly->d + h * (12.0 * poly->e + h * 20.0 * poly->f)),
            6.0 * poly->d + h * (24.0 * poly->e + h * 60.0 * poly->f),
            24.0 * poly->e + h * 120.0 * poly->f};
        const std::array<double, 4> right = {next.b, 2.0 * next.c, 6.0 * next.d, 24.0 * next.e};
        for (std::size_t k = 0; k < left.size(); ++k) {
          ok = ok && std::abs(left[k] - right[k]) <= 1e-7 * (1.0 + std::abs(left[k]));
        }
      }
      if (!ok) {
        return std::unexpected(Error::make(
            ErrorCode::invalid_argument,
            "the quintic spline is ill-conditioned at waypoint %zu (t = %.3f s); space the "
            "waypoints more evenly",
            i + 1, traj.times_s_[i + 1]));
      }
    }
  }
  traj.x_[n - 1].a = xs[n - 1];
  traj.y_[n - 1].a = ys[n - 1];

  // Unwrap the heading once, here: walk each segment in small steps, and check that inside a
  // segment the heading stays well within π of its value at the segment start (reference()
  // unwraps around that value).
  constexpr int kSamplesPerSegment = 64;
  constexpr double kMinSpeed_mps = 1e-6;
  constexpr double kMaxTurn_rad = 0.9 * std::numbers::pi;
  double heading = std::atan2(traj.velocity(0, 0.0)(1), traj.velocity(0, 0.0)(0));
  for (std::size_t i = 0; i + 1 < n; ++i) {
    traj.heading_rad_[i] = heading;
    const double h = traj.times_s_[i + 1] - traj.times_s_[i];
    for (int k = 0; k <= kSamplesPerSegment; ++k) {
      const double tau = h * static_cast<double>(k) / kSamplesPerSegment;
      const Vec<2> v = traj.velocity(i, tau);
      if (v.norm() < kMinSpeed_mps) {
        return std::unexpected(Error::make(
            ErrorCode::invalid_argument,
            "the spline stops (speed %.2g m/s) at t = %.2f s, where its heading is undefined; "
            "move or retime the waypoints around it",
            v.norm(), traj.times_s_[i] + tau));
      }
      heading = heading_around(v, heading);
      if (std::abs(heading - traj.heading_rad_[i]) > kMaxTurn_rad) {
        return std::unexpected(Error::make(
            ErrorCode::invalid_argument,
            "the spline turns by more than 160 deg between waypoints %zu and %zu (t = %.2f s to "
            "%.2f s); add a waypoint in between",
            i, i + 1, traj.times_s_[i], traj.times_s_[i + 1]));
      }
    }
  }
  traj.heading_rad_[n - 1] = heading;
  return traj;
}

std::size_t WaypointSplineTrajectory::segment(double t_s) const {
  // Index i of the segment [t_i, t_{i+1}] holding t_s, clamped to the first and last segments.
  const auto* const first = times_s_.data() + 1;
  const auto* const last = times_s_.data() + count_ - 1;
  return static_cast<std::size_t>(std::upper_bound(first, last, t_s) - first);
}

Vec<2> WaypointSplineTrajectory::velocity(std::size_t seg, double tau_s) const {
  const auto d1 = [tau_s](const Quintic& p) {
    return p.b +
           tau_s * (2.0 * p.c + tau_s * (3.0 * p.d + tau_s * (4.0 * p.e + tau_s * 5.0 * p.f)));
  };
  return {d1(x_[seg]), d1(y_[seg])};
}

Reference<3, 2> WaypointSplineTrajectory::reference(double t_s) const {
  FlatOutputs flat;
  const double t_end = duration_s();
  if (t_s < 0.0 || t_s > t_end) {
    // Straight-line continuation at the end velocity (p̈ = p⃛ = 0 there by the end conditions).
    const bool before = t_s < 0.0;
    const std::size_t seg = before ? 0 : count_ - 2;
    const double tau_end = before ? 0.0 : t_end - times_s_[seg];
    const Vec<2> v = velocity(seg, tau_end);
    const double t_edge = before ? 0.0 : t_end;
    const std::size_t knot = before ? 0 : count_ - 1;
    flat.p << x_[knot].a + v(0) * (t_s - t_edge), y_[knot].a + v(1) * (t_s - t_edge);
    flat.p_dot = v;
    return reference_from_flat_outputs(flat, heading_around(v, heading_rad_[knot]));
  }
  const std::size_t seg = segment(t_s);
  const double tau = t_s - times_s_[seg];
  const auto d0 = [tau](const Quintic& p) {
    return p.a + tau * (p.b + tau * (p.c + tau * (p.d + tau * (p.e + tau * p.f))));
  };
  const auto d2 = [tau](const Quintic& p) {
    return 2.0 * p.c + tau * (6.0 * p.d + tau * (12.0 * p.e + tau * 20.0 * p.f));
  };
  const auto d3 = [tau](const Quintic& p) {
    return 6.0 * p.d + tau * (24.0 * p.e + tau * 60.0 * p.f);
  };
  flat.p << d0(x_[seg]), d0(y_[seg]);
  flat.p_dot = velocity(seg, tau);
  flat.p_ddot << d2(x_[seg]), d2(y_[seg]);
  flat.p_dddot << d3(x_[seg]), d3(y_[seg]);
  return reference_from_flat_outputs(flat, heading_around(flat.p_dot, heading_rad_[seg]));
}

}  // namespace tclf
