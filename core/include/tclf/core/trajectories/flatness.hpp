#pragma once
// Differential flatness of the unicycle (81): the position p(t) = (x, y) and its derivatives give
// the whole reference of Assumption 1. u1r = speed, u2r = curvature × speed = θ̇.
#include <cmath>

#include "tclf/core/reference.hpp"
#include "tclf/core/types.hpp"

namespace tclf {

// Position derivatives of a planar path at one instant.
struct FlatOutputs {
  Vec<2> p = Vec<2>::Zero();        // [m]
  Vec<2> p_dot = Vec<2>::Zero();    // [m/s]
  Vec<2> p_ddot = Vec<2>::Zero();   // [m/s²]
  Vec<2> p_dddot = Vec<2>::Zero();  // [m/s³]
};

// heading_rad must be atan2(ṗ) unwrapped (continuous in t); the caller owns the unwrapping.
// The speed must not vanish (the heading is undefined there).
[[nodiscard]] inline Reference<3, 2> reference_from_flat_outputs(const FlatOutputs& flat,
                                                                 double heading_rad) {
  const double vx = flat.p_dot(0);
  const double vy = flat.p_dot(1);
  const double ax = flat.p_ddot(0);
  const double ay = flat.p_ddot(1);
  const double speed2 = vx * vx + vy * vy;
  const double speed = std::sqrt(speed2);
  const double cross = vx * ay - vy * ax;                                // ṗ × p̈
  const double dot = vx * ax + vy * ay;                                  // ṗ · p̈
  const double cross_dot = vx * flat.p_dddot(1) - vy * flat.p_dddot(0);  // d/dt (ṗ × p̈)

  Reference<3, 2> ref;
  const double u1r = speed;           // ẋ1d = u1r cos x3d, ẋ2d = u1r sin x3d  (83)
  const double u2r = cross / speed2;  // ẋ3d = u2r  (83)
  const double u1r_dot = dot / speed;
  const double u2r_dot = cross_dot / speed2 - 2.0 * cross * dot / (speed2 * speed2);
  ref.x_d << flat.p(0), flat.p(1), heading_rad;
  ref.x_d_dot << vx, vy, u2r;
  ref.x_d_ddot << ax, ay, u2r_dot;
  ref.u_r << u1r, u2r;
  ref.u_r_dot << u1r_dot, u2r_dot;
  return ref;
}

// Heading of v measured from the direction center_rad, in (center − π, center + π]: an unwrapped
// heading for any path whose heading stays within π of center_rad.
[[nodiscard]] inline double heading_around(const Vec<2>& v, double center_rad) {
  const double c = std::cos(center_rad);
  const double s = std::sin(center_rad);
  return center_rad + std::atan2(c * v(1) - s * v(0), c * v(0) + s * v(1));
}

}  // namespace tclf
