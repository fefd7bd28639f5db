#pragma once
// The simulation of paper Sec. 6.3: the wheeled robot (81) on the circle (99), r = 2 m,
// ω = π/4 rad/s, e(0) = (−3, −2, π/3) by default (sec63.hpp says why), β = 6, C = ‖L_g̃V‖²,
// Q = 0.25 (e1² + e2² + 0.25 sin² e3), classical RK4 at 1 ms with the input held over each step,
// T = 20 s, for the four controllers of Sec. 6.3–6.4. Tool code: the series live on the heap.
#include <array>
#include <cstddef>
#include <optional>
#include <string_view>
#include <vector>

#include "tclf/core/types.hpp"
#include "tclf/paper/sec63.hpp"

namespace tclf::paper {

enum class ControllerKind { proposed, sontag, norm_constrained, scaled_sontag };

inline constexpr std::array<ControllerKind, 4> kAllControllers{
    ControllerKind::proposed, ControllerKind::sontag, ControllerKind::norm_constrained,
    ControllerKind::scaled_sontag};

// The key used in metrics.json and as the CSV file name.
[[nodiscard]] std::string_view key(ControllerKind kind);
// What the paper calls it.
[[nodiscard]] std::string_view description(ControllerKind kind);
// The controller whose key() is `name`, if any.
[[nodiscard]] std::optional<ControllerKind> controller_from_key(std::string_view name);

[[nodiscard]] inline Vec<3> to_vec(const std::array<double, 3>& a) { return {a[0], a[1], a[2]}; }

struct Sec63Setup {
  double radius_m = kCircleRadius_m;
  double omega_radps = kCircleOmega_radps;
  Vec<3> e0 = to_vec(kE0);  // x(0) = e(0) + x_d(0)
  double beta = kBeta;
  double c_gain = kCGain;  // C = c_gain ‖L_g̃V‖²
  double dt_s = kDt_s;
  double duration_s = kDuration_s;
  // A step counts as a violation when ‖u‖ > β (1 + tolerance): commands put exactly on the
  // circle ‖u‖ = β by (97) may land a rounding error outside it.
  double violation_tolerance = 1e-9;
};

struct SeriesPoint {
  double t = 0.0;
  double e1 = 0.0;
  double e2 = 0.0;
  double e3 = 0.0;
  double u1 = 0.0;
  double u2 = 0.0;
  double u_norm = 0.0;
  double e_norm = 0.0;
  double V = 0.0;
  double mu = 0.0;
};

struct Metrics {
  double max_input_norm = 0.0;
  double iae_error_norm = 0.0;    // ∫₀ᵀ ‖e‖ dt, trapezoid over every step
  double final_error_norm = 0.0;  // ‖e(T)‖
  long constraint_violation_steps = 0;
  // Extras.
  // Last time ‖e‖ crossed below 0.1, 0.01, 0.001 (−1: never; 0: it started below).
  double time_error_below_0p1_s = -1.0;
  double time_error_below_0p01_s = -1.0;
  double time_error_below_0p001_s = -1.0;
  double ise_error_norm = 0.0;  // ∫₀ᵀ ‖e‖² dt
  double max_mu = 0.0;
  long steps = 0;
};

struct RunResult {
  ControllerKind kind = ControllerKind::proposed;
  std::vector<SeriesPoint> series;  // every step from t = 0 to t = T inclusive
  Metrics metrics;
};

[[nodiscard]] RunResult simulate_sec63(ControllerKind kind, const Sec63Setup& setup = {});

}  // namespace tclf::paper
