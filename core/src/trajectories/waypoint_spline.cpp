#include "tclf/core/trajectories/waypoint_spline.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

#include "tclf/core/trajectories/flatness.hpp"

namespace tclf {
namespace {

using Knots = std::array<double, WaypointSplineTrajectory::kMaxWaypoints>;

// Second derivatives m_i of the natural cubic spline through (t_i, v_i): m_0 = m_{n−1} = 0 and
// h_{i−1} m_{i−1} + 2 (h_{i−1} + h_i) m_i + h_i m_{i+1} = 6 (Δ_i − Δ_{i−1}), Thomas algorithm.
Knots natural_second_derivatives(const Knots& t, const Knots& v, std::size_t n) {
  Knots m{};
  Knots c_prime{};
  Knots d_prime{};
  for (std::size_t i = 1; i + 1 < n; ++i) {
    const double h0 = t[i] - t[i - 1];
    const double h1 = t[i + 1] - t[i];
    const double rhs = 6.0 * ((v[i + 1] - v[i]) / h1 - (v[i] - v[i - 1]) / h0);
    const double diag = 2.0 * (h0 + h1) - h0 * c_prime[i - 1];
    c_prime[i] = h1 / diag;
    d_prime[i] = (rhs - h0 * d_prime[i - 1]) / diag;
  }
  for (std::size_t i = n - 1; i-- > 1;) {
    m[i] = d_prime[i] - c_prime[i] * m[i + 1];
  }
  return m;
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
  const Knots mx = natural_second_derivatives(traj.times_s_, xs, n);
  const Knots my = natural_second_derivatives(traj.times_s_, ys, n);
  const auto coefficients = [](double v0, double v1, double m0, double m1, double h) {
    Cubic c;
    c.a = v0;
    c.b = (v1 - v0) / h - h * (2.0 * m0 + m1) / 6.0;
    c.c = 0.5 * m0;
    c.d = (m1 - m0) / (6.0 * h);
    return c;
  };
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double h = traj.times_s_[i + 1] - traj.times_s_[i];
    traj.x_[i] = coefficients(xs[i], xs[i + 1], mx[i], mx[i + 1], h);
    traj.y_[i] = coefficients(ys[i], ys[i + 1], my[i], my[i + 1], h);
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
  const Cubic& x = x_[seg];
  const Cubic& y = y_[seg];
  return {x.b + tau_s * (2.0 * x.c + 3.0 * x.d * tau_s),
          y.b + tau_s * (2.0 * y.c + 3.0 * y.d * tau_s)};
}

Reference<3, 2> WaypointSplineTrajectory::reference(double t_s) const {
  FlatOutputs flat;
  const double t_end = duration_s();
  if (t_s < 0.0 || t_s > t_end) {
    // Straight-line continuation at the end velocity (p̈ = 0 there by the natural end condition).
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
  const Cubic& x = x_[seg];
  const Cubic& y = y_[seg];
  flat.p << x.a + tau * (x.b + tau * (x.c + tau * x.d)),
      y.a + tau * (y.b + tau * (y.c + tau * y.d));
  flat.p_dot = velocity(seg, tau);
  flat.p_ddot << 2.0 * x.c + 6.0 * x.d * tau, 2.0 * y.c + 6.0 * y.d * tau;
  flat.p_dddot << 6.0 * x.d, 6.0 * y.d;
  return reference_from_flat_outputs(flat, heading_around(flat.p_dot, heading_rad_[seg]));
}

}  // namespace tclf
