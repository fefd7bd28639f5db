// Instantiates the core templates once, for the unicycle of Sec. 6 with every constraint type,
// under the firmware flags (-fno-exceptions -fno-rtti, warnings as errors): template code that
// only tests instantiate would otherwise escape those flags.
#include "tclf/core/all.hpp"

namespace tclf {

using Ellipse3 = EllipseConstraint<3>;
using Asymmetric3 = AsymmetricSpeedConstraint<3>;
using Wheel3 = WheelSpeedConstraint<3>;
using Scheduled3 = SpeedScheduledConstraint<3>;
using Ball3 = BallConstraint<3, 2>;
using Shifted3 = ShiftedBallConstraint<3, 2>;
using Wheelchair3 = Intersection<Asymmetric3, Wheel3>;

#define TCLF_INSTANTIATE_SOLVERS(C)                                                            \
  template MinimizingInput<2> minimizing_input(const C&, const Vec<3>&, const Vec<2>&,         \
                                               const Vec<2>&, const SolverOptions&,            \
                                               SolverWarmStart<2>*);                           \
  template MinimizingInput<2> minimizing_input_generic(const C&, const Vec<3>&, const Vec<2>&, \
                                                       const Vec<2>&, const SolverOptions&,    \
                                                       SolverWarmStart<2>*);                   \
  template class ProposedController<UnicycleTclf, C>;                                          \
  template class ScaledSontagController<UnicycleTclf, C>;

TCLF_INSTANTIATE_SOLVERS(Ball3)
TCLF_INSTANTIATE_SOLVERS(Shifted3)
TCLF_INSTANTIATE_SOLVERS(Ellipse3)
TCLF_INSTANTIATE_SOLVERS(Asymmetric3)
TCLF_INSTANTIATE_SOLVERS(Wheel3)
TCLF_INSTANTIATE_SOLVERS(Scheduled3)
TCLF_INSTANTIATE_SOLVERS(Wheelchair3)
#undef TCLF_INSTANTIATE_SOLVERS

template class SontagController<UnicycleTclf>;
template class NormConstrainedController<UnicycleTclf>;
template Vec<3> rk4_step(const Unicycle&, const Vec<3>&, const Vec<2>&, double);

static_assert(Controller<ProposedController<UnicycleTclf, Wheelchair3>>);
static_assert(Controller<SontagController<UnicycleTclf>>);
static_assert(Controller<NormConstrainedController<UnicycleTclf>>);
static_assert(Controller<ScaledSontagController<UnicycleTclf, Ellipse3>>);
static_assert(ConvexConstraint<Wheelchair3> && !HasClosedFormMinimizer<Wheelchair3>);
static_assert(HasClosedFormMinimizer<Wheel3> && HasAnalyticHessian<Wheel3>);
static_assert(HasJet<Wheelchair3> && HasMinimizerStart<Wheelchair3>);

}  // namespace tclf
