#include "tclf/paper/paper_sim.hpp"

#include <cmath>

#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/controllers/norm_constrained.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/controllers/scaled_sontag.hpp"
#include "tclf/core/controllers/sontag.hpp"
#include "tclf/core/integrators/rk4.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/core/trajectories/circle.hpp"

namespace tclf::paper {

std::string_view key(ControllerKind kind) {
  switch (kind) {
    case ControllerKind::proposed:
      return "proposed";
    case ControllerKind::sontag:
      return "sontag";
    case ControllerKind::norm_constrained:
      return "norm_constrained";
    case ControllerKind::scaled_sontag:
      return "scaled_sontag";
  }
  return "unknown";
}

std::string_view description(ControllerKind kind) {
  switch (kind) {
    case ControllerKind::proposed:
      return "proposed (64), convex constraint (85)";
    case ControllerKind::sontag:
      return "Sontag-type (10), unconstrained";
    case ControllerKind::norm_constrained:
      return "norm-constrained (103)";
    case ControllerKind::scaled_sontag:
      return "Sontag scaled into U (not in the paper)";
  }
  return "unknown";
}

std::optional<ControllerKind> controller_from_key(std::string_view name) {
  for (const ControllerKind kind : kAllControllers) {
    if (key(kind) == name) {
      return kind;
    }
  }
  return std::nullopt;
}

namespace {

template <class Ctrl>
RunResult run(ControllerKind kind, const Ctrl& controller, const Sec63Setup& setup) {
  const CircleTrajectory circle({.radius_m = setup.radius_m,
                                 .omega_radps = setup.omega_radps,
                                 .duration_s = setup.duration_s});
  const Unicycle robot;
  const long steps = std::lround(setup.duration_s / setup.dt_s);
  RunResult result;
  result.kind = kind;
  result.series.reserve(static_cast<std::size_t>(steps) + 1);
  Metrics& m = result.metrics;
  m.steps = steps;

  Vec<3> x = setup.e0 + circle.reference(0.0).x_d;  // x(0) = e(0) + x_d(0), x_d(0) = (0, −r, 0)
  double prev_e_norm = 0.0;
  for (long k = 0; k <= steps; ++k) {
    const double t = static_cast<double>(k) * setup.dt_s;
    const Reference<3, 2> ref = circle.reference(t);
    const ControlOutput<2> out = controller.compute(t, x, ref);
    const Vec<3> e = x - ref.x_d;
    SeriesPoint p;
    p.t = t;
    p.e1 = e(0);
    p.e2 = e(1);
    p.e3 = e(2);
    p.u1 = out.u(0);
    p.u2 = out.u(1);
    p.u_norm = out.u.norm();
    p.e_norm = e.norm();
    p.V = UnicycleTclf::V(e, ref);
    p.mu = out.diag.mu;
    result.series.push_back(p);

    if (k > 0) {
      m.iae_error_norm += 0.5 * setup.dt_s * (prev_e_norm + p.e_norm);  // trapezoid
      m.ise_error_norm += 0.5 * setup.dt_s * (prev_e_norm * prev_e_norm + p.e_norm * p.e_norm);
    }
    // The last time ‖e‖ crossed below each level (t = 0 if it starts below).
    const auto crossed_below = [&](double level, double& time_s) {
      if (p.e_norm < level && (k == 0 || prev_e_norm >= level)) {
        time_s = t;
      }
    };
    crossed_below(0.1, m.time_error_below_0p1_s);
    crossed_below(0.01, m.time_error_below_0p01_s);
    crossed_below(0.001, m.time_error_below_0p001_s);
    prev_e_norm = p.e_norm;
    if (k == steps) {
      m.final_error_norm = p.e_norm;
      break;  // the command at T is recorded, not applied
    }
    m.max_input_norm = std::fmax(m.max_input_norm, p.u_norm);
    m.max_mu = std::fmax(m.max_mu, p.mu);
    if (p.u_norm > setup.beta * (1.0 + setup.violation_tolerance)) {
      ++m.constraint_violation_steps;
    }
    x = rk4_step(robot, x, out.u, setup.dt_s);  // ZOH over [t, t + dt]
  }
  return result;
}

}  // namespace

RunResult simulate_sec63(ControllerKind kind, const Sec63Setup& setup) {
  const UnicycleTclf tclf_v;  // Q = 0.25 (e1² + e2² + 0.25 sin² e3)
  const BallConstraint<3, 2> ball{setup.beta};
  const ProposedParams params{.c_gain = setup.c_gain};
  switch (kind) {
    case ControllerKind::proposed:
      return run(kind, ProposedController(tclf_v, ball, params), setup);
    case ControllerKind::sontag:
      return run(kind, SontagController(tclf_v), setup);
    case ControllerKind::norm_constrained:
      return run(kind, NormConstrainedController(tclf_v, setup.beta, params), setup);
    case ControllerKind::scaled_sontag:
      return run(kind, ScaledSontagController(tclf_v, ball), setup);
  }
  return {};
}

}  // namespace tclf::paper
