#include "tclf/core/trajectories/runtime_trajectory.hpp"

#include <algorithm>
#include <cmath>
#include <initializer_list>
#include <numbers>
#include <utility>

#include "tclf/core/trajectories/flatness.hpp"

namespace tclf {
namespace {

using R = ReferenceReason;
using Refused = std::unexpected<ReferenceRefusal>;
using Geometry = RuntimeTrajectory::Geometry;

constexpr std::size_t kGridNodes = TimeLaw::kMaxKnots;  // law knots = grid nodes 0..n
constexpr double kGridStep_m = 0.05;                    // arc-length grid step aimed at
constexpr double kSubStep_m = 0.01;                     // RK4 step of the arc-length walk
constexpr double kCoincide_m = 1e-3;                    // closer consecutive points coincide
constexpr double kReversal_rad = 170.0 * std::numbers::pi / 180.0;

// 5-point Gauss–Legendre on [0, 1]: nodes and weights (Abramowitz & Stegun 25.4.30).
constexpr std::array<double, 5> kGaussX{0.046910077030668, 0.230765344947158, 0.5,
                                        0.769234655052842, 0.953089922969332};
constexpr std::array<double, 5> kGaussW{0.118463442528095, 0.239314335249683, 0.284444444444444,
                                        0.239314335249683, 0.118463442528095};

// --- The request's shape -------------------------------------------------------------------

std::expected<void, ReferenceRefusal> check_count(std::size_t n) {
  if (n == 0) return Refused(ReferenceRefusal::make(R::empty, "the request has no points"));
  if (n == 1) {
    return Refused(ReferenceRefusal::make(R::too_few_points,
                                          "the request has 1 point; a reference needs 2 or more"));
  }
  if (n > kMaxReferencePoints) {
    return Refused(ReferenceRefusal::make(R::too_many_points,
                                          "the request has %zu points; at most %zu fit: split it "
                                          "and append the rest",
                                          n, kMaxReferencePoints));
  }
  return {};
}

// Consecutive points apart (zero_length) and no reversal (reverses); xy(i) gives point i.
template <class Xy>
std::expected<void, ReferenceRefusal> check_polyline(std::size_t n, const Xy& xy) {
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const Vec<2> d = xy(i + 1) - xy(i);
    if (!(d.norm() >= kCoincide_m)) {
      return Refused(ReferenceRefusal::make(
          R::zero_length,
          "points %zu and %zu coincide (%.4f m apart): a reference never stops (v >= v_min); "
          "remove one of them",
          i, i + 1, d.norm()));
    }
    if (i == 0) continue;
    const Vec<2> before = xy(i) - xy(i - 1);
    const double turn = std::atan2(before(0) * d(1) - before(1) * d(0), before.dot(d));
    if (std::abs(turn) > kReversal_rad) {
      return Refused(ReferenceRefusal::make(
          R::reverses,
          "the path turns by %.0f deg at point %zu (more than 170 deg: it reverses on itself); "
          "the chair does not drive backwards: split it into two references",
          std::abs(turn) * 180.0 / std::numbers::pi, i));
    }
  }
  return {};
}

ReferenceRefusal from_spline(const SplineError& e) {
  switch (e.fault) {
    case SplineFault::stops:
      return ReferenceRefusal::make(R::speed_below_envelope, "%s", e.error.text.data());
    case SplineFault::turns_too_far:
      return ReferenceRefusal::make(R::turn_too_sharp, "%s", e.error.text.data());
    case SplineFault::bad_input:
    case SplineFault::singular:
    case SplineFault::ill_conditioned:
      break;
  }
  return ReferenceRefusal::make(R::spline_ill_conditioned, "%s", e.error.text.data());
}

// --- The time law on an arc-length grid ------------------------------------------------------

struct LawPlan {
  double sigma_start = 0.0;  // geometry parameter at s = 0
  std::size_t n = 0;         // grid intervals (n + 1 nodes)
  double ds_m = 0.0;
  std::size_t m = 1;  // half window of the blend, in grid steps (w = 2 m ds)
  double v_start = 0.0;
  double v_end = 0.0;
  double cruise = 0.0;
  double v_min = 0.0;
  double yaw_plan = 0.0;
  double accel_plan = 0.0;
  double decel_plan = 0.0;
};

using Nodes = std::array<double, kGridNodes>;

struct LawWork {
  Nodes sigma{};  // geometry parameter at each node
  Nodes kappa{};  // largest |κ| around each node
  Nodes limit{};  // v² bound, then eroded
  Nodes vp{};     // v² of the passes
  Nodes v2{};     // blended v² at the nodes
  Nodes dv2{};    // its s-derivative
  Nodes ddv2{};   // its (constant) second derivative on [s_k, s_k+1]
  Nodes phi{};    // ∫ vp ds from node 0
};

double curvature(const SplineSample& g) {
  const Vec<2>& d1 = g.flat.p_dot;
  const Vec<2>& d2 = g.flat.p_ddot;
  const double speed = d1.norm();
  return std::abs(d1(0) * d2(1) - d1(1) * d2(0)) / (speed * speed * speed);
}

// σ at each node by RK4 on dσ/ds = 1/|p'(σ)|, and the largest |κ| seen in each cell.
void walk_arc_length(const Geometry& g, const LawPlan& plan, LawWork& w) {
  const int sub = std::clamp(static_cast<int>(std::ceil(plan.ds_m / kSubStep_m)), 2, 32);
  const double h = plan.ds_m / sub;
  const auto rate = [&g](double sigma) { return 1.0 / g.sample(sigma).flat.p_dot.norm(); };
  double sigma = plan.sigma_start;
  w.sigma[0] = sigma;
  double previous_cell = curvature(g.sample(sigma));
  for (std::size_t k = 0; k < plan.n; ++k) {
    double cell = curvature(g.sample(sigma));
    for (int j = 0; j < sub; ++j) {
      const double k1 = rate(sigma);
      const double k2 = rate(sigma + 0.5 * h * k1);
      const double k3 = rate(sigma + 0.5 * h * k2);
      const double k4 = rate(sigma + h * k3);
      sigma += h * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0;
      cell = std::max(cell, curvature(g.sample(sigma)));
    }
    w.sigma[k + 1] = sigma;
    w.kappa[k] = std::max(previous_cell, cell);
    previous_cell = cell;
  }
  w.kappa[plan.n] = previous_cell;
}

// v² bound per node (cruise and the yaw rate on the curvature), then its sliding minimum over
// ±m nodes (erosion), so that the blend of anything below it stays below the bound. A start
// above the cruise (a replace or append of a faster reference) raises the bound to the speed of
// a slow-down at the planned deceleration from the start, beginning past the pinned nodes.
std::expected<void, ReferenceRefusal> speed_limits(const LawPlan& plan, LawWork& w) {
  Nodes raw{};
  for (std::size_t k = 0; k <= plan.n; ++k) {
    const double turn_limit = plan.yaw_plan / std::max(w.kappa[k], 1e-12);
    const double past_pins_m = static_cast<double>(k > 2 * plan.m ? k - 2 * plan.m : 0) * plan.ds_m;
    const double slowing =
        std::sqrt(std::max(0.0, plan.v_start * plan.v_start - 2.0 * plan.decel_plan * past_pins_m));
    raw[k] = std::min(std::max(plan.cruise, slowing), turn_limit);
    if (!(turn_limit >= plan.v_min * (1.0 - 1e-12))) {
      return Refused(ReferenceRefusal::make(
          R::curvature_outside_envelope,
          "%.2f m along the path the turn radius %.3f m is tighter than v_min / yaw_rate_max "
          "allows (%.3f m): widen the turn or add points that round it",
          static_cast<double>(k) * plan.ds_m, 1.0 / w.kappa[k], plan.v_min / plan.yaw_plan));
    }
    raw[k] *= raw[k];
  }
  for (std::size_t k = 0; k <= plan.n; ++k) {
    const std::size_t lo = k >= plan.m ? k - plan.m : 0;
    const std::size_t hi = std::min(plan.n, k + plan.m);
    w.limit[k] = *std::min_element(raw.begin() + static_cast<std::ptrdiff_t>(lo),
                                   raw.begin() + static_cast<std::ptrdiff_t>(hi) + 1);
  }
  return {};
}

// Forward and backward passes on v² with both ends pinned over m nodes.
std::expected<void, ReferenceRefusal> passes(const LawPlan& plan, LawWork& w) {
  const double v0 = plan.v_start * plan.v_start;
  const double v1 = plan.v_end * plan.v_end;
  const std::size_t n = plan.n;
  const std::size_t m = plan.m;
  for (std::size_t k = 0; k <= n; ++k) {
    const bool pinned = k <= m || k + m >= n;
    const double pin = k <= m ? v0 : v1;
    if (pinned && pin > w.limit[k] * (1.0 + 1e-12)) {
      return Refused(ReferenceRefusal::make(
          R::curvature_outside_envelope,
          "the speed %.3f m/s at the %s is more than the turn there allows (%.3f m/s)",
          std::sqrt(pin), k <= m ? "start" : "end", std::sqrt(w.limit[k])));
    }
    w.vp[k] = k <= m ? v0 : std::min(w.limit[k], w.vp[k - 1] + 2.0 * plan.accel_plan * plan.ds_m);
  }
  for (std::size_t k = n - m; k <= n; ++k) {
    if (w.vp[k] < v1 * (1.0 - 1e-9)) {
      return Refused(ReferenceRefusal::make(
          R::path_too_short,
          "the path (%.2f m) is too short to reach the end speed %.3f m/s from %.3f m/s within "
          "accel_max",
          static_cast<double>(n) * plan.ds_m, plan.v_end, plan.v_start));
    }
    w.vp[k] = v1;
  }
  for (std::size_t k = n - m; k-- > 0;) {
    w.vp[k] = std::min(w.vp[k], w.vp[k + 1] + 2.0 * plan.decel_plan * plan.ds_m);
  }
  for (std::size_t k = 0; k <= m; ++k) {
    if (w.vp[k] < v0 * (1.0 - 1e-9)) {
      return Refused(ReferenceRefusal::make(
          R::path_too_short,
          "the path (%.2f m) is too short to slow from %.3f m/s to %.3f m/s within decel_max",
          static_cast<double>(n) * plan.ds_m, plan.v_start, plan.v_end));
    }
    w.vp[k] = v0;
  }
  return {};
}

// The box average of vp over [s − m ds, s + m ds] (vp constant past the ends): exactly
// piecewise quadratic on the grid, so v2, dv2 at the nodes and ddv2 per interval describe it.
void blend(const LawPlan& plan, LawWork& w) {
  const auto n = static_cast<std::ptrdiff_t>(plan.n);
  const auto vp = [&](std::ptrdiff_t j) {
    return w.vp[static_cast<std::size_t>(std::clamp<std::ptrdiff_t>(j, 0, n))];
  };
  w.phi[0] = 0.0;
  for (std::ptrdiff_t k = 1; k <= n; ++k) {
    w.phi[static_cast<std::size_t>(k)] =
        w.phi[static_cast<std::size_t>(k - 1)] + 0.5 * plan.ds_m * (vp(k - 1) + vp(k));
  }
  const auto phi = [&](std::ptrdiff_t j) {
    if (j < 0) return static_cast<double>(j) * plan.ds_m * vp(0);
    if (j > n) return w.phi[plan.n] + static_cast<double>(j - n) * plan.ds_m * vp(n);
    return w.phi[static_cast<std::size_t>(j)];
  };
  const auto m = static_cast<std::ptrdiff_t>(plan.m);
  const double width = 2.0 * static_cast<double>(plan.m) * plan.ds_m;
  for (std::ptrdiff_t k = 0; k <= n; ++k) {
    const auto i = static_cast<std::size_t>(k);
    w.v2[i] = (phi(k + m) - phi(k - m)) / width;
    w.dv2[i] = (vp(k + m) - vp(k - m)) / width;
    w.ddv2[i] = ((vp(k + m + 1) - vp(k + m)) - (vp(k - m + 1) - vp(k - m))) / (plan.ds_m * width);
  }
}

// Knots (τ, σ, σ̇, σ̈): τ from ∫ ds / v (Gauss–Legendre on each interval, v² ≥ v_min² > 0), σ̇
// and σ̈ from v = |p'| σ̇ and v̇ = (p'·p''/|p'|) σ̇² + |p'| σ̈.
void knots(const Geometry& g, const LawPlan& plan, const LawWork& w, TimeLaw& law) {
  double tau = 0.0;
  for (std::size_t k = 0; k <= plan.n; ++k) {
    if (k > 0) {
      double integral = 0.0;
      for (std::size_t q = 0; q < kGaussX.size(); ++q) {
        const double x = kGaussX[q] * plan.ds_m;
        const double v2 = w.v2[k - 1] + w.dv2[k - 1] * x + 0.5 * w.ddv2[k - 1] * x * x;
        integral += kGaussW[q] / std::sqrt(v2);
      }
      tau += integral * plan.ds_m;
    }
    const SplineSample s = g.sample(w.sigma[k]);
    const double speed_g = s.flat.p_dot.norm();
    const double v = std::sqrt(w.v2[k]);
    const double a = 0.5 * w.dv2[k];
    const double sigma_dot = v / speed_g;
    const double along = s.flat.p_dot.dot(s.flat.p_ddot) / speed_g;
    law.tau_s[k] = tau;
    law.sigma[k] = w.sigma[k];
    law.sigma_dot[k] = sigma_dot;
    law.sigma_ddot[k] = (a - along * sigma_dot * sigma_dot) / speed_g;
  }
  law.count = plan.n + 1;
}

std::expected<void, ReferenceRefusal> build_law(const Geometry& g, const LawPlan& plan,
                                                TimeLaw& law) {
  LawWork w;
  walk_arc_length(g, plan, w);
  if (auto ok = speed_limits(plan, w); !ok) return ok;
  if (auto ok = passes(plan, w); !ok) return ok;
  blend(plan, w);
  knots(g, plan, w, law);
  return {};
}

// Arc length of the whole geometry: Gauss–Legendre on 8 pieces of each segment.
double arc_length(const Geometry& g) {
  const std::size_t n = g.size();
  double length = 0.0;
  for (std::size_t i = 0; i + 1 < n; ++i) {
    const double t0 = g.waypoint(i).t_s;
    const double h = (g.waypoint(i + 1).t_s - t0) / 8.0;
    for (int piece = 0; piece < 8; ++piece) {
      for (std::size_t q = 0; q < kGaussX.size(); ++q) {
        const double t = t0 + h * (piece + kGaussX[q]);
        length += h * kGaussW[q] * g.sample(t).flat.p_dot.norm();
      }
    }
  }
  return length;
}

LawPlan plan_for(const ReferenceEnvelope& e, double plan_margin) {
  LawPlan plan;
  plan.v_min = e.v_min_mps;
  plan.yaw_plan = (1.0 - plan_margin) * e.yaw_rate_max_radps;
  plan.accel_plan = (1.0 - plan_margin) * e.accel_max_mps2;
  plan.decel_plan = (1.0 - plan_margin) * e.decel_max_mps2;
  return plan;
}

bool finite(std::initializer_list<double> values) {
  return std::all_of(values.begin(), values.end(), [](double v) { return std::isfinite(v); });
}

}  // namespace

