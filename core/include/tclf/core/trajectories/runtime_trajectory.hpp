#pragma once
// References given at run time, and the maths the firmware's reference interface rests on:
//   build_timed()        timed waypoints (t, x, y[, heading]) joined by the quintic spline
//   build_path()         an untimed path (x, y) + cruise speed, given a time law inside E
//   decelerate_to_stop() cancel: the same path from t0 on, slowing at the limit to v_min
//   check_join()         append: does the next reference start where the current one is?
// Every builder validates its request (reason codes of reference_reason.hpp) and the reference
// it built against the envelope E (envelope.hpp): on success u_r(t) and u̇1r(t) lie in E at
// every t in [0, duration], so Assumption 2 holds with E's margin once E ⊂ int U has been
// checked (check_envelope_inside), and the certificate of W by envelope applies.
//
// A RuntimeTrajectory is a geometry p(σ) (a quintic spline, 512 points) and a time law σ(τ):
//   timed: σ = τ (the spline is in time already);
//   path and cancel: σ(τ) is a C² piecewise quintic (Hermite) through up to 512 knots.
// Both are C⁴/C² where Assumption 1 needs x_d C² and u_r C¹ (u̇2r involves σ⃛ only along the
// tangent, where it cancels). The object is trivially copyable, fixed size (about 73 KB: see
// sizeof), and never allocates: build it off the real-time thread into a buffer, hand it over by
// copy; reference() is what the loop calls (O(log n), no heap). The builders need about 64 KB
// of stack (g++ 12 -O2 -fstack-usage: a 13 KB frame over the 50 KB spline solve or the 38 KB
// time law); run them on a thread with room for that.
//
// The time law of a path (the forward/backward passes of WPILib's TrajectoryParameterizer, made
// C¹ in speed): on a uniform arc-length grid, the speed limit v²_lim(s) = min(cruise²,
// (ω_plan/|κ(s)|)²) is eroded (sliding minimum over a window w), the passes enforce
// Δ(v²) ≤ 2 a_plan Δs forward and ≥ −2 d_plan Δs backward from pinned ends, and the result is
// averaged over the same window w. Averaging keeps the slopes, so dv/dt = ½ d(v²)/ds stays in
// [−d_plan, a_plan]; averaging an eroded bound stays under the bound, so v ≤ ω_plan/|κ| and
// v ≤ cruise (past a start above the cruise, which slows to it at d_plan); and the average of
// a continuous function is C¹, so the acceleration is continuous (u_r C¹). The ends are pinned: v =
// v_start, v̇ = 0 at s = 0, v = v_end, v̇ = 0 at s = L. A path starts and ends at v_min by default
// (never at rest, u1r ≥ v_min > 0), and straight (the geometry's end conditions give κ = 0): two
// references joined end to start with equal position, heading and speed are C¹ in u_r across the
// join.
#include <array>
#include <cstddef>
#include <cstdint>
#include <expected>
#include <span>

#include "tclf/core/angle.hpp"
#include "tclf/core/reference.hpp"
#include "tclf/core/trajectories/envelope.hpp"
#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/core/trajectories/waypoint_spline.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

inline constexpr std::size_t kMaxReferencePoints = 512;

struct TimedWaypoint {
  double t_s = 0.0;  // relative to the reference's start: the first point is at t = 0
  double x_m = 0.0;  // map frame
  double y_m = 0.0;
  // Optional heading at this point. A heading is not a free input of the unicycle (81): the
  // reference heading is the direction of travel (2). A given heading is therefore checked
  // against the spline's direction of travel there (TimedOptions::heading_tolerance_rad), not
  // imposed; a mismatch is refused (heading_inconsistent) with both angles in the message.
  double heading_rad = 0.0;
  bool has_heading = false;
};

struct PathPoint {
  double x_m = 0.0;
  double y_m = 0.0;
};

struct TimedOptions {
  double heading_tolerance_rad = 0.2;
  EnvelopeCheckOptions check{};
};

struct PathOptions {
  double cruise_mps = 0.5;  // in [v_min, v_max]
  double start_mps = 0.0;   // speed at the first point, up to v_max (above cruise: it slows to
                            // it); 0 = v_min (append: the current end speed)
  double end_mps = 0.0;     // speed at the last point; 0 = v_min
  // Width w of the acceleration blend (see above): the acceleration ramps between 0 and its
  // limit over about w of path, so the jerk is about a·v/w.
  double smoothing_m = 0.3;
  // Fraction of yaw_rate_max, accel_max and decel_max the plan leaves unused, for the
  // interpolation between grid knots (the result is checked against the full E).
  double plan_margin = 0.05;
  EnvelopeCheckOptions check{};
};

