// The claims of paper Sec. 6.4, asserted on the reproduction of Sec. 6.3 (tools/reproduce_paper):
// the proposed controller (64) never leaves ‖u‖ ≤ β, the Sontag-type controller (10) does, the
// proposed controller tracks better than the norm-constrained one (103), and all four converge.
#include <gtest/gtest.h>

#include <array>
#include <map>

#include "tclf/paper/paper_sim.hpp"

namespace {

using tclf::paper::ControllerKind;
using tclf::paper::RunResult;

// The four 20 s runs take well under a second together; run them once for all tests.
const std::map<ControllerKind, RunResult>& runs() {
  static const std::map<ControllerKind, RunResult> results = [] {
    std::map<ControllerKind, RunResult> r;
    for (const auto kind : tclf::paper::kAllControllers) {
      r.emplace(kind, tclf::paper::simulate_sec63(kind));
    }
    return r;
  }();
  return results;
}

const tclf::paper::Metrics& metrics(ControllerKind kind) { return runs().at(kind).metrics; }

TEST(PaperClaims, SetupIsSec63) {
  const RunResult& r = runs().at(ControllerKind::proposed);
  ASSERT_EQ(r.series.size(), 20001u);  // t = 0, 1 ms, ..., 20 s
  EXPECT_DOUBLE_EQ(r.series.front().e1, 3.0);
  EXPECT_DOUBLE_EQ(r.series.front().e2, 2.0);
  EXPECT_NEAR(r.series.front().e3, 1.0471975511965976, 1e-15);
  EXPECT_NEAR(r.series.back().t, 20.0, 1e-12);
}

TEST(PaperClaims, ProposedNeverExceedsBeta) {
  EXPECT_EQ(metrics(ControllerKind::proposed).constraint_violation_steps, 0);
  EXPECT_LE(metrics(ControllerKind::proposed).max_input_norm, 6.0 * (1.0 + 1e-9));
}

TEST(PaperClaims, SontagTypeExceedsBeta) {
  EXPECT_GT(metrics(ControllerKind::sontag).constraint_violation_steps, 0);
  EXPECT_GT(metrics(ControllerKind::sontag).max_input_norm, 6.0);
}

TEST(PaperClaims, ConstrainedBaselinesStayInside) {
  EXPECT_EQ(metrics(ControllerKind::norm_constrained).constraint_violation_steps, 0);
  EXPECT_EQ(metrics(ControllerKind::scaled_sontag).constraint_violation_steps, 0);
}

TEST(PaperClaims, ProposedTracksBetterThanNormConstrained) {
  EXPECT_LT(metrics(ControllerKind::proposed).iae_error_norm,
            metrics(ControllerKind::norm_constrained).iae_error_norm);
}

TEST(PaperClaims, AllFourConverge) {
  for (const auto kind : tclf::paper::kAllControllers) {
    EXPECT_LT(metrics(kind).final_error_norm, 1e-2) << key(kind);
  }
}

// "The Sontag-type controller converges fastest near e = 0" (Sec. 6.4): its ‖e(T)‖ is orders of
// magnitude below the scaled-μ controllers', whose μ → C/(2 + C) → 0 slows them near e = 0.
TEST(PaperClaims, SontagTypeConvergesFastestNearZero) {
  const double sontag = metrics(ControllerKind::sontag).final_error_norm;
  EXPECT_LT(sontag, 1e-2 * metrics(ControllerKind::proposed).final_error_norm);
  EXPECT_LT(sontag, 1e-2 * metrics(ControllerKind::norm_constrained).final_error_norm);
}

// Inside W the proposed controller decreases V; along this run V must never grow.
TEST(PaperClaims, ProposedVNeverIncreases) {
  const RunResult& r = runs().at(ControllerKind::proposed);
  for (std::size_t i = 1; i < r.series.size(); ++i) {
    ASSERT_LE(r.series[i].V, r.series[i - 1].V * (1.0 + 1e-9) + 1e-15) << "t = " << r.series[i].t;
  }
}

}  // namespace