// --- TimeLaw, RuntimeTrajectory --------------------------------------------------------------

TimeLaw::Value TimeLaw::at(double tau) const {
  if (count == 0) return {tau, 1.0, 0.0, 0.0};
  const std::size_t last = count - 1;
  if (tau < tau_s[0] || tau > tau_s[last] || count == 1) {
    const std::size_t k = tau < tau_s[0] ? 0 : last;
    return {sigma[k] + sigma_dot[k] * (tau - tau_s[k]), sigma_dot[k], 0.0, 0.0};
  }
  const auto* first = tau_s.data() + 1;
  const std::size_t k =
      static_cast<std::size_t>(std::upper_bound(first, tau_s.data() + last, tau) - first);
  // Quintic Hermite on [τ_k, τ_k+1] through σ, σ̇, σ̈ at both ends.
  const double h = tau_s[k + 1] - tau_s[k];
  const double x = tau - tau_s[k];
  const double y0 = sigma[k];
  const double d0 = sigma_dot[k];
  const double s0 = sigma_ddot[k];
  const double A = sigma[k + 1] - (y0 + d0 * h + 0.5 * s0 * h * h);
  const double B = sigma_dot[k + 1] - (d0 + s0 * h);
  const double C = sigma_ddot[k + 1] - s0;
  const double h2 = h * h;
  const double c3 = (10.0 * A - 4.0 * B * h + 0.5 * C * h2) / (h2 * h);
  const double c4 = (-15.0 * A + 7.0 * B * h - C * h2) / (h2 * h2);
  const double c5 = (6.0 * A - 3.0 * B * h + 0.5 * C * h2) / (h2 * h2 * h);
  Value v;
  v.sigma = y0 + x * (d0 + x * (0.5 * s0 + x * (c3 + x * (c4 + x * c5))));
  v.sigma_dot = d0 + x * (s0 + x * (3.0 * c3 + x * (4.0 * c4 + x * 5.0 * c5)));
  v.sigma_ddot = s0 + x * (6.0 * c3 + x * (12.0 * c4 + x * 20.0 * c5));
  v.sigma_dddot = 6.0 * c3 + x * (24.0 * c4 + x * 60.0 * c5);
  return v;
}

