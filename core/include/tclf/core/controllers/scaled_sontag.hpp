#pragma once
// Naive constrained baseline: the Sontag-type ũ (10)–(12), and if u_r + ũ leaves U(x), ũ scaled
// radially towards ũ = 0 (bisection on s in [0, 1], admissible end kept) so that u lands in U(x).
// Admissible, but with no decrease guarantee for V: what one would do without the paper.
#include "tclf/core/constraints/constraint.hpp"
#include "tclf/core/controllers/controller.hpp"
#include "tclf/core/controllers/sontag.hpp"
#include "tclf/core/tclf.hpp"

namespace tclf {

template <TrackingClf V, ConvexConstraint C>
class ScaledSontagController {
 public:
  static_assert(V::N == C::N && V::M == C::M, "TCLF and constraint dimensions differ");
  static constexpr int N = V::N;
  static constexpr int M = V::M;

  ScaledSontagController(V tclf, C constraint) : sontag_(tclf), constraint_(constraint) {}

  [[nodiscard]] ControlOutput<M> compute(double t_s, const Vec<N>& x,
                                         const Reference<N, M>& ref) const {
    ControlOutput<M> out = sontag_.compute(t_s, x, ref);
    const auto admissible = pull_into_constraint(constraint_, x, ref.u_r, out.u);
    out.diag.mu = admissible.s;
    out.u = admissible.u;
    out.u_tilde = out.u - ref.u_r;
    return out;
  }

  [[nodiscard]] const C& constraint() const { return constraint_; }

 private:
  SontagController<V> sontag_;
  C constraint_;
};

}  // namespace tclf
