#pragma once
// Timed waypoints (t_i, x_i, y_i) joined by an interpolating quintic spline in x(t) and y(t),
// C⁴ at the waypoints, with p̈ = p⃛ = 0 at both ends. u_r = (speed, θ̇) needs ṗ, p̈ and u̇_r
// needs p⃛ (flatness.hpp), so u_r is C¹ everywhere, also at the knots and into the straight
// continuations past the ends, as Assumption 1 asks (a cubic spline's p⃛ jumps at every knot).
// Storage is fixed (kMaxWaypoints, std::array inside the object); build it once at load time with
// make(), never in the loop.
#include <array>
#include <cstddef>
#include <expected>
#include <span>

#include "tclf/core/error.hpp"
#include "tclf/core/reference.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

struct Waypoint {
  double t_s = 0.0;
  double x_m = 0.0;
  double y_m = 0.0;
};

class WaypointSplineTrajectory {
 public:
  static constexpr int N = 3;
  static constexpr int M = 2;
  static constexpr std::size_t kMaxWaypoints = 64;

  // Needs 2..kMaxWaypoints finite waypoints, the first at t = 0 s, times strictly increasing.
  // Rejects splines whose speed (nearly) vanishes, where the heading is undefined, and segments
  // whose heading turns by more than about 160° between two waypoints (add a waypoint there).
  [[nodiscard]] static std::expected<WaypointSplineTrajectory, Error> make(
      std::span<const Waypoint> waypoints);

  // Inside [0, duration_s()] the spline; outside, the straight line through the end point at the
  // end velocity (p̈ = p⃛ = 0 at the ends makes this C³ there).
  [[nodiscard]] Reference<3, 2> reference(double t_s) const;
  [[nodiscard]] double duration_s() const { return times_s_[count_ - 1]; }
  [[nodiscard]] std::size_t size() const { return count_; }
  [[nodiscard]] Waypoint waypoint(std::size_t i) const { return {times_s_[i], x_[i].a, y_[i].a}; }

 private:
  struct Quintic {  // a + b τ + c τ² + d τ³ + e τ⁴ + f τ⁵, τ = t − t_i
    double a = 0.0;
    double b = 0.0;
    double c = 0.0;
    double d = 0.0;
    double e = 0.0;
    double f = 0.0;
  };

  WaypointSplineTrajectory() = default;
  [[nodiscard]] std::size_t segment(double t_s) const;
  [[nodiscard]] Vec<2> velocity(std::size_t seg, double tau_s) const;

  std::size_t count_ = 0;
  std::array<double, kMaxWaypoints> times_s_{};
  std::array<Quintic, kMaxWaypoints> x_{};  // entry count_ − 1 holds only the end value
  std::array<Quintic, kMaxWaypoints> y_{};
  std::array<double, kMaxWaypoints> heading_rad_{};  // unwrapped heading at each waypoint
};
static_assert(Trajectory<WaypointSplineTrajectory, 3, 2>);

}  // namespace tclf