Reference<3, 2> RuntimeTrajectory::reference(double t_s) const {
  if (kind_ == Kind::empty || law_.count == 0) return geometry_.reference(t_s);
  const TimeLaw::Value v = law_.at(t_s);
  const SplineSample g = geometry_.sample(v.sigma);
  // Chain rule through σ(τ): ṗ = p' σ̇, p̈ = p'' σ̇² + p' σ̈, p⃛ = p''' σ̇³ + 3 p'' σ̇ σ̈ + p' σ⃛.
  const double s1 = v.sigma_dot;
  FlatOutputs flat;
  flat.p = g.flat.p;
  flat.p_dot = g.flat.p_dot * s1;
  flat.p_ddot = g.flat.p_ddot * (s1 * s1) + g.flat.p_dot * v.sigma_ddot;
  flat.p_dddot = g.flat.p_dddot * (s1 * s1 * s1) + g.flat.p_ddot * (3.0 * s1 * v.sigma_ddot) +
                 g.flat.p_dot * v.sigma_dddot;
  return reference_from_flat_outputs(flat, g.heading_rad);
}

double RuntimeTrajectory::duration_s() const {
  return law_.count == 0 ? geometry_.duration_s() : law_.duration_s();
}

// --- Builders ---------------------------------------------------------------------------------

