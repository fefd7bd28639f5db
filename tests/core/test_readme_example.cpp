// README example: using core/ for a new system. A planar point with linear drag,
// ẋ = −d x + u, tracking a circle with speed limited by an ellipse, closed loop with RK4.
#include <gtest/gtest.h>

#include <cmath>

#include "tclf/core/all.hpp"

namespace {

// 1. The system ẋ = f(x) + g(x) u (1): N, M, f, g.
struct DraggedPoint {
  static constexpr int N = 2;
  static constexpr int M = 2;
  double drag_per_s = 0.2;
  tclf::Vec<2> f(const tclf::Vec<2>& x) const { return -drag_per_s * x; }
  tclf::Mat<2, 2> g(const tclf::Vec<2>& /*x*/) const { return tclf::Mat<2, 2>::Identity(); }
};

// 2. A TCLF: V = ½‖e‖², so ∂V/∂t = 0 and ∂V/∂e = e; the helper forms ω1 (12) and L_g̃V (8).
struct PointTclf {
  static constexpr int N = 2;
  static constexpr int M = 2;
  DraggedPoint sys;
  tclf::TclfValues<2> evaluate(double /*t_s*/, const tclf::Vec<2>& e,
                               const tclf::Reference<2, 2>& ref) const {
    return tclf::tclf_values_from_gradient(sys, ref, e, 0.5 * e.squaredNorm(), 0.0, e);
  }
  double Q(const tclf::Vec<2>& e) const { return e.squaredNorm(); }  // V̇ <= −2V inside W
};

// 3. A reference satisfying (2): x_d on a circle, u_r = ẋ_d − f(x_d).
tclf::Reference<2, 2> circle(double t_s, const DraggedPoint& sys) {
  tclf::Reference<2, 2> ref;
  ref.x_d = tclf::Vec<2>(std::cos(0.5 * t_s), std::sin(0.5 * t_s));
  ref.x_d_dot = 0.5 * tclf::Vec<2>(-std::sin(0.5 * t_s), std::cos(0.5 * t_s));
  ref.u_r = ref.x_d_dot - sys.f(ref.x_d);
  return ref;
}

TEST(ReadmeExample, TracksACircleWithinTheLimits) {
  const DraggedPoint sys;
  // 4. The constraint U = {(v/1.0)² + (ω/0.8)² <= 1} and the proposed controller (62)–(65).
  const auto limits = tclf::EllipseConstraint<2>::make(1.0, 0.8);
  ASSERT_TRUE(limits.has_value()) << limits.error().message();
  const tclf::ProposedController controller(PointTclf{sys}, *limits);

  // 5. Closed loop at 1 kHz with the command held over each RK4 step.
  tclf::Vec<2> x(2.0, -1.0);
  const double dt_s = 1e-3;
  for (int k = 0; k < 20000; ++k) {
    const double t_s = k * dt_s;
    const auto ref = circle(t_s, sys);
    const auto out = controller.compute(t_s, x, ref);
    ASSERT_LE(limits->G(x, out.u), 0.0);  // every command inside U(x)
    x = tclf::rk4_step(sys, x, out.u, dt_s);
  }
  EXPECT_LT((x - circle(20.0, sys).x_d).norm(), 1e-3);
}

}  // namespace
