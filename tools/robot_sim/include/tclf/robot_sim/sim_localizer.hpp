#pragma once
// A simulated localizer (AMCL, lidar SLAM stand-in): it measures the chair's true pose at a
// fixed rate, adds Gaussian noise (seeded: deterministic) and delivers each fix a fixed latency
// later, stamped with the time it was measured, as a real localizer's map-frame pose is. No
// allocation: the fixes in flight wait in a fixed ring.
#include <array>
#include <cstddef>
#include <cstdint>
#include <random>

#include "tclf/robot_sim/wheelchair_model.hpp"

namespace tclf::robot_sim {

struct SimLocalizerParams {
  double rate_hz = 0.0;  // 0: no localizer
  double latency_ms = 100.0;
  double position_std_m = 0.01;  // per axis
  double heading_std_rad = 0.005;
  std::uint64_t seed = 7;
};

struct LocalizerFix {
  std::int64_t stamp_ns = 0;  // when the pose was measured
  Pose2 pose{};
  double position_std_m = 0.0;  // what the localizer reports as its uncertainty
  double heading_std_rad = 0.0;
  std::uint32_t sequence = 0;
};

class SimLocalizer {
 public:
  // Fixes in flight: rate × latency + 1, at most 51 within [sim]'s ranges (50 Hz, 1000 ms).
  static constexpr std::size_t kInFlight = 64;

  explicit SimLocalizer(const SimLocalizerParams& params);

  [[nodiscard]] bool enabled() const { return params_.rate_hz > 0.0; }
  // Measures the true pose when a sample is due at now_ns.
  void observe(std::int64_t now_ns, const Pose2& truth);
  // The next fix due by now_ns (oldest first); false when none.
  bool deliver(std::int64_t now_ns, LocalizerFix& out);

 private:
  SimLocalizerParams params_;
  std::int64_t period_ns_ = 0;
  std::int64_t latency_ns_ = 0;
  std::int64_t next_sample_ns_ = -1;  // -1: at the first observe()
  std::array<LocalizerFix, kInFlight> ring_{};
  std::size_t head_ = 0;  // oldest
  std::size_t count_ = 0;
  std::uint32_t sequence_ = 0;
  std::mt19937_64 rng_;
  std::normal_distribution<double> noise_{0.0, 1.0};
};

}  // namespace tclf::robot_sim