std::expected<void, ReferenceRefusal> build_timed(std::span<const TimedWaypoint> points,
                                                  const ReferenceEnvelope& envelope,
                                                  const TimedOptions& options,
                                                  RuntimeTrajectory& out) {
  out.clear();
  if (auto ok = check_count(points.size()); !ok) return ok;
  if (auto ok = check_envelope_bounds(envelope); !ok) return ok;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const TimedWaypoint& p = points[i];
    if (!finite({p.t_s, p.x_m, p.y_m}) || (p.has_heading && !std::isfinite(p.heading_rad))) {
      return Refused(ReferenceRefusal::make(
          R::non_finite, "point %zu is not finite: (t, x, y, heading) = (%g, %g, %g, %g)", i, p.t_s,
          p.x_m, p.y_m, p.has_heading ? p.heading_rad : 0.0));
    }
    if (i > 0 && !(p.t_s > points[i - 1].t_s)) {
      return Refused(ReferenceRefusal::make(
          R::time_not_increasing,
          "times must increase strictly: point %zu at t = %.3f s follows t = %.3f s", i, p.t_s,
          points[i - 1].t_s));
    }
  }
  if (points[0].t_s != 0.0) {
    return Refused(ReferenceRefusal::make(R::time_not_starting_at_zero,
                                          "times are relative to the reference's start: the "
                                          "first point must be at t = 0 s, got %.3f s",
                                          points[0].t_s));
  }
  const auto xy = [&](std::size_t i) { return Vec<2>(points[i].x_m, points[i].y_m); };
  if (auto ok = check_polyline(points.size(), xy); !ok) return ok;
  std::array<Waypoint, kMaxReferencePoints> waypoints{};
  for (std::size_t i = 0; i < points.size(); ++i) {
    waypoints[i] = {points[i].t_s, points[i].x_m, points[i].y_m};
  }
  if (auto built = out.geometry_.assign(std::span(waypoints.data(), points.size())); !built) {
    return Refused(from_spline(built.error()));
  }
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!points[i].has_heading) continue;
    const double travel = out.geometry_.sample(points[i].t_s).heading_rad;
    if (std::abs(wrap_angle(points[i].heading_rad - travel)) > options.heading_tolerance_rad) {
      const double given = points[i].heading_rad;
      out.clear();
      return Refused(ReferenceRefusal::make(
          R::heading_inconsistent,
          "point %zu: heading %.3f rad given, but the path through the points travels at %.3f "
          "rad there (tolerance %.3f rad); fix the heading or move the neighbouring points",
          i, given, wrap_angle(travel), options.heading_tolerance_rad));
    }
  }
  out.kind_ = RuntimeTrajectory::Kind::timed;
  if (auto ok = check_in_envelope(out, envelope, options.check); !ok) {
    out.clear();
    return ok;
  }
  return {};
}