struct CancelOptions {
  double smoothing_m = 0.3;
  double plan_margin = 0.05;
  EnvelopeCheckOptions check{};
};

// Tolerances of check_join (the firmware's append; defaults suit a 10 ms loop).
struct JoinTolerances {
  double position_m = 0.02;
  double heading_rad = 0.02;
  double speed_mps = 0.02;       // |Δu1r|
  double yaw_rate_radps = 0.05;  // |Δu2r|
};

// σ(τ) of a RuntimeTrajectory: knots (τ_k, σ_k, σ̇_k, σ̈_k) joined by quintic Hermite pieces
// (C² in τ); identity when count == 0. Outside [τ_0, τ_last] it continues at the end's σ̇.
struct TimeLaw {
  static constexpr std::size_t kMaxKnots = 512;
  struct Value {
    double sigma = 0.0;
    double sigma_dot = 1.0;
    double sigma_ddot = 0.0;
    double sigma_dddot = 0.0;
  };
  std::size_t count = 0;
  std::array<double, kMaxKnots> tau_s{};
  std::array<double, kMaxKnots> sigma{};
  std::array<double, kMaxKnots> sigma_dot{};
  std::array<double, kMaxKnots> sigma_ddot{};

  [[nodiscard]] Value at(double tau_s) const;
  [[nodiscard]] double duration_s() const { return count == 0 ? 0.0 : tau_s[count - 1]; }
};

class RuntimeTrajectory {
 public:
  static constexpr int N = 3;
  static constexpr int M = 2;
  using Geometry = BasicWaypointSpline<kMaxReferencePoints>;
  enum class Kind : std::uint8_t { empty, timed, path };

  // Empty: reference() is NaN (the controller's non-finite check stops the chair).
  RuntimeTrajectory() = default;

  [[nodiscard]] Reference<3, 2> reference(double t_s) const;
  [[nodiscard]] double duration_s() const;
  [[nodiscard]] Kind kind() const { return kind_; }
  [[nodiscard]] bool empty() const { return kind_ == Kind::empty; }
  // The number of points the reference was built from, and its law's knots (0 when timed).
  [[nodiscard]] std::size_t size() const { return geometry_.size(); }
  [[nodiscard]] std::size_t law_knots() const { return law_.count; }
  // Empties the reference in place (no 73 KB temporary).
  void clear() {
    geometry_.clear();
    law_.count = 0;
    kind_ = Kind::empty;
  }

 private:
  friend std::expected<void, ReferenceRefusal> build_timed(std::span<const TimedWaypoint>,
                                                           const ReferenceEnvelope&,
                                                           const TimedOptions&, RuntimeTrajectory&);
  friend std::expected<void, ReferenceRefusal> build_path(std::span<const PathPoint>,
                                                          const ReferenceEnvelope&,
                                                          const PathOptions&, RuntimeTrajectory&);
  friend std::expected<void, ReferenceRefusal> decelerate_to_stop(RuntimeTrajectory&, double,
                                                                  const ReferenceEnvelope&,
                                                                  const CancelOptions&);

  Geometry geometry_{};
  TimeLaw law_{};
  Kind kind_ = Kind::empty;
};

// Timed waypoints → out. Refuses: empty, too_few_points, too_many_points, non_finite,
// time_not_increasing, time_not_starting_at_zero, zero_length (two consecutive points at the
// same place: the chair would have to stop), reverses, spline_ill_conditioned, turn_too_sharp,
// heading_inconsistent, and any bound of E (speed_below/above, yaw_rate, accel) at any sample.
// On failure out is empty.
[[nodiscard]] std::expected<void, ReferenceRefusal> build_timed(
    std::span<const TimedWaypoint> points, const ReferenceEnvelope& envelope,
    const TimedOptions& options, RuntimeTrajectory& out);

