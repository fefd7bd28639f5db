// Instantiates the core templates once (the list: tclf/core/instantiations.hpp, which declares
// them extern for every other translation unit), under the firmware flags (-fno-exceptions
// -fno-rtti, warnings as errors): template code that only tests instantiate would otherwise
// escape those flags.
#include "tclf/core/all.hpp"
#include "tclf/core/instantiations.hpp"

TCLF_CORE_INSTANCES(template)

namespace tclf {

using instances::Ellipse3;
using instances::Wheel3;
using instances::Wheelchair3;

static_assert(Controller<ProposedController<UnicycleTclf, Wheelchair3>>);
static_assert(Controller<SontagController<UnicycleTclf>>);
static_assert(Controller<NormConstrainedController<UnicycleTclf>>);
static_assert(Controller<ScaledSontagController<UnicycleTclf, Ellipse3>>);
static_assert(ConvexConstraint<Wheelchair3> && !HasClosedFormMinimizer<Wheelchair3>);
static_assert(HasClosedFormMinimizer<Wheel3> && HasAnalyticHessian<Wheel3>);
static_assert(HasJet<Wheelchair3> && HasMinimizerStart<Wheelchair3>);

}  // namespace tclf