namespace {

// The speeds of a path request (start and end default to v_min; a start speed read off another
// reference may sit a rounding below v_min: within the envelope check's slack it is v_min) and
// its grid plan, without the grid (that needs the geometry's length).
std::expected<LawPlan, ReferenceRefusal> path_plan(const ReferenceEnvelope& e,
                                                   const PathOptions& options) {
  const auto at_least_v_min = [&](double v) {
    return v == 0.0 || (v < e.v_min_mps && v >= e.v_min_mps * (1.0 - 1e-6)) ? e.v_min_mps : v;
  };
  LawPlan plan = plan_for(e, options.plan_margin);
  plan.v_start = at_least_v_min(options.start_mps);
  plan.v_end = at_least_v_min(options.end_mps);
  plan.cruise = options.cruise_mps;
  if (!finite({plan.cruise, plan.v_start, plan.v_end, options.smoothing_m, options.plan_margin}) ||
      !(options.smoothing_m > 0.0) || !(options.plan_margin >= 0.0 && options.plan_margin < 1.0)) {
    return Refused(ReferenceRefusal::make(
        R::non_finite, "cruise %g m/s, start %g m/s, end %g m/s, smoothing %g m, plan margin %g",
        plan.cruise, plan.v_start, plan.v_end, options.smoothing_m, options.plan_margin));
  }
  if (!(plan.cruise >= e.v_min_mps && plan.cruise <= e.v_max_mps)) {
    return Refused(ReferenceRefusal::make(
        R::cruise_speed_outside_envelope,
        "cruise %.3f m/s must be in [v_min, v_max] = [%.3f, %.3f] m/s of the envelope", plan.cruise,
        e.v_min_mps, e.v_max_mps));
  }
  if (!(plan.v_start >= e.v_min_mps && plan.v_start <= e.v_max_mps)) {
    return Refused(ReferenceRefusal::make(
        R::cruise_speed_outside_envelope,
        "the start speed %.3f m/s must be in [v_min, v_max] = [%.3f, %.3f] m/s of the envelope",
        plan.v_start, e.v_min_mps, e.v_max_mps));
  }
  if (!(plan.v_end >= e.v_min_mps && plan.v_end <= plan.cruise)) {
    return Refused(ReferenceRefusal::make(
        R::cruise_speed_outside_envelope,
        "the end speed %.3f m/s must be in [v_min, cruise] = [%.3f, %.3f] m/s", plan.v_end,
        e.v_min_mps, plan.cruise));
  }
  return plan;
}

// The uniform arc-length grid over a path of this length: about kGridStep_m, at most
// kGridNodes − 1 intervals, the blend half-width m steps (w = 2 m ds).
void path_grid(double length_m, double smoothing_m, LawPlan& plan) {
  plan.n = std::clamp<std::size_t>(static_cast<std::size_t>(std::ceil(length_m / kGridStep_m)), 8,
                                   kGridNodes - 1);
  plan.ds_m = length_m / static_cast<double>(plan.n);
  plan.m = std::clamp<std::size_t>(
      static_cast<std::size_t>(std::lround(smoothing_m / (2.0 * plan.ds_m))), 1, plan.n / 4);
}

}  // namespace