// Untimed path → out: the quintic spline through the points in chord length (C⁴ geometry, κ = 0
// at both ends) and the time law above. The plan keeps the speed under cruise and ω_plan/|κ|
// (ω_plan = (1 − plan_margin) yaw_rate_max; |κ| sampled every 1 cm on paths up to 160 m) and the
// acceleration in [−d_plan, a_plan]; it starts at start_mps and ends at end_mps (v_min by
// default) with zero acceleration. Guaranteed, and checked on the result, is E itself. Refuses:
// empty, too_few_points, too_many_points, non_finite, zero_length, reverses,
// spline_ill_conditioned, turn_too_sharp, cruise_speed_outside_envelope, curvature_outside_envelope
// (a turn tighter than v_min / yaw_rate_max), path_too_short (the start/end speeds cannot be joined
// within the limits), envelope_invalid, and any bound of E at any sample. On failure out is empty.
[[nodiscard]] std::expected<void, ReferenceRefusal> build_path(std::span<const PathPoint> points,
                                                               const ReferenceEnvelope& envelope,
                                                               const PathOptions& options,
                                                               RuntimeTrajectory& out);

// Cancel, in place: from t0_s of traj on, the same path (the same geometry), with the speed
// decreasing from u1r(t0) to v_min at decel_max·(1 − plan_margin) (continuous acceleration, 0 at
// both ends) and then ending. Afterwards traj(τ) = the old traj's path at time τ after t0:
// traj.reference(0) has the old x_d(t0), u_r(t0) (u̇1r is 0 where the old one may not be), and
// duration_s() is when v_min is reached. The firmware swaps it in at t0 and, at its end, its
// controlled stop (STOPPING, limits.accel_mps2) takes the last v_min to rest, within
// v_min²/(2·accel) of path. If the path ends first, the reference continues straight along the
// end tangent (the geometry's continuation). Refuses time_outside_reference (t0 not in
// [0, duration]) and cancel_infeasible (no such deceleration stays inside E, e.g. at the yaw
// limit in a tightening turn: stop with the controlled stop instead); traj is unchanged then.
[[nodiscard]] std::expected<void, ReferenceRefusal> decelerate_to_stop(
    RuntimeTrajectory& traj, double t0_s, const ReferenceEnvelope& envelope,
    const CancelOptions& options);

// Append: next must start (its t = 0) where current is at t_join_s (usually its duration), within
// the tolerances: position (join_position), heading (join_heading) and u_r (join_input).
// time_outside_reference when t_join_s is not in [0, current's duration].
template <class A, class B>
requires Trajectory<A, 3, 2> && Trajectory<B, 3, 2>
[[nodiscard]] std::expected<void, ReferenceRefusal> check_join(const A& current, double t_join_s,
                                                               const B& next,
                                                               const JoinTolerances& tol) {
  const double end_s = static_cast<double>(current.duration_s());
  if (!(t_join_s >= 0.0) || !(t_join_s <= end_s)) {
    return std::unexpected(ReferenceRefusal::make(
        ReferenceReason::time_outside_reference,
        "join time %.3f s is outside the current reference [0, %.3f] s", t_join_s, end_s));
  }
  const Reference<3, 2> a = current.reference(t_join_s);
  const Reference<3, 2> b = next.reference(0.0);
  const double gap_m = (b.x_d.head<2>() - a.x_d.head<2>()).norm();
  if (!(gap_m <= tol.position_m)) {
    return std::unexpected(ReferenceRefusal::make(
        ReferenceReason::join_position,
        "the next reference starts %.3f m from where the current one is at t = %.3f s "
        "(tolerance %.3f m): start it at (%.3f, %.3f)",
        gap_m, t_join_s, tol.position_m, a.x_d(0), a.x_d(1)));
  }
  const double turn_rad = wrap_angle(b.x_d(2) - a.x_d(2));
  if (!(std::abs(turn_rad) <= tol.heading_rad)) {
    return std::unexpected(ReferenceRefusal::make(
        ReferenceReason::join_heading,
        "the next reference starts heading %.3f rad, the current one heads %.3f rad at the join "
        "(tolerance %.3f rad): start along the current direction",
        b.x_d(2), a.x_d(2), tol.heading_rad));
  }
  if (!(std::abs(b.u_r(0) - a.u_r(0)) <= tol.speed_mps) ||
      !(std::abs(b.u_r(1) - a.u_r(1)) <= tol.yaw_rate_radps)) {
    return std::unexpected(ReferenceRefusal::make(
        ReferenceReason::join_input,
        "the next reference starts at (v, w) = (%.3f m/s, %.3f rad/s), the current one is at "
        "(%.3f m/s, %.3f rad/s) (tolerances %.3f m/s, %.3f rad/s): match its start speed",
        b.u_r(0), b.u_r(1), a.u_r(0), a.u_r(1), tol.speed_mps, tol.yaw_rate_radps));
  }
  return {};
}

static_assert(Trajectory<RuntimeTrajectory, 3, 2>);

}  // namespace tclf
