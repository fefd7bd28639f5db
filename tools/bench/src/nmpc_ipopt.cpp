#include "tclf/bench/nmpc_ipopt.hpp"

#include <IpIpoptApplication.hpp>
#include <IpSolveStatistics.hpp>
#include <IpTNLP.hpp>
#include <algorithm>
#include <chrono>

namespace tclf::bench {
// Named, not anonymous: NmpcIpopt::Impl holds the adapter (GCC -Wsubobject-linkage once this
// file is part of a unity batch).
namespace detail {

using Ipopt::Index;
using Ipopt::Number;

// The TNLP adapter: forwards to NmpcProblem and keeps the warm-start iterate.
class NmpcTnlp : public Ipopt::TNLP {
 public:
  explicit NmpcTnlp(NmpcProblem* problem) : problem_(problem) {
    const auto n = static_cast<std::size_t>(problem->n());
    const auto m = static_cast<std::size_t>(problem->m());
    w_.assign(n, 0.0);
    z_l_.assign(n, 0.0);
    z_u_.assign(n, 0.0);
    lambda_.assign(m, 0.0);
  }

  bool get_nlp_info(Index& n, Index& m, Index& nnz_jac_g, Index& nnz_h_lag,
                    IndexStyleEnum& index_style) override {
    n = problem_->n();
    m = problem_->m();
    nnz_jac_g = problem_->nnz_jac();
    nnz_h_lag = problem_->nnz_hess();
    index_style = C_STYLE;
    return true;
  }
  bool get_bounds_info(Index, Number* x_l, Number* x_u, Index, Number* g_l, Number* g_u) override {
    problem_->bounds(x_l, x_u, g_l, g_u);
    return true;
  }
  bool get_starting_point(Index n, bool init_x, Number* x, bool init_z, Number* z_L, Number* z_U,
                          Index m, bool init_lambda, Number* lambda) override {
    if (init_x) std::copy_n(w_.data(), n, x);
    if (init_z) {
      std::copy_n(z_l_.data(), n, z_L);
      std::copy_n(z_u_.data(), n, z_U);
    }
    if (init_lambda) std::copy_n(lambda_.data(), m, lambda);
    return true;
  }
  bool eval_f(Index, const Number* x, bool, Number& obj_value) override {
    obj_value = problem_->f(x);
    return true;
  }
  bool eval_grad_f(Index, const Number* x, bool, Number* grad_f) override {
    problem_->grad_f(x, grad_f);
    return true;
  }
  bool eval_g(Index, const Number* x, bool, Index, Number* g) override {
    problem_->g(x, g);
    return true;
  }
  bool eval_jac_g(Index, const Number* x, bool, Index, Index, Index* i_row, Index* j_col,
                  Number* values) override {
    if (values == nullptr) {
      problem_->jac_structure(i_row, j_col);
    } else {
      problem_->jac_values(x, values);
    }
    return true;
  }
  bool eval_h(Index, const Number* x, bool, Number obj_factor, Index, const Number* lambda, bool,
              Index, Index* i_row, Index* j_col, Number* values) override {
    if (values == nullptr) {
      problem_->hess_structure(i_row, j_col);
    } else {
      problem_->hess_values(x, obj_factor, lambda, values);
    }
    return true;
  }
  void finalize_solution(Ipopt::SolverReturn, Index n, const Number* x, const Number* z_L,
                         const Number* z_U, Index m, const Number*, const Number* lambda, Number,
                         const Ipopt::IpoptData*, Ipopt::IpoptCalculatedQuantities*) override {
    std::copy_n(x, n, w_.data());
    std::copy_n(z_L, n, z_l_.data());
    std::copy_n(z_U, n, z_u_.data());
    std::copy_n(lambda, m, lambda_.data());
  }

  // Shift the stored iterate one stage forward (the last stage is repeated) and put x_now at s_0.
  void shift(const std::array<double, 3>& x_now, bool first) {
    const int horizon = problem_->horizon();
    if (first) {
      // Cold start: hold x_now, inputs at the reference.
      for (int k = 0; k <= horizon; ++k) {
        for (int j = 0; j < 3; ++j) {
          w_[static_cast<std::size_t>(NmpcProblem::state_index(k) + j)] =
              x_now[static_cast<std::size_t>(j)];
        }
      }
      return;
    }
    auto shift_vec = [horizon](std::vector<double>& v, int stride) {
      // stride = values per stage
      for (int k = 0; k + 1 < horizon; ++k) {
        for (int j = 0; j < stride; ++j) {
          v[static_cast<std::size_t>(stride * k + j)] =
              v[static_cast<std::size_t>(stride * (k + 1) + j)];
        }
      }
    };
    shift_vec(w_, 5);
    // Stage N−1's input repeats; s_N = s_{N−1} shifted from s_N (already moved), keep old s_N.
    const std::size_t last = static_cast<std::size_t>(NmpcProblem::state_index(horizon));
    const std::size_t prev = static_cast<std::size_t>(NmpcProblem::state_index(horizon - 1));
    for (std::size_t j = 0; j < 3; ++j) w_[prev + j] = w_[last + j];
    shift_vec(z_l_, 5);
    shift_vec(z_u_, 5);
    shift_vec(lambda_, problem_->rows_per_stage());
    for (std::size_t j = 0; j < 3; ++j) w_[j] = x_now[j];
  }

