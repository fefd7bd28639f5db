#pragma once
// Kanayama et al. (1990), "A stable tracking control method for an autonomous mobile robot":
// the classical unicycle tracking law, as a baseline for the TCLF controller. In the robot frame
//   e_x =  cos θ (x_d − x) + sin θ (y_d − y),  e_y = −sin θ (x_d − x) + cos θ (y_d − y),
//   e_θ = θ_d − θ,
//   v = v_r cos e_θ + k_x e_x,   ω = ω_r + v_r (k_y e_y + k_θ sin e_θ).
// The law knows nothing of U; kanayama_saturated scales the command radially into U (towards
// u = 0, which (H2) puts inside U), the usual practitioner's fix.
#include <cmath>

#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/reference.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

struct KanayamaGains {
  // Critical damping of the linearised lateral error, ë_y + v_r k_θ ė_y + v_r² k_y e_y = 0, needs
  // k_θ = 2 sqrt(k_y); k_x sets the along-track time constant 1/k_x.
  double k_x_per_s = 2.0;
  double k_y_per_m2 = 4.0;
  double k_theta_per_m = 4.0;
};

// Unsaturated Kanayama command for the unicycle (81), u = (v [m/s], ω [rad/s]).
[[nodiscard]] inline Vec<2> kanayama_command(const KanayamaGains& gains, const Vec<3>& x,
                                             const Reference<3, 2>& ref) {
  const double c = std::cos(x(2));
  const double s = std::sin(x(2));
  const double dx = ref.x_d(0) - x(0);
  const double dy = ref.x_d(1) - x(1);
  const double e_x = c * dx + s * dy;
  const double e_y = -s * dx + c * dy;
  const double e_theta = ref.x_d(2) - x(2);
  const double v_r = ref.u_r(0);
  const double w_r = ref.u_r(1);
  return Vec<2>(v_r * std::cos(e_theta) + gains.k_x_per_s * e_x,
                w_r + v_r * (gains.k_y_per_m2 * e_y + gains.k_theta_per_m * std::sin(e_theta)));
}

template <int M>
struct SaturatedCommand {
  Vec<M> u = Vec<M>::Zero();
  double scale = 1.0;  // fraction of the raw command kept, in [0, 1]
  bool ok = true;      // false: raw command not finite or 0 not in U; u = 0 (stop)
};

// Radial scaling into U(x): u = s u_raw with the largest s in [0, 1] such that G(x, s u_raw) ≤ 0.
// U convex with 0 inside (H2) makes the feasible s an interval [0, s*], found by bisection; the
// returned u is the vector that passed the check.
template <ConvexConstraint C>
[[nodiscard]] SaturatedCommand<C::M> saturate_radially(const C& constraint, const Vec<C::N>& x,
                                                       const Vec<C::M>& u_raw) {
  if (!u_raw.allFinite()) {
    return {Vec<C::M>::Zero(), 0.0, false};
  }
  const SegmentPoint<C::M> p =
      feasible_on_segment(constraint, x, Vec<C::M>(Vec<C::M>::Zero()), u_raw);
  if (!p.ok) {
    return {Vec<C::M>::Zero(), 0.0, false};
  }
  return {p.u, p.s, true};
}

// Kanayama's law followed by radial saturation into U(x).
template <ConvexConstraint C>
class KanayamaSaturatedController {
 public:
  static_assert(C::N == 3 && C::M == 2, "Kanayama's law is for the unicycle (81)");
  KanayamaSaturatedController(const KanayamaGains& gains, const C& constraint)
      : gains_(gains), constraint_(constraint) {}

  [[nodiscard]] SaturatedCommand<2> compute(double /*t_s*/, const Vec<3>& x,
                                            const Reference<3, 2>& ref) const {
    return saturate_radially(constraint_, x, kanayama_command(gains_, x, ref));
  }

  [[nodiscard]] const KanayamaGains& gains() const { return gains_; }
  [[nodiscard]] const C& constraint() const { return constraint_; }

 private:
  KanayamaGains gains_;
  C constraint_;
};

}  // namespace tclf
