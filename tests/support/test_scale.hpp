#pragma once
// #include "test_scale.hpp" (every tclf_add_gtest binary has tests/support on its include path).
// Case counts of the randomised sweeps and of the long no-allocation runs, scaled by the
// environment variable TCLF_TEST_SCALE:
//
//   const int kCases = tclf::test::scaled(10'000);          // 10,000 natively
//   const int kSteps = tclf::test::scaled(100'000, 5'000);  // never fewer than 5,000
//
// Natively TCLF_TEST_SCALE is unset and every count is the full one. The cross build sets it for
// each test run under qemu-user (cmake/TclfTargets.cmake, cache variable TCLF_EMULATED_TEST_SCALE):
// there the point is that the aarch64 build behaves the same (numerics, alignment, no heap after
// start-up), not to repeat every random case. A value that is not a number in (0, 1] stops the
// test binary with a message instead of silently running some other count.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>

namespace tclf::test {

// Unset or empty -> 1 (full counts); "0.05" -> 0.05; anything that is not a number in (0, 1]
// (garbage, trailing characters, 0, negative, > 1, nan, inf) -> nullopt.
[[nodiscard]] inline std::optional<double> parse_test_scale(const char* text) {
  if (text == nullptr || *text == '\0') {
    return 1.0;
  }
  char* end = nullptr;
  const double value = std::strtod(text, &end);
  if (end == text || *end != '\0' || !(value > 0.0 && value <= 1.0)) {
    return std::nullopt;
  }
  return value;
}

// ceil(full_count * scale), but at least min_count (the smallest count for which the test still
// means something) and at most full_count.
[[nodiscard]] inline int scaled_count(int full_count, int min_count, double scale) {
  const double wanted = std::ceil(static_cast<double>(full_count) * scale);
  return std::clamp(static_cast<int>(wanted), std::min(min_count, full_count), full_count);
}

// The factor from TCLF_TEST_SCALE, read once per process.
[[nodiscard]] inline double test_scale() {
  static const double scale = [] {
    const char* text = std::getenv("TCLF_TEST_SCALE");
    const std::optional<double> value = parse_test_scale(text);
    if (!value) {
      std::fprintf(stderr,
                   "TCLF_TEST_SCALE='%s' is not a number in (0, 1]: unset it for the full case "
                   "counts, or give the fraction to run (e.g. 0.05)\n",
                   text);
      std::abort();
    }
    if (*value < 1.0) {
      std::fprintf(stderr, "TCLF_TEST_SCALE=%g: randomised case counts are scaled down\n", *value);
    }
    return *value;
  }();
  return scale;
}

// full_count natively; scaled by TCLF_TEST_SCALE under emulation, never below min_count.
[[nodiscard]] inline int scaled(int full_count, int min_count = 1) {
  return scaled_count(full_count, min_count, test_scale());
}

}  // namespace tclf::test
