// Smoke and correctness tests of the comparison tools: NMPC derivatives against finite
// differences, a short NMPC closed loop, Kanayama's saturation landing in U, and the comparison
// program writing its JSON.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "tclf/bench/closed_loop.hpp"
#include "tclf/bench/nmpc_ipopt.hpp"
#include "tclf/bench/nmpc_problem.hpp"
#include "tclf/bench/scenarios.hpp"
#include "tclf/core/baselines/kanayama.hpp"

namespace {

using namespace tclf;
using namespace tclf::bench;

NmpcProblem make_problem(const NmpcConstraint& c, unsigned seed, std::vector<double>& w) {
  const int horizon = 5;
  NmpcProblem p(horizon, 0.05, c, NmpcWeights{});
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  std::vector<NmpcStageReference> refs(horizon + 1);
  for (auto& r : refs) {
    r.x_d = {d(rng), d(rng), d(rng)};
    r.u_r = {0.3 * d(rng), 0.3 * d(rng)};
  }
  p.set_reference(refs);
  p.set_initial_state({0.1, 0.2, 0.3});
  w.resize(static_cast<std::size_t>(p.n()));
  for (int k = 0; k <= horizon; ++k) {
    for (int j = 0; j < 3; ++j) w[static_cast<std::size_t>(5 * k + j)] = d(rng);
    if (k < horizon) {  // inputs well inside both sets
      w[static_cast<std::size_t>(5 * k + 3)] = 0.4 * d(rng);
      w[static_cast<std::size_t>(5 * k + 4)] = 0.4 * d(rng);
    }
  }
  return p;
}

void check_derivatives(const NmpcConstraint& c) {
  std::vector<double> w;
  const NmpcProblem p = make_problem(c, 3, w);
  const int n = p.n();
  const int m = p.m();
  const double h = 1e-6;
  // Gradient of f.
  std::vector<double> grad(static_cast<std::size_t>(n));
  p.grad_f(w.data(), grad.data());
  for (int i = 0; i < n; ++i) {
    std::vector<double> wp = w, wm = w;
    wp[static_cast<std::size_t>(i)] += h;
    wm[static_cast<std::size_t>(i)] -= h;
    const double fd = (p.f(wp.data()) - p.f(wm.data())) / (2 * h);
    EXPECT_NEAR(grad[static_cast<std::size_t>(i)], fd, 1e-5 * (1 + std::abs(fd))) << "df/dw" << i;
  }
  // Jacobian of g (dense from the sparse triplets).
  std::vector<int> rows(static_cast<std::size_t>(p.nnz_jac())), cols(rows.size());
  std::vector<double> vals(rows.size());
  p.jac_structure(rows.data(), cols.data());
  p.jac_values(w.data(), vals.data());
  std::vector<double> jac(static_cast<std::size_t>(n * m), 0.0);
  for (std::size_t k = 0; k < rows.size(); ++k) {
    jac[static_cast<std::size_t>(rows[k] * n + cols[k])] += vals[k];
  }
  std::vector<double> gp(static_cast<std::size_t>(m)), gm(static_cast<std::size_t>(m));
  for (int i = 0; i < n; ++i) {
    std::vector<double> wp = w, wm = w;
    wp[static_cast<std::size_t>(i)] += h;
    wm[static_cast<std::size_t>(i)] -= h;
    p.g(wp.data(), gp.data());
    p.g(wm.data(), gm.data());
    for (int r = 0; r < m; ++r) {
      const double fd =
          (gp[static_cast<std::size_t>(r)] - gm[static_cast<std::size_t>(r)]) / (2 * h);
      EXPECT_NEAR(jac[static_cast<std::size_t>(r * n + i)], fd, 1e-5 * (1 + std::abs(fd)))
          << "dg" << r << "/dw" << i;
    }
  }
  // Hessian of the Lagrangian against differences of its gradient.
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> d(-1.0, 1.0);
  std::vector<double> lambda(static_cast<std::size_t>(m));
  for (auto& l : lambda) l = d(rng);
  const double sigma = 0.7;
  auto grad_lagrangian = [&](const std::vector<double>& x) {
    std::vector<double> gl(static_cast<std::size_t>(n));
    p.grad_f(x.data(), gl.data());
    for (auto& v : gl) v *= sigma;
    std::vector<double> jv(vals.size());
    p.jac_values(x.data(), jv.data());
    for (std::size_t k = 0; k < rows.size(); ++k) {
      gl[static_cast<std::size_t>(cols[k])] += lambda[static_cast<std::size_t>(rows[k])] * jv[k];
    }
    return gl;
  };
  std::vector<int> hr(static_cast<std::size_t>(p.nnz_hess())), hc(hr.size());
  std::vector<double> hv(hr.size());
  p.hess_structure(hr.data(), hc.data());
  p.hess_values(w.data(), sigma, lambda.data(), hv.data());
  std::vector<double> hess(static_cast<std::size_t>(n * n), 0.0);
  for (std::size_t k = 0; k < hr.size(); ++k) {
    ASSERT_GE(hr[k], hc[k]) << "lower triangle only";
    hess[static_cast<std::size_t>(hr[k] * n + hc[k])] += hv[k];
    if (hr[k] != hc[k]) hess[static_cast<std::size_t>(hc[k] * n + hr[k])] += hv[k];
  }
  for (int i = 0; i < n; ++i) {
    std::vector<double> wp = w, wm = w;
    wp[static_cast<std::size_t>(i)] += h;
    wm[static_cast<std::size_t>(i)] -= h;
    const auto a = grad_lagrangian(wp);
    const auto b = grad_lagrangian(wm);
    for (int j = 0; j < n; ++j) {
      const double fd = (a[static_cast<std::size_t>(j)] - b[static_cast<std::size_t>(j)]) / (2 * h);
      EXPECT_NEAR(hess[static_cast<std::size_t>(j * n + i)], fd, 1e-4 * (1 + std::abs(fd)))
          << "H(" << j << "," << i << ")";
    }
  }
}

TEST(NmpcDerivatives, BallMatchFiniteDifferences) { check_derivatives(nmpc_ball(6.0)); }

TEST(NmpcDerivatives, WheelchairMatchFiniteDifferences) { check_derivatives(nmpc_wheelchair()); }

TEST(NmpcConstraint, WheelchairIsCoreIntersection) {
  const NmpcConstraint c = nmpc_wheelchair();
  const WheelchairConstraint core = make_wheelchair_constraint();
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> d(-2.0, 2.0);
  for (int i = 0; i < 200; ++i) {
    const Vec<2> u(d(rng), d(rng));
    EXPECT_NEAR(c.G(u(0), u(1)), core.G(Vec<3>::Zero(), u), 1e-12);
  }
}

TEST(NmpcClosedLoop, OneSecondOfThePaperScenarioStaysInsideU) {
  const PaperScenario s;
  NmpcIpopt nmpc(20, 0.05, s.nmpc_constraint());
  std::vector<NmpcStageReference> refs(21);
  int failures = 0;
  auto policy = [&](double t, const Vec<3>& x, const Reference<3, 2>&) {
    for (int k = 0; k <= 20; ++k) {
      const auto r = s.trajectory.reference(t + 0.05 * k);
      refs[static_cast<std::size_t>(k)] = {{r.x_d(0), r.x_d(1), r.x_d(2)}, {r.u_r(0), r.u_r(1)}};
    }
    const NmpcSolveResult res = nmpc.solve({x(0), x(1), x(2)}, refs);
    failures += res.solved ? 0 : 1;
    return pull_into_constraint(s.constraint, x, Vec<2>::Zero(), Vec<2>(res.u[0], res.u[1])).u;
  };
  const LoopMetrics m = run_closed_loop(s.trajectory, s.constraint, s.e0, 1.0, 0.05, policy);
  EXPECT_EQ(failures, 0);
  EXPECT_EQ(m.violation_steps, 0);
  EXPECT_EQ(m.control_updates, 20);
  EXPECT_LT(m.final_error_norm, s.e0.norm());  // it is tracking, not drifting away
}

TEST(Kanayama, SaturationLandsInU) {
  const PaperConstraint ball{6.0};
  const WheelchairConstraint chair = make_wheelchair_constraint();
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> d(-30.0, 30.0);
  for (int i = 0; i < 2000; ++i) {
    const Vec<3> x(d(rng), d(rng), d(rng));
    const Vec<2> raw(d(rng), d(rng));
    const auto a = saturate_radially(ball, x, raw);
    const auto b = saturate_radially(chair, x, raw);
    ASSERT_TRUE(a.ok && b.ok);
    EXPECT_LE(ball.G(x, a.u), 0.0);
    EXPECT_LE(chair.G(x, b.u), 0.0);
    // Radial: the same direction, shortened only when needed.
    EXPECT_NEAR(a.u(0) * raw(1) - a.u(1) * raw(0), 0.0, 1e-9 * raw.squaredNorm());
    if (ball.G(x, raw) <= 0.0) {
      EXPECT_EQ(a.scale, 1.0);
    }
  }
  const auto nan = saturate_radially(ball, Vec<3>::Zero(), Vec<2>(NAN, 1.0));
  EXPECT_FALSE(nan.ok);
  EXPECT_EQ(nan.u, Vec<2>::Zero());
}

TEST(Kanayama, ZeroErrorGivesTheReferenceInput) {
  const PaperScenario s;
  const auto ref = s.trajectory.reference(1.3);
  const Vec<2> u = kanayama_command(KanayamaGains{}, ref.x_d, ref);
  EXPECT_NEAR(u(0), ref.u_r(0), 1e-12);
  EXPECT_NEAR(u(1), ref.u_r(1), 1e-12);
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(CompareProgram, QuickRunWritesTheExpectedKeys) {
  const std::string out = ::testing::TempDir() + "tclf_compare_quick.json";
  const std::string cmd = std::string(TCLF_BENCH_COMPARE_EXE) + " --quick --out " + out;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string json = slurp(out);
  for (const char* key :
       {"\"scenarios\"", "\"paper\"", "\"wheelchair\"", "\"proposed\"", "\"proposed_generic\"",
        "\"sontag\"", "\"norm_constrained\"", "\"scaled_sontag\"", "\"kanayama_saturated\"",
        "\"nmpc_ipopt\"", "\"iae_error_norm\"", "\"max_constraint_value\"", "\"solve_ns_median\"",
        "\"solve_ns_max\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
  EXPECT_EQ(json.find("nan"), std::string::npos);
}

}  // namespace
