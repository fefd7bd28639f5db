#include "tclf/robot_sim/sim_localizer.hpp"

#include <cmath>

#include "tclf/core/angle.hpp"

namespace tclf::robot_sim {

SimLocalizer::SimLocalizer(const SimLocalizerParams& params)
    : params_(params),
      period_ns_(params.rate_hz > 0.0 ? std::llround(1e9 / params.rate_hz) : 0),
      latency_ns_(std::llround(params.latency_ms * 1e6)),
      rng_(params.seed) {}

void SimLocalizer::observe(std::int64_t now_ns, const Pose2& truth) {
  if (!enabled()) return;
  if (next_sample_ns_ < 0) next_sample_ns_ = now_ns;
  if (now_ns < next_sample_ns_) return;
  next_sample_ns_ += period_ns_;
  if (count_ == kInFlight) {  // more in flight than the ring holds: the oldest is lost
    head_ = (head_ + 1) % kInFlight;
    --count_;
  }
  LocalizerFix& fix = ring_[(head_ + count_) % kInFlight];
  fix.stamp_ns = now_ns;
  fix.pose.x_m = truth.x_m + params_.position_std_m * noise_(rng_);
  fix.pose.y_m = truth.y_m + params_.position_std_m * noise_(rng_);
  fix.pose.theta_rad = wrap_angle(truth.theta_rad + params_.heading_std_rad * noise_(rng_));
  fix.position_std_m = params_.position_std_m;
  fix.heading_std_rad = params_.heading_std_rad;
  fix.sequence = ++sequence_;
  ++count_;
}

bool SimLocalizer::deliver(std::int64_t now_ns, LocalizerFix& out) {
  if (count_ == 0 || ring_[head_].stamp_ns + latency_ns_ > now_ns) return false;
  out = ring_[head_];
  head_ = (head_ + 1) % kInFlight;
  --count_;
  return true;
}

}  // namespace tclf::robot_sim
