#pragma once
// Builds the core objects a config describes: the trajectory and the input constraint, as
// std::variants (no RTTI, no heap). Start-up only.
#include <expected>
#include <variant>

#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/intersection.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"
#include "tclf/core/controllers/proposed.hpp"
#include "tclf/core/error.hpp"
#include "tclf/core/robots/diff_drive.hpp"
#include "tclf/core/robots/unicycle.hpp"
#include "tclf/core/trajectories/circle.hpp"
#include "tclf/core/trajectories/envelope.hpp"
#include "tclf/core/trajectories/lemniscate.hpp"
#include "tclf/core/trajectories/straight_line.hpp"
#include "tclf/core/trajectories/waypoint_spline.hpp"
#include "tclf/firmware/config.hpp"

namespace tclf::firmware {

using TrajectoryVariant = std::variant<CircleTrajectory, LemniscateTrajectory,
                                       StraightLineTrajectory, WaypointSplineTrajectory>;

using BallU = BallConstraint<3, 2>;
using EllipseU = EllipseConstraint<3>;
using AsymmetricU = AsymmetricSpeedConstraint<3>;
using WheelSpeedU = WheelSpeedConstraint<3>;
using WheelchairU = Intersection<AsymmetricU, WheelSpeedU>;  // asymmetric ∩ wheel-speed p-norm
using ConstraintVariant = std::variant<BallU, EllipseU, AsymmetricU, WheelSpeedU, WheelchairU>;

// Smoothness of the wheelchair intersection (log-sum-exp): loses at most log(2)/κ ≈ 3.5 % of a
// limit where both limits are active together.
inline constexpr double kWheelchairKappa = 20.0;

std::expected<TrajectoryVariant, tclf::Error> make_trajectory(const TrajectoryConfig& config);
std::expected<ConstraintVariant, tclf::Error> make_constraint(const FirmwareConfig& config);
// Q of the TCLF (87) and the parameters of (62) the config gives: the controller and
// tools/estimate-region both take them from here.
UnicycleTclf::Params tclf_params_of(const ControllerConfig& config);
ProposedParams proposed_params_of(const ControllerConfig& config);

// Reference at t (dispatch over the variant).
Reference<3, 2> reference_at(const TrajectoryVariant& trajectory, double t_s);
double duration_of(const TrajectoryVariant& trajectory);
// G(x, u) of the configured constraint.
double constraint_value(const ConstraintVariant& constraint, const Vec<3>& x, const Vec<2>& u);

// What validate_config checks, keeping the trajectory and U it builds on the way (Assumption 2
// is checked on them): validate() (bootstrap.hpp) hands them on, so nothing is built twice.
struct ConfigObjects {
  TrajectoryVariant trajectory;
  ConstraintVariant constraint;
};
std::expected<ConfigObjects, tclf::Error> check_config_rules(const FirmwareConfig& config);

// The chair's wheel geometry and wheel-speed limit, for the kinematics of
// core/robots/diff_drive.hpp.
DifferentialDriveGeometry geometry_of(const FirmwareConfig& config);

// The reference envelope E of [envelope].
ReferenceEnvelope envelope_of(const EnvelopeConfig& config);

// The start-up check that the configured [trajectory] lies inside E (and, with E's margin,
// inside U) over its whole duration: then alpha_max(E) covers it too. Samples the trajectory
// (core check_in_envelope); the reason says which bound it crosses, and when.
std::expected<void, ReferenceRefusal> check_trajectory_in_envelope(const FirmwareConfig& config);

}  // namespace tclf::firmware