  void reset_duals() {
    std::fill(z_l_.begin(), z_l_.end(), 0.0);
    std::fill(z_u_.begin(), z_u_.end(), 0.0);
    std::fill(lambda_.begin(), lambda_.end(), 0.0);
  }

  [[nodiscard]] std::array<double, 2> first_input() const { return {w_[3], w_[4]}; }

 private:
  NmpcProblem* problem_;
  std::vector<double> w_, z_l_, z_u_, lambda_;
};

}  // namespace detail

struct NmpcIpopt::Impl {
  NmpcProblem problem;
  Ipopt::SmartPtr<detail::NmpcTnlp> tnlp;
  Ipopt::SmartPtr<Ipopt::IpoptApplication> app;
  bool first = true;
  std::array<double, 2> last_u{};

  Impl(int horizon, double sample_s, const NmpcConstraint& constraint, const NmpcWeights& weights)
      : problem(horizon, sample_s, constraint, weights),
        tnlp(new detail::NmpcTnlp(&problem)),
        app(IpoptApplicationFactory()) {
    app->Options()->SetIntegerValue("print_level", 0);
    app->Options()->SetStringValue("sb", "yes");
    app->Options()->SetStringValue("hessian_approximation", "exact");
    app->Options()->SetStringValue("linear_solver", "mumps");
    app->Options()->SetNumericValue("tol", 1e-6);
    app->Options()->SetNumericValue("acceptable_tol", 1e-4);
    app->Options()->SetIntegerValue("max_iter", 200);
    app->Initialize();
  }

  void set_warm(bool warm) {
    if (warm) {
      app->Options()->SetStringValue("warm_start_init_point", "yes");
      app->Options()->SetNumericValue("warm_start_bound_push", 1e-6);
      app->Options()->SetNumericValue("warm_start_mult_bound_push", 1e-6);
      app->Options()->SetNumericValue("mu_init", 1e-4);
    } else {
      app->Options()->SetStringValue("warm_start_init_point", "no");
      app->Options()->SetNumericValue("mu_init", 1e-1);
    }
  }
};

NmpcIpopt::NmpcIpopt(int horizon, double sample_s, const NmpcConstraint& constraint,
                     const NmpcWeights& weights)
    : impl_(std::make_unique<Impl>(horizon, sample_s, constraint, weights)) {}

NmpcIpopt::~NmpcIpopt() = default;

const NmpcProblem& NmpcIpopt::problem() const { return impl_->problem; }

NmpcSolveResult NmpcIpopt::solve(const std::array<double, 3>& x_now,
                                 const std::vector<NmpcStageReference>& references) {
  Impl& s = *impl_;
  s.problem.set_reference(references);
  s.problem.set_initial_state(x_now);
  const bool warm = !s.first;
  s.tnlp->shift(x_now, s.first);
  s.set_warm(warm);

  NmpcSolveResult result;
  const auto t0 = std::chrono::steady_clock::now();
  Ipopt::ApplicationReturnStatus status = s.app->OptimizeTNLP(s.tnlp);
  bool ok = status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
  if (!ok && warm) {
    // A warm start can stall; retry once cold from the same primal guess.
    s.tnlp->reset_duals();
    s.set_warm(false);
    status = s.app->OptimizeTNLP(s.tnlp);
    ok = status == Ipopt::Solve_Succeeded || status == Ipopt::Solved_To_Acceptable_Level;
  }
  const auto t1 = std::chrono::steady_clock::now();
  result.solve_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(t1 - t0).count();
  result.status = static_cast<int>(status);
  result.solved = ok;
  Ipopt::SmartPtr<Ipopt::SolveStatistics> stats = s.app->Statistics();
  result.iterations = IsValid(stats) ? stats->IterationCount() : 0;
  if (ok) {
    result.u = s.tnlp->first_input();
    s.last_u = result.u;
  } else {
    result.u = s.last_u;  // hold the last solved input (it satisfied the constraint)
  }
  s.first = false;
  return result;
}

}  // namespace tclf::bench
