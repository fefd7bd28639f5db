// No heap allocation in the control path: 100,000 compute() steps of every controller (proposed
// with a closed form, proposed with the generic solver on an intersection, Sontag,
// norm-constrained, scaled Sontag) under the allocation counter.
#include <gtest/gtest.h>

#include <cmath>

#include "alloc_counter.hpp"
#include "tclf/core/all.hpp"
#include "test_scale.hpp"
#include "test_systems.hpp"

namespace tclf {
namespace {

const int kSteps = test::scaled(100000, 1000);

template <class Ctrl>
std::uint64_t allocations_during_steps(const Ctrl& controller, double* sink) {
  const testing::DriftIntegrator<2> sys;
  test::AllocationCounter counter;
  double total = 0.0;
  for (int k = 0; k < kSteps; ++k) {
    const double t = (100.0 / kSteps) * k;  // the same 100 s sweep at any kSteps
    Reference<2, 2> ref;
    ref.x_d = 0.5 * Vec<2>(std::cos(t), std::sin(t));
    ref.x_d_dot = 0.5 * Vec<2>(-std::sin(t), std::cos(t));
    ref.u_r = ref.x_d_dot - sys.a * ref.x_d;
    // States sweeping near and far from the reference.
    const Vec<2> x =
        ref.x_d + (1.0 + 3.0 * std::sin(0.37 * t)) * Vec<2>(std::cos(3.1 * t), std::sin(1.7 * t));
    const auto out = controller.compute(t, x, ref);
    total += out.u(0) + out.diag.mu;
  }
  *sink += total;
  return counter.count();
}

TEST(CoreNoAllocation, EveryControllerStepIsHeapFree) {
  ::testing::Test::RecordProperty("counts_malloc",
                                  test::counts_malloc() ? "yes" : "no (ASan: new/delete only)");
  {
    // The counter itself works.
    test::AllocationCounter counter;
    void* p = ::operator new(64);  // a direct call: not elidable like a new-expression
    ::operator delete(p);
    EXPECT_GE(counter.count(), 1u);
  }
  const testing::HalfSquareTclf<2> tclf;
  const auto ellipse = EllipseConstraint<2>::make(1.5, 1.0).value();
  const auto limits = Intersection<AsymmetricSpeedConstraint<2>, WheelSpeedConstraint<2>>::make(
                          20.0, AsymmetricSpeedConstraint<2>::make(1.6, 0.4, 3.0).value(),
                          WheelSpeedConstraint<2>::make({0.5, 0.135, 12.0}, 16.0).value())
                          .value();
  double sink = 0.0;
  EXPECT_EQ(allocations_during_steps(ProposedController(tclf, ellipse), &sink), 0u);
  EXPECT_EQ(allocations_during_steps(ProposedController(tclf, limits), &sink), 0u);
  EXPECT_EQ(allocations_during_steps(SontagController(tclf), &sink), 0u);
  EXPECT_EQ(allocations_during_steps(NormConstrainedController(tclf, 2.0), &sink), 0u);
  EXPECT_EQ(allocations_during_steps(ScaledSontagController(tclf, limits), &sink), 0u);
  EXPECT_TRUE(std::isfinite(sink));
}

}  // namespace
}  // namespace tclf