std::expected<void, ReferenceRefusal> build_path(std::span<const PathPoint> points,
                                                 const ReferenceEnvelope& envelope,
                                                 const PathOptions& options,
                                                 RuntimeTrajectory& out) {
  out.clear();
  if (auto ok = check_count(points.size()); !ok) return ok;
  if (auto ok = check_envelope_bounds(envelope); !ok) return ok;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (!finite({points[i].x_m, points[i].y_m})) {
      return Refused(ReferenceRefusal::make(R::non_finite,
                                            "point %zu is not finite: (x, y) = (%g, %g)", i,
                                            points[i].x_m, points[i].y_m));
    }
  }
  auto plan = path_plan(envelope, options);
  if (!plan) return Refused(plan.error());
  const auto xy = [&](std::size_t i) { return Vec<2>(points[i].x_m, points[i].y_m); };
  if (auto ok = check_polyline(points.size(), xy); !ok) return ok;
  // The geometry: the quintic spline in the chord length σ (|p'| ≈ 1).
  std::array<Waypoint, kMaxReferencePoints> waypoints{};
  double chord = 0.0;
  for (std::size_t i = 0; i < points.size(); ++i) {
    if (i > 0) chord += (xy(i) - xy(i - 1)).norm();
    waypoints[i] = {chord, points[i].x_m, points[i].y_m};
  }
  if (auto built = out.geometry_.assign(std::span(waypoints.data(), points.size())); !built) {
    return Refused(from_spline(built.error()));
  }
  path_grid(arc_length(out.geometry_), options.smoothing_m, *plan);
  auto built = build_law(out.geometry_, *plan, out.law_);
  if (built) {
    out.kind_ = RuntimeTrajectory::Kind::path;
    built = check_in_envelope(out, envelope, options.check);
  }
  if (!built) out.clear();
  return built;
}

