// The certified region W: the Remark 11 bound V <= V̄, the α_max estimate on a coarse grid with a
// short validation, and the program writing region.json.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <numbers>
#include <random>
#include <sstream>
#include <string>

#include "tclf/bench/scenarios.hpp"
#include "tclf/region/region.hpp"

namespace {

using namespace tclf;
using namespace tclf::bench;
using namespace tclf::region;

template <class Trajectory>
void check_v_bar(const Trajectory& trajectory, double period_s) {
  const RegionProblem<Trajectory, PaperConstraint> p(trajectory, PaperConstraint{6.0},
                                                     UnicycleTclf{}, ProposedParams{}, period_s);
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::uniform_real_distribution<double> t(0.0, period_s);
  double tightest = 1e300;
  for (int i = 0; i < 200000; ++i) {
    const double scale = std::pow(10.0, 2.0 * u(rng));  // 0.01 .. 100
    const Vec<3> e(scale * u(rng), scale * u(rng), std::numbers::pi * u(rng));
    const double ti = t(rng);
    const double V = UnicycleTclf::V(e, trajectory.reference(ti));
    const double vb = p.v_bar(e);
    ASSERT_LE(V, vb * (1 + 1e-12) + 1e-12) << "e = " << e.transpose() << " t = " << ti;
    if (vb > 1e-6) tightest = std::min(tightest, (vb - V) / vb);
  }
  EXPECT_LT(tightest, 0.05);  // and the bound is not loose everywhere
}

TEST(RemarkElevenBound, VBelowVBarOnTheCircle) { check_v_bar(CircleTrajectory{}, 8.0); }

TEST(RemarkElevenBound, VBelowVBarOnTheLemniscate) {
  const WheelchairScenario s;
  check_v_bar(s.trajectory, s.period_s);
}

TEST(RegionEstimate, CoarseGridAndShortValidationOnThePaperScenario) {
  const PaperScenario s;
  const RegionProblem<CircleTrajectory, PaperConstraint> p(s.trajectory, s.constraint, s.tclf,
                                                           s.params, s.period_s);
  const GridResult g = p.scan(GridOptions{9, 4}, p.cap());
  EXPECT_GT(g.evaluated, 0);
  EXPECT_GT(g.alpha, 0.0);
  EXPECT_LE(g.alpha, p.cap());
  ValidationOptions v;
  v.inside_runs = 4;
  v.outside_runs = 2;
  v.sim_s = 4.0;
  v.converged_error = 0.5;
  const ValidationResult r = p.validate(0.9 * g.alpha, v);
  EXPECT_EQ(r.inside_runs, 4);
  EXPECT_EQ(r.inside_vdot_violations, 0);
  EXPECT_EQ(r.inside_constraint_violations, 0);
}

TEST(RegionEstimate, ConditionFailsWhereTheControlCannotHelp) {
  // A tiny ball: almost no authority beyond u_r, so F >= 0 must show up and α must drop below c2.
  const CircleTrajectory tr{};
  const RegionProblem<CircleTrajectory, PaperConstraint> p(tr, PaperConstraint{1.7}, UnicycleTclf{},
                                                           ProposedParams{}, 8.0);
  const GridResult g = p.scan(GridOptions{11, 4}, p.cap());
  EXPECT_GT(g.violating, 0);
  EXPECT_LT(g.alpha, p.cap());
  EXPECT_GE(p.F(g.worst.t, g.worst.e), 0.0);
}

std::string slurp(const std::string& path) {
  std::ifstream f(path);
  std::stringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(RegionProgram, QuickRunWritesRegionJson) {
  const std::string dir = ::testing::TempDir() + "tclf_region_quick";
  const std::string cmd =
      std::string(TCLF_ESTIMATE_REGION_EXE) + " --scenario paper --quick --out " + dir;
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  const std::string json = slurp(dir + "/region.json");
  for (const char* key :
       {"\"alpha_max\"", "\"validation\"", "\"inside_runs\"", "\"inside_failures\": 0",
        "\"outside_runs\"", "\"outside_failures\"", "\"outside_reverse_tracking\""}) {
    EXPECT_NE(json.find(key), std::string::npos) << key;
  }
  EXPECT_FALSE(slurp(dir + "/slices.csv").empty());
}

}  // namespace
