#pragma once
// The core templates that core_instantiations.cpp compiles once, for the unicycle of Sec. 6
// with every constraint type. Declared extern here, so that no other translation unit compiles
// them again: the solvers of (54) are most of the compile time of whatever calls a controller.
#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/intersection.hpp"
#include "tclf/core/constraints/speed_scheduled.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"
#include "tclf/core/controllers/norm_constrained.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/controllers/scaled_sontag.hpp"
#include "tclf/core/controllers/sontag.hpp"
#include "tclf/core/integrators/rk4.hpp"
#include "tclf/core/minimizing_input.hpp"
#include "tclf/core/robots/unicycle.hpp"

namespace tclf::instances {
using Ball3 = BallConstraint<3, 2>;
using Shifted3 = ShiftedBallConstraint<3, 2>;
using Ellipse3 = EllipseConstraint<3>;
using Asymmetric3 = AsymmetricSpeedConstraint<3>;
using Wheel3 = WheelSpeedConstraint<3>;
using Scheduled3 = SpeedScheduledConstraint<3>;
using Wheelchair3 = Intersection<Asymmetric3, Wheel3>;
}  // namespace tclf::instances

// X(U, PREFIX) for every U the instantiations cover; PREFIX is `template` or `extern template`.
#define TCLF_CORE_CONSTRAINTS(X, PREFIX)    \
  X(::tclf::instances::Ball3, PREFIX)       \
  X(::tclf::instances::Shifted3, PREFIX)    \
  X(::tclf::instances::Ellipse3, PREFIX)    \
  X(::tclf::instances::Asymmetric3, PREFIX) \
  X(::tclf::instances::Wheel3, PREFIX)      \
  X(::tclf::instances::Scheduled3, PREFIX)  \
  X(::tclf::instances::Wheelchair3, PREFIX)

// The solvers (54) and the controllers over one U.
#define TCLF_CORE_SOLVERS(C, PREFIX)                                                 \
  PREFIX ::tclf::MinimizingInput<2> tclf::minimizing_input(                          \
      const C&, const ::tclf::Vec<3>&, const ::tclf::Vec<2>&, const ::tclf::Vec<2>&, \
      const ::tclf::SolverOptions&, ::tclf::SolverWarmStart<2>*);                    \
  PREFIX ::tclf::MinimizingInput<2> tclf::minimizing_input_generic(                  \
      const C&, const ::tclf::Vec<3>&, const ::tclf::Vec<2>&, const ::tclf::Vec<2>&, \
      const ::tclf::SolverOptions&, ::tclf::SolverWarmStart<2>*);                    \
  PREFIX class tclf::ProposedController<::tclf::UnicycleTclf, C>;                    \
  PREFIX class tclf::ScaledSontagController<::tclf::UnicycleTclf, C>;

// Everything core_instantiations.cpp instantiates.
#define TCLF_CORE_INSTANCES(PREFIX)                                                    \
  TCLF_CORE_CONSTRAINTS(TCLF_CORE_SOLVERS, PREFIX)                                     \
  PREFIX class tclf::SontagController<::tclf::UnicycleTclf>;                           \
  PREFIX class tclf::NormConstrainedController<::tclf::UnicycleTclf>;                  \
  PREFIX ::tclf::Vec<3> tclf::rk4_step(const ::tclf::Unicycle&, const ::tclf::Vec<3>&, \
                                       const ::tclf::Vec<2>&, double);

TCLF_CORE_INSTANCES(extern template)