namespace {

// The grid of a deceleration from v0 to v_min at decel over a blend of width about w: ramp
// length (v0² − v_min²)/(2 d) plus the blend, at most kGridNodes − 1 intervals.
LawPlan cancel_plan(const ReferenceEnvelope& e, double v0, double w, double margin) {
  LawPlan plan = plan_for(e, margin);
  const double brake_m = (v0 * v0 - e.v_min_mps * e.v_min_mps) / (2.0 * plan.decel_plan);
  plan.ds_m = std::max(kGridStep_m / 4.0, (w + brake_m) / static_cast<double>(kGridNodes - 3));
  plan.m = std::max<std::size_t>(1, static_cast<std::size_t>(std::lround(w / (2.0 * plan.ds_m))));
  const double length = 2.0 * static_cast<double>(plan.m) * plan.ds_m + brake_m;
  plan.n = std::clamp<std::size_t>(static_cast<std::size_t>(std::ceil(length / plan.ds_m)),
                                   2 * plan.m + 2, kGridNodes - 1);
  plan.v_start = v0;
  plan.v_end = e.v_min_mps;
  plan.cruise = v0;
  return plan;
}

}  // namespace

std::expected<void, ReferenceRefusal> decelerate_to_stop(RuntimeTrajectory& traj, double t0_s,
                                                         const ReferenceEnvelope& envelope,
                                                         const CancelOptions& options) {
  if (traj.empty() || !(t0_s >= 0.0) || !(t0_s <= traj.duration_s())) {
    return Refused(ReferenceRefusal::make(
        R::time_outside_reference, "cancel at t = %.3f s is outside the reference [0, %.3f] s",
        t0_s, traj.duration_s()));
  }
  if (auto ok = check_envelope_bounds(envelope); !ok) return ok;
  const double v_measured = traj.reference(t0_s).u_r(0);
  if (!(v_measured >= envelope.v_min_mps * (1.0 - 1e-6))) {
    return Refused(ReferenceRefusal::make(
        R::cancel_infeasible, "at t = %.3f s the reference speed %.4g m/s is below v_min = %g m/s",
        t0_s, v_measured, envelope.v_min_mps));
  }
  const double v0 = std::max(v_measured, envelope.v_min_mps);
  const double sigma0 = traj.law_.count == 0 ? t0_s : traj.law_.at(t0_s).sigma;
  const TimeLaw old_law = traj.law_;
  const RuntimeTrajectory::Kind old_kind = traj.kind_;
  // Narrower blends, then no plan margin: each try is checked against the full E.
  const std::array<std::pair<double, double>, 4> tries{
      {{1.0, 1.0}, {0.5, 1.0}, {0.25, 0.5}, {0.125, 0.0}}};
  ReferenceRefusal last = ReferenceRefusal::make(R::cancel_infeasible, "no deceleration tried");
  for (const auto& [w_scale, margin_scale] : tries) {
    LawPlan plan = cancel_plan(envelope, v0, options.smoothing_m * w_scale,
                               options.plan_margin * margin_scale);
    plan.sigma_start = sigma0;
    auto built = build_law(traj.geometry_, plan, traj.law_);
    if (built) {
      traj.kind_ = RuntimeTrajectory::Kind::path;
      built = check_in_envelope(traj, envelope, options.check);
    }
    if (built) return {};
    last = built.error();
    traj.law_ = old_law;
    traj.kind_ = old_kind;
  }
  return Refused(ReferenceRefusal::make(
      R::cancel_infeasible,
      "no deceleration from %.3f m/s at t = %.3f s stays inside the envelope (%s); use the "
      "controlled stop",
      v0, t0_s, last.text.data()));
}

}  // namespace tclf
