#pragma once
// NMPC for the unicycle (81) as a multiple-shooting NLP, with exact first and second derivatives.
// Plain C++ (no IPOPT types) so the derivatives can be tested against finite differences.
//
// Variables, interleaved per stage: w = [x_0 y_0 θ_0 v_0 ω_0 | x_1 ... | ... | x_N y_N θ_N].
// Dynamics: s_{k+1} = F(s_k, u_k), the "midpoint heading" discretisation of (81) under ZOH:
//   x+ = x + T v cos(θ + T ω / 2),  y+ = y + T v sin(θ + T ω / 2),  θ+ = θ + T ω.
// The heading update is exact, and so is the chord direction of the arc; the chord length is off by
// the factor sinc(Tω/2) (0.04 % at ω = 2 rad/s, T = 50 ms), far below the 1 ms plant's effect.
// Cost: Σ_k ‖s_k − x_d(t_k)‖²_Wx + ‖u_k − u_r(t_k)‖²_Wu + ‖s_N − x_d(t_N)‖²_Wf.
// Input constraint per stage, G(u) ≤ 0 with exact gradient and Hessian, built from core's own
// constraint objects so the NMPC sees exactly the set the TCLF controllers see:
//   paper:      BallConstraint, ‖u‖²/β² − 1 (82)
//   wheelchair: Intersection<AsymmetricSpeedConstraint, WheelSpeedConstraint>, the log-sum-exp
//               G = (1/κ) log Σ exp(κ G_i); its Hessian is
//               Σ w_i ∇²G_i + κ (Σ w_i ∇G_i ∇G_iᵀ − ∇G ∇Gᵀ), w = softmax(κ G_i).
#include <array>
#include <cstddef>
#include <vector>

#include "tclf/core/constraints/ball.hpp"
#include "tclf/core/constraints/ellipse.hpp"
#include "tclf/core/constraints/wheel_speed.hpp"

namespace tclf::bench {

struct NmpcConstraint {
  enum class Kind { ball, wheelchair };
  Kind kind = Kind::ball;
  BallConstraint<3, 2> ball{6.0};
  AsymmetricSpeedConstraint<3> speed{};
  WheelSpeedConstraint<3> wheels{};
  double kappa = 20.0;  // of core's Intersection

  // The same constraint as a value of G: ≤ 0 admissible (for reports, any method's command).
  [[nodiscard]] double G(double v, double omega) const;
};

struct NmpcWeights {
  std::array<double, 3> state{10.0, 10.0, 1.0};
  std::array<double, 2> input{0.1, 0.1};
  std::array<double, 3> terminal{50.0, 50.0, 5.0};
};

struct NmpcStageReference {
  std::array<double, 3> x_d{};
  std::array<double, 2> u_r{};
};

class NmpcProblem {
 public:
  NmpcProblem(int horizon, double sample_s, const NmpcConstraint& constraint,
              const NmpcWeights& weights);

  [[nodiscard]] int horizon() const { return horizon_; }
  [[nodiscard]] double sample_s() const { return sample_s_; }
  [[nodiscard]] const NmpcConstraint& constraint() const { return constraint_; }
  [[nodiscard]] int n() const { return 5 * horizon_ + 3; }
  // Input inequalities per stage (one smooth G for both sets).
  [[nodiscard]] static int n_input_rows() { return 1; }
  [[nodiscard]] int rows_per_stage() const { return 3 + n_input_rows(); }
  [[nodiscard]] int m() const { return rows_per_stage() * horizon_; }
  [[nodiscard]] int nnz_jac() const { return (13 + 2 * n_input_rows()) * horizon_; }
  [[nodiscard]] int nnz_hess() const { return 8 * horizon_ + 3; }
  [[nodiscard]] static int state_index(int k) { return 5 * k; }
  [[nodiscard]] static int input_index(int k) { return 5 * k + 3; }

  // references[k], k = 0..N (u_r of stage N unused); x0 = measured state (fixed variables).
  void set_reference(const std::vector<NmpcStageReference>& references);
  void set_initial_state(const std::array<double, 3>& x0) { x0_ = x0; }
  [[nodiscard]] const std::array<double, 3>& initial_state() const { return x0_; }

  void bounds(double* x_l, double* x_u, double* g_l, double* g_u) const;
  [[nodiscard]] double f(const double* w) const;
  void grad_f(const double* w, double* grad) const;
  void g(const double* w, double* g_out) const;
  void jac_structure(int* rows, int* cols) const;
  void jac_values(const double* w, double* values) const;
  void hess_structure(int* rows, int* cols) const;  // lower triangle
  void hess_values(const double* w, double obj_factor, const double* lambda, double* values) const;

  // Input inequality `row` of one stage and its derivatives (value ≤ 0 is feasible).
  [[nodiscard]] double input_g(int row, double v, double omega) const;
  void input_grad(int row, double v, double omega, double* grad) const;
  void input_hess(int row, double v, double omega, double* hess_vv_vw_ww) const;

 private:
  int horizon_;
  double sample_s_;
  NmpcConstraint constraint_;
  NmpcWeights weights_;
  std::vector<NmpcStageReference> ref_;
  std::array<double, 3> x0_{};
};

}  // namespace tclf::bench
