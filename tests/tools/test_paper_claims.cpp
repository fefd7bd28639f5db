// The claims of paper Sec. 6.4, asserted on the reproduction of Sec. 6.3 (tools/reproduce_paper)
// for both readings of its initial condition, e(0) = (−3, −2, ±π/3) (tclf/paper/sec63.hpp says
// why these): the proposed controller (64) never leaves ‖u‖ ≤ β, the Sontag-type controller (10)
// does, the Sontag-type controller converges fastest near e = 0, and the proposed controller tracks
// better than the norm-constrained one (103). A last group runs e(0) = (3, 2, π/3), the sign-less
// text read literally, which is NOT the paper's case.
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <numbers>
#include <string>

#include "tclf/paper/paper_sim.hpp"
#include "tclf/paper/sec63.hpp"

namespace {

using tclf::paper::ControllerKind;
using tclf::paper::Metrics;
using tclf::paper::RunResult;

using Runs = std::map<ControllerKind, RunResult>;

Runs simulate_all(const std::array<double, 3>& e0) {
  tclf::paper::Sec63Setup setup;
  setup.e0 = tclf::paper::to_vec(e0);
  Runs r;
  for (const auto kind : tclf::paper::kAllControllers) {
    r.emplace(kind, tclf::paper::simulate_sec63(kind, setup));
  }
  return r;
}

// Four 20 s runs take well under a second; run each case once for all tests.
const Runs& runs_for(const std::array<double, 3>& e0) {
  static std::map<std::array<double, 3>, Runs> cache;
  auto it = cache.find(e0);
  if (it == cache.end()) {
    it = cache.emplace(e0, simulate_all(e0)).first;
  }
  return it->second;
}

// ‖e‖ < level from this time on (the metric's last downward crossing).
double settled_below(const Metrics& m, double level) {
  if (level == 0.01) {
    return m.time_error_below_0p01_s;
  }
  return level == 0.1 ? m.time_error_below_0p1_s : m.time_error_below_0p001_s;
}

// The paper's two readings, e3 = +π/3 (its figure) and e3 = −π/3.
class PaperClaims : public ::testing::TestWithParam<std::array<double, 3>> {
 protected:
  const Runs& runs() const { return runs_for(GetParam()); }
  const RunResult& run(ControllerKind kind) const { return runs().at(kind); }
  const Metrics& metrics(ControllerKind kind) const { return run(kind).metrics; }
};

TEST_P(PaperClaims, SetupIsSec63) {
  const RunResult& r = run(ControllerKind::proposed);
  ASSERT_EQ(r.series.size(), 20001u);  // t = 0, 1 ms, ..., 20 s
  EXPECT_DOUBLE_EQ(r.series.front().e1, -3.0);
  EXPECT_DOUBLE_EQ(r.series.front().e2, -2.0);
  EXPECT_NEAR(std::abs(r.series.front().e3), std::numbers::pi / 3, 1e-15);
  EXPECT_NEAR(r.series.back().t, 20.0, 1e-12);
}

TEST_P(PaperClaims, ProposedNeverExceedsBeta) {
  EXPECT_EQ(metrics(ControllerKind::proposed).constraint_violation_steps, 0);
  EXPECT_LE(metrics(ControllerKind::proposed).max_input_norm, tclf::paper::kBeta * (1.0 + 1e-9));
}

TEST_P(PaperClaims, SontagTypeExceedsBeta) {
  EXPECT_GT(metrics(ControllerKind::sontag).constraint_violation_steps, 0);
  // Far beyond it: ‖u‖ reaches 23.6 (e3 = π/3) and 22.9 (e3 = −π/3) against β = 6.
  EXPECT_GT(metrics(ControllerKind::sontag).max_input_norm, 3.0 * tclf::paper::kBeta);
}

TEST_P(PaperClaims, ConstrainedBaselinesStayInside) {
  EXPECT_EQ(metrics(ControllerKind::norm_constrained).constraint_violation_steps, 0);
  EXPECT_EQ(metrics(ControllerKind::scaled_sontag).constraint_violation_steps, 0);
}

TEST_P(PaperClaims, AllFourConverge) {
  for (const auto kind : tclf::paper::kAllControllers) {
    EXPECT_LT(metrics(kind).final_error_norm, 1e-2) << key(kind);
  }
}

// "The (unconstrained) Sontag-type controller (10) achieves the best performance in terms of
// tracking error convergence" and "to improve the convergence speed of the proposed controller in
// a small neighborhood of e = 0, ..." (Sec. 6.4): near e = 0 the scaled-μ controllers slow down
// (μ → C/(2 + C) → 0 with C = ‖L_g̃V‖²), the Sontag-type one does not. It settles below 0.01 and
// 0.001 first, ends orders of magnitude closer, and has the smallest IAE of the three.
TEST_P(PaperClaims, SontagTypeConvergesFastestNearZero) {
  const Metrics& sontag = metrics(ControllerKind::sontag);
  for (const auto other : {ControllerKind::proposed, ControllerKind::norm_constrained}) {
    const Metrics& m = metrics(other);
    for (const double level : {0.01, 0.001}) {
      ASSERT_GE(settled_below(sontag, level), 0.0) << level;
      ASSERT_GE(settled_below(m, level), 0.0) << key(other) << " " << level;
      EXPECT_LT(settled_below(sontag, level), settled_below(m, level))
          << key(other) << " " << level;
    }
    EXPECT_LT(sontag.final_error_norm, 1e-2 * m.final_error_norm) << key(other);
    EXPECT_LT(sontag.iae_error_norm, m.iae_error_norm) << key(other);
  }
}

// "The proposed controller achieves better tracking performance than (103)" (Sec. 6.4, from
// Fig. 3a,b): smaller IAE and ISE of ‖e‖, it settles below 0.1 and 0.01 sooner, and its ‖e(t)‖ is
// below (103)'s at every step after the first 0.25 s (in the first 0.2 s it turns harder first).
TEST_P(PaperClaims, ProposedTracksBetterThanNormConstrained) {
  const Metrics& proposed = metrics(ControllerKind::proposed);
  const Metrics& norm = metrics(ControllerKind::norm_constrained);
  EXPECT_LT(proposed.iae_error_norm, norm.iae_error_norm);
  EXPECT_LT(proposed.ise_error_norm, norm.ise_error_norm);
  EXPECT_LT(proposed.time_error_below_0p1_s, norm.time_error_below_0p1_s);
  EXPECT_LT(proposed.time_error_below_0p01_s, norm.time_error_below_0p01_s);
  const auto& p = run(ControllerKind::proposed).series;
  const auto& n = run(ControllerKind::norm_constrained).series;
  ASSERT_EQ(p.size(), n.size());
  for (std::size_t i = 250; i < p.size(); ++i) {
    ASSERT_LT(p[i].e_norm, n[i].e_norm) << "t = " << p[i].t;
  }
}

// "The proposed convex constraint-based approach can use the control input more efficiently"
// (Fig. 3c): its largest ‖u‖ is closer to β than (103)'s, which stays in the ball ‖ũ‖ ≤ β − ‖u_r‖.
TEST_P(PaperClaims, ProposedUsesMoreOfTheInputSet) {
  EXPECT_GT(metrics(ControllerKind::proposed).max_input_norm,
            metrics(ControllerKind::norm_constrained).max_input_norm);
}

// Inside W the proposed controller decreases V; along this run V must never grow.
TEST_P(PaperClaims, ProposedVNeverIncreases) {
  const RunResult& r = run(ControllerKind::proposed);
  for (std::size_t i = 1; i < r.series.size(); ++i) {
    ASSERT_LE(r.series[i].V, r.series[i - 1].V * (1.0 + 1e-9) + 1e-15) << "t = " << r.series[i].t;
  }
}

INSTANTIATE_TEST_SUITE_P(Sec63, PaperClaims,
                         ::testing::Values(tclf::paper::kE0, tclf::paper::kE0HeadingMinus),
                         [](const auto& param_info) {
                           return std::string(param_info.index == 0 ? "E0_m3_m2_pPi3"
                                                                    : "E0_m3_m2_mPi3");
                         });

// NOT the paper's case: e(0) = (3, 2, π/3), the extracted text read without restoring its minus
// signs (it contradicts the printed x(0) and x_d(0)). Kept because it shows two things the paper's
// case does not.
const Runs& literal_text_runs() { return runs_for(tclf::paper::kE0LiteralText); }

// The IAE ordering flips: here the proposed controller has the smallest IAE and the Sontag-type
// one does not, although Sontag still ends closest to 0. Only in this reading does the paper's
// "best performance in terms of tracking error convergence" fail for IAE.
TEST(NotThePaperLiteralTextCase, IaeOrderingDiffers) {
  const auto iae = [](ControllerKind k) {
    return literal_text_runs().at(k).metrics.iae_error_norm;
  };
  EXPECT_LT(iae(ControllerKind::proposed), iae(ControllerKind::sontag));
  EXPECT_LT(iae(ControllerKind::sontag), iae(ControllerKind::scaled_sontag));
  EXPECT_LT(iae(ControllerKind::scaled_sontag), iae(ControllerKind::norm_constrained));
  for (const auto kind : tclf::paper::kAllControllers) {
    EXPECT_LT(literal_text_runs().at(kind).metrics.final_error_norm, 1e-2) << key(kind);
  }
}

// Reverse-tracking risk: the TCLF (87) also vanishes at e = (0, 0, ±π). From this start every
// controller first turns the heading error away from 0 (|e3| grows past π/3), and flipping only
// the sign of e3 sends the proposed controller to tracking the circle backwards.
TEST(NotThePaperLiteralTextCase, ShowsReverseTrackingRisk) {
  for (const auto kind : tclf::paper::kAllControllers) {
    double max_abs_e3 = 0.0;
    for (const auto& p : literal_text_runs().at(kind).series) {
      max_abs_e3 = std::fmax(max_abs_e3, std::abs(p.e3));
    }
    EXPECT_GT(max_abs_e3, std::numbers::pi / 3 + 0.01) << key(kind);
  }
  tclf::paper::Sec63Setup mirrored;
  mirrored.e0 = tclf::paper::to_vec(tclf::paper::kE0LiteralText);
  mirrored.e0(2) = -mirrored.e0(2);
  const RunResult r = tclf::paper::simulate_sec63(ControllerKind::proposed, mirrored);
  const auto& end = r.series.back();
  EXPECT_LT(std::hypot(end.e1, end.e2), 1e-2);  // on the path ...
  EXPECT_NEAR(std::abs(std::remainder(end.e3, 2.0 * std::numbers::pi)), std::numbers::pi,
              1e-2);       // ... facing backwards
  EXPECT_LT(end.V, 1e-4);  // and V ≈ 0 there: the controller sees nothing to correct
}

}  // namespace
