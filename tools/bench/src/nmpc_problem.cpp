#include "tclf/bench/nmpc_problem.hpp"

#include <algorithm>
#include <cmath>

#include "tclf/core/types.hpp"

namespace tclf::bench {
namespace {
constexpr double kInf = 1e19;  // IPOPT's default "no bound"

}  // namespace

NmpcProblem::NmpcProblem(int horizon, double sample_s, const NmpcConstraint& constraint,
                         const NmpcWeights& weights)
    : horizon_(horizon),
      sample_s_(sample_s),
      constraint_(constraint),
      weights_(weights),
      ref_(static_cast<std::size_t>(horizon + 1)) {}

void NmpcProblem::set_reference(const std::vector<NmpcStageReference>& references) {
  for (std::size_t k = 0; k < ref_.size() && k < references.size(); ++k) ref_[k] = references[k];
}

void NmpcProblem::bounds(double* x_l, double* x_u, double* g_l, double* g_u) const {
  for (int i = 0; i < n(); ++i) {
    x_l[i] = -kInf;
    x_u[i] = kInf;
  }
  for (int j = 0; j < 3; ++j) x_l[j] = x_u[j] = x0_[static_cast<std::size_t>(j)];  // s_0 = x(t)
  const int rows = rows_per_stage();
  for (int k = 0; k < horizon_; ++k) {
    for (int j = 0; j < 3; ++j) g_l[rows * k + j] = g_u[rows * k + j] = 0.0;  // dynamics
    for (int j = 3; j < rows; ++j) {
      g_l[rows * k + j] = -kInf;
      g_u[rows * k + j] = 0.0;  // G(u_k) ≤ 0
    }
  }
}

namespace {

// G, ∇G, ∇²G of the input set at u (x does not enter either set).
struct InputDerivatives {
  double G = 0.0;
  Vec<2> grad = Vec<2>::Zero();
  Mat<2, 2> hess = Mat<2, 2>::Zero();
};

InputDerivatives input_derivatives(const NmpcConstraint& c, const Vec<2>& u) {
  const Vec<3> x = Vec<3>::Zero();
  InputDerivatives d;
  if (c.kind == NmpcConstraint::Kind::ball) {
    d.G = c.ball.G(x, u);
    d.grad = c.ball.grad_u(x, u);
    d.hess = c.ball.hessian_u(x, u);
    return d;
  }
  const double g[2] = {c.speed.G(x, u), c.wheels.G(x, u)};
  const Vec<2> dg[2] = {c.speed.grad_u(x, u), c.wheels.grad_u(x, u)};
  const Mat<2, 2> hg[2] = {c.speed.hessian_u(x, u), c.wheels.hessian_u(x, u)};
  const double top = std::max(g[0], g[1]);
  const double e0 = std::exp(c.kappa * (g[0] - top));
  const double e1 = std::exp(c.kappa * (g[1] - top));
  const double w[2] = {e0 / (e0 + e1), e1 / (e0 + e1)};
  d.G = top + std::log(e0 + e1) / c.kappa;  // core's Intersection::G
  d.grad = w[0] * dg[0] + w[1] * dg[1];
  d.hess = w[0] * hg[0] + w[1] * hg[1] +
           c.kappa * (w[0] * dg[0] * dg[0].transpose() + w[1] * dg[1] * dg[1].transpose() -
                      d.grad * d.grad.transpose());
  return d;
}

}  // namespace

double NmpcConstraint::G(double v, double omega) const {
  return input_derivatives(*this, Vec<2>(v, omega)).G;
}

double NmpcProblem::input_g(int /*row*/, double v, double omega) const {
  return input_derivatives(constraint_, Vec<2>(v, omega)).G;
}

void NmpcProblem::input_grad(int /*row*/, double v, double omega, double* grad) const {
  const InputDerivatives d = input_derivatives(constraint_, Vec<2>(v, omega));
  grad[0] = d.grad(0);
  grad[1] = d.grad(1);
}

void NmpcProblem::input_hess(int /*row*/, double v, double omega, double* h) const {
  const InputDerivatives d = input_derivatives(constraint_, Vec<2>(v, omega));
  h[0] = d.hess(0, 0);
  h[1] = d.hess(1, 0);
  h[2] = d.hess(1, 1);
}

double NmpcProblem::f(const double* w) const {
  double cost = 0.0;
  for (int k = 0; k <= horizon_; ++k) {
    const auto& r = ref_[static_cast<std::size_t>(k)];
    const auto& ws = (k < horizon_) ? weights_.state : weights_.terminal;
    const double* s = w + state_index(k);
    for (std::size_t j = 0; j < 3; ++j) {
      const double d = s[j] - r.x_d[j];
      cost += ws[j] * d * d;
    }
    if (k < horizon_) {
      const double* u = w + input_index(k);
      for (std::size_t j = 0; j < 2; ++j) {
        const double d = u[j] - r.u_r[j];
        cost += weights_.input[j] * d * d;
      }
    }
  }
  return cost;
}

void NmpcProblem::grad_f(const double* w, double* grad) const {
  for (int k = 0; k <= horizon_; ++k) {
    const auto& r = ref_[static_cast<std::size_t>(k)];
    const auto& ws = (k < horizon_) ? weights_.state : weights_.terminal;
    const int is = state_index(k);
    for (std::size_t j = 0; j < 3; ++j) {
      grad[is + static_cast<int>(j)] = 2.0 * ws[j] * (w[is + static_cast<int>(j)] - r.x_d[j]);
    }
    if (k < horizon_) {
      const int iu = input_index(k);
      for (std::size_t j = 0; j < 2; ++j) {
        grad[iu + static_cast<int>(j)] =
            2.0 * weights_.input[j] * (w[iu + static_cast<int>(j)] - r.u_r[j]);
      }
    }
  }
}

void NmpcProblem::g(const double* w, double* g_out) const {
  const double T = sample_s_;
  const int rows = rows_per_stage();
  for (int k = 0; k < horizon_; ++k) {
    const double* s = w + state_index(k);
    const double* u = w + input_index(k);
    const double* s_next = w + state_index(k + 1);
    const double phi = s[2] + 0.5 * T * u[1];
    double* gk = g_out + rows * k;
    gk[0] = s[0] + T * u[0] * std::cos(phi) - s_next[0];
    gk[1] = s[1] + T * u[0] * std::sin(phi) - s_next[1];
    gk[2] = s[2] + T * u[1] - s_next[2];
    for (int j = 0; j < n_input_rows(); ++j) gk[3 + j] = input_g(j, u[0], u[1]);
  }
}

void NmpcProblem::jac_structure(int* rows, int* cols) const {
  int idx = 0;
  for (int k = 0; k < horizon_; ++k) {
    const int is = state_index(k);
    const int iu = input_index(k);
    const int in = state_index(k + 1);
    const int r = rows_per_stage() * k;
    // row x: x_k, θ_k, v_k, ω_k, x_{k+1}
    const int row_x[5] = {is, is + 2, iu, iu + 1, in};
    for (int c : row_x) rows[idx] = r, cols[idx++] = c;
    const int row_y[5] = {is + 1, is + 2, iu, iu + 1, in + 1};
    for (int c : row_y) rows[idx] = r + 1, cols[idx++] = c;
    const int row_t[3] = {is + 2, iu + 1, in + 2};
    for (int c : row_t) rows[idx] = r + 2, cols[idx++] = c;
    for (int j = 0; j < n_input_rows(); ++j) {
      rows[idx] = r + 3 + j, cols[idx++] = iu;
      rows[idx] = r + 3 + j, cols[idx++] = iu + 1;
    }
  }
}

void NmpcProblem::jac_values(const double* w, double* values) const {
  const double T = sample_s_;
  int idx = 0;
  for (int k = 0; k < horizon_; ++k) {
    const double* s = w + state_index(k);
    const double* u = w + input_index(k);
    const double phi = s[2] + 0.5 * T * u[1];
    const double c = std::cos(phi);
    const double sn = std::sin(phi);
    values[idx++] = 1.0;
    values[idx++] = -T * u[0] * sn;
    values[idx++] = T * c;
    values[idx++] = -0.5 * T * T * u[0] * sn;
    values[idx++] = -1.0;
    values[idx++] = 1.0;
    values[idx++] = T * u[0] * c;
    values[idx++] = T * sn;
    values[idx++] = 0.5 * T * T * u[0] * c;
    values[idx++] = -1.0;
    values[idx++] = 1.0;
    values[idx++] = T;
    values[idx++] = -1.0;
    for (int j = 0; j < n_input_rows(); ++j) {
      double grad[2];
      input_grad(j, u[0], u[1], grad);
      values[idx++] = grad[0];
      values[idx++] = grad[1];
    }
  }
}

// Per stage k < N, lower triangle: (x,x) (y,y) (θ,θ) (v,θ) (v,v) (ω,θ) (ω,v) (ω,ω); then the
// terminal (x,x) (y,y) (θ,θ).
void NmpcProblem::hess_structure(int* rows, int* cols) const {
  int idx = 0;
  for (int k = 0; k < horizon_; ++k) {
    const int is = state_index(k);
    const int th = is + 2;
    const int v = is + 3;
    const int om = is + 4;
    const int pairs[8][2] = {{is, is}, {is + 1, is + 1}, {th, th}, {v, th},
                             {v, v},   {om, th},         {om, v},  {om, om}};
    for (const auto& p : pairs) rows[idx] = p[0], cols[idx++] = p[1];
  }
  const int is = state_index(horizon_);
  for (int j = 0; j < 3; ++j) rows[idx] = is + j, cols[idx++] = is + j;
}

void NmpcProblem::hess_values(const double* w, double obj_factor, const double* lambda,
                              double* values) const {
  const double T = sample_s_;
  int idx = 0;
  for (int k = 0; k < horizon_; ++k) {
    const double* s = w + state_index(k);
    const double* u = w + input_index(k);
    const double phi = s[2] + 0.5 * T * u[1];
    const double c = std::cos(phi);
    const double sn = std::sin(phi);
    const double* lk = lambda + rows_per_stage() * k;
    const double l1 = lk[0];
    const double l2 = lk[1];
    // λ1 T v cos φ + λ2 T v sin φ = T v A(φ), A' = B, B' = −A, φ = θ + (T/2) ω:
    // H = −T v A a aᵀ + T B (a e_vᵀ + e_v aᵀ), a = (1, 0, T/2) over (θ, v, ω).
    const double A = l1 * c + l2 * sn;
    const double B = -l1 * sn + l2 * c;
    const double hphi = -T * u[0] * A;
    const double hvphi = T * B;
    const double a_om = 0.5 * T;
    double hin[3] = {0.0, 0.0, 0.0};  // Σ_j λ_j ∇²G_j over (vv, vω, ωω)
    for (int j = 0; j < n_input_rows(); ++j) {
      double hj[3];
      input_hess(j, u[0], u[1], hj);
      for (int i = 0; i < 3; ++i) hin[i] += lk[3 + j] * hj[i];
    }
    values[idx++] = obj_factor * 2.0 * weights_.state[0];
    values[idx++] = obj_factor * 2.0 * weights_.state[1];
    values[idx++] = obj_factor * 2.0 * weights_.state[2] + hphi;    // (θ,θ)
    values[idx++] = hvphi;                                          // (v,θ)
    values[idx++] = obj_factor * 2.0 * weights_.input[0] + hin[0];  // (v,v)
    values[idx++] = hphi * a_om;                                    // (ω,θ)
    values[idx++] = hvphi * a_om + hin[1];                          // (ω,v)
    values[idx++] = obj_factor * 2.0 * weights_.input[1] + hphi * a_om * a_om + hin[2];
  }
  for (std::size_t j = 0; j < 3; ++j) values[idx++] = obj_factor * 2.0 * weights_.terminal[j];
}

}  // namespace tclf::bench
