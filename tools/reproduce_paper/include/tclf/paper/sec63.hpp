#pragma once
// The constants of the paper's simulation, Sec. 6.3, in one place: tools/reproduce_paper and the
// paper scenario of tools/bench (scenarios.hpp) both read them from here.
//
// The extracted paper text loses its minus signs. It prints "e(0) = [3, 2, π/3] (or equivalently,
// x(0) = [3, 4, π/3])"; with x_d(0) = (0, −r, 0) = (0, −2, 0) from the circle (99),
// x(0) = e(0) + x_d(0) forces e2 = −2 and x2 = −4. Of the four readings (±3, −2, ±π/3) only
// e1 = −3 makes every claim of Sec. 6.4 hold (tests/tools/test_paper_claims.cpp checks both
// e3 = ±π/3), so the reproduced case is e(0) = (−3, −2, π/3), x(0) = (−3, −4, π/3), with
// e3 = −π/3 as the second case.
#include <array>
#include <numbers>

namespace tclf::paper {

inline constexpr double kCircleRadius_m = 2.0;                      // (99)
inline constexpr double kCircleOmega_radps = std::numbers::pi / 4;  // (99)
inline constexpr double kBeta = 6.0;                                // ‖u‖ ≤ β (82)
inline constexpr double kCGain = 1.0;  // C(L_g̃V) = ‖L_g̃V‖², Sec. 6.3
inline constexpr double kDt_s = 1e-3;  // RK4, input held over each step
inline constexpr double kDuration_s = 20.0;
// One lap of the circle, 2π/ω.
inline constexpr double kCirclePeriod_s = 2.0 * std::numbers::pi / kCircleOmega_radps;
// Q(e) = 0.25 (e1² + e2² + 0.25 sin² e3) of Sec. 6.3 is UnicycleTclf's default.

// e(0) of Sec. 6.3 (the paper's case) and the second reading with e3 = −π/3.
inline constexpr std::array<double, 3> kE0{-3.0, -2.0, std::numbers::pi / 3};
inline constexpr std::array<double, 3> kE0HeadingMinus{-3.0, -2.0, -std::numbers::pi / 3};
// NOT the paper's case: the sign-less text read literally. Kept as an extra test case, since it
// shows the reverse-tracking risk of the TCLF (87) and a different IAE ordering.
inline constexpr std::array<double, 3> kE0LiteralText{3.0, 2.0, std::numbers::pi / 3};

}  // namespace tclf::paper
