// TCLF_TEST_SCALE (test_scale.hpp): how the value is read and how counts are scaled, so that a
// typo in the cross build's setting cannot quietly turn a sweep into zero cases or full counts.
#include <gtest/gtest.h>

#include <cstdlib>

#include "test_scale.hpp"

namespace tclf::test {
namespace {

TEST(TestScale, UnsetOrEmptyMeansFullCounts) {
  EXPECT_EQ(parse_test_scale(nullptr), 1.0);
  EXPECT_EQ(parse_test_scale(""), 1.0);
}

TEST(TestScale, AcceptsAFractionInZeroOne) {
  EXPECT_EQ(parse_test_scale("0.05"), 0.05);
  EXPECT_EQ(parse_test_scale("1"), 1.0);
  EXPECT_EQ(parse_test_scale("1e-3"), 1e-3);
}

TEST(TestScale, RejectsWhatIsNotAFractionInZeroOne) {
  for (const char* bad : {"0", "-0.5", "1.5", "abc", "0.05x", " ", "nan", "inf", "5%"}) {
    EXPECT_EQ(parse_test_scale(bad), std::nullopt) << "'" << bad << "'";
  }
}

TEST(TestScale, ScalesRoundingUpWithinMinAndFull) {
  EXPECT_EQ(scaled_count(10'000, 1, 1.0), 10'000);
  EXPECT_EQ(scaled_count(10'000, 1, 0.05), 500);
  EXPECT_EQ(scaled_count(2'001, 1, 0.5), 1'001);         // rounds up
  EXPECT_EQ(scaled_count(100'000, 5'000, 0.01), 5'000);  // never below the minimum
  EXPECT_EQ(scaled_count(3, 1, 1e-6), 1);                // never zero cases
  EXPECT_EQ(scaled_count(100, 1'000, 0.05), 100);        // a minimum above full: full
}

TEST(TestScale, ScaledFollowsTheEnvironment) {
  const auto expected = parse_test_scale(std::getenv("TCLF_TEST_SCALE"));
  ASSERT_TRUE(expected.has_value());
  EXPECT_EQ(test_scale(), *expected);
  EXPECT_EQ(scaled(20'000, 200), scaled_count(20'000, 200, *expected));
}

}  // namespace
}  // namespace tclf::test
