#include "tclf/firmware/localization/pose_corrector.hpp"

#include <algorithm>
#include <cmath>

#include "tclf/core/angle.hpp"
#include "tclf/protocol/messages.hpp"

namespace tclf::firmware {

// The names are the bus's value table (ReferenceStatus.loc_last_refusal): one list.
static_assert(protocol::kCorrectionRefusalValues.size() == kCorrectionRefusalCount);
static_assert(protocol::kCorrectionRefusalValues[6].raw ==
              static_cast<std::int32_t>(CorrectionRefusal::jump_too_large));

const char* to_string(CorrectionRefusal reason) {
  const auto code = static_cast<std::size_t>(reason);
  return code < protocol::kCorrectionRefusalValues.size()
             ? protocol::kCorrectionRefusalValues[code].name
             : "unknown";
}

std::uint64_t LocalizationCounters::refused_total() const {
  std::uint64_t total = 0;
  for (std::uint64_t n : refused) total += n;
  return total;
}

CorrectionRefusal check_correction(const PoseCorrection& c, const LocalizationParams& params) {
  const Pose2d& p = c.map_pose;
  bool finite = std::isfinite(p.x_m) && std::isfinite(p.y_m) && std::isfinite(p.theta_rad);
  for (double v : c.covariance) finite = finite && std::isfinite(v);
  if (!finite) return CorrectionRefusal::non_finite;
  const auto& [xx, xy, xt, yy, yt, tt] = c.covariance;
  (void)xt;
  (void)yt;
  // A covariance has a non-negative diagonal and |xy| ≤ √(xx yy) (its xy block is PSD).
  if (xx < 0.0 || yy < 0.0 || tt < 0.0 || xy * xy > xx * yy * (1.0 + 1e-9)) {
    return CorrectionRefusal::bad_covariance;
  }
  // The xy block's largest eigenvalue: the variance along the worst direction.
  const double half_sum = 0.5 * (xx + yy);
  const double half_diff = 0.5 * (xx - yy);
  const double lambda_max = half_sum + std::sqrt(half_diff * half_diff + xy * xy);
  const double max_pos = params.max_position_std_m;
  const double max_head = params.max_heading_std_rad;
  if (lambda_max > max_pos * max_pos || tt > max_head * max_head) {
    return CorrectionRefusal::covariance_too_large;
  }
  return CorrectionRefusal::none;
}

Pose2d compose(const Pose2d& a, const Pose2d& b) {
  const double c = std::cos(a.theta_rad);
  const double s = std::sin(a.theta_rad);
  return {a.x_m + c * b.x_m - s * b.y_m, a.y_m + s * b.x_m + c * b.y_m,
          wrap_angle(a.theta_rad + b.theta_rad)};
}

Pose2d inverse(const Pose2d& a) {
  const double c = std::cos(a.theta_rad);
  const double s = std::sin(a.theta_rad);
  return {-c * a.x_m - s * a.y_m, s * a.x_m - c * a.y_m, wrap_angle(-a.theta_rad)};
}

Pose2d interpolate(const Pose2d& a, const Pose2d& b, double s) {
  return {a.x_m + s * (b.x_m - a.x_m), a.y_m + s * (b.y_m - a.y_m),
          wrap_angle(a.theta_rad + s * wrap_angle(b.theta_rad - a.theta_rad))};
}

// ---------------------------------------------------------------------------------------------

void OdometryHistory::push(std::int64_t stamp_ns, const Pose2d& odom) {
  if (count_ > 0 && stamp_ns <= newest_ns()) {
    if (stamp_ns < newest_ns()) return;  // time never runs back: keep what is there
    ring_[(head_ + kCapacity - 1) % kCapacity] = {stamp_ns, odom};
    return;
  }
  ring_[head_] = {stamp_ns, odom};
  head_ = (head_ + 1) % kCapacity;
  count_ = std::min(count_ + 1, kCapacity);
}

std::int64_t OdometryHistory::oldest_ns() const { return count_ == 0 ? 0 : entry(0).stamp_ns; }
std::int64_t OdometryHistory::newest_ns() const {
  return count_ == 0 ? 0 : entry(count_ - 1).stamp_ns;
}

bool OdometryHistory::at(std::int64_t stamp_ns, Pose2d& out) const {
  if (count_ == 0 || stamp_ns < oldest_ns() || stamp_ns > newest_ns()) return false;
  // The first entry with a stamp ≥ stamp_ns (binary search over the ring, oldest first).
  std::size_t lo = 0;
  std::size_t hi = count_ - 1;
  while (lo < hi) {
    const std::size_t mid = lo + (hi - lo) / 2;
    if (entry(mid).stamp_ns < stamp_ns) {
      lo = mid + 1;
    } else {
      hi = mid;
    }
  }
  const Entry& after = entry(lo);
  if (after.stamp_ns == stamp_ns || lo == 0) {
    out = after.odom;
    return true;
  }
  const Entry& before = entry(lo - 1);
  const double s = static_cast<double>(stamp_ns - before.stamp_ns) /
                   static_cast<double>(after.stamp_ns - before.stamp_ns);
  out = interpolate(before.odom, after.odom, s);
  return true;
}

// ---------------------------------------------------------------------------------------------

Pose2d PoseCorrector::blended(const Pose2d& odom) const {
  const Pose2d at_target = compose(target_, odom);
  if (blend_left_s_ <= 0.0 || blend_s_ <= 0.0) return at_target;
  // The two map poses the old and new map→odom give now, joined on a straight line: the part
  // of the correction applied grows linearly with time, whatever the chair does meanwhile.
  const double s = 1.0 - blend_left_s_ / blend_s_;
  return interpolate(compose(from_, odom), at_target, s);
}

const Pose2d& PoseCorrector::update(std::int64_t now_ns, const Pose2d& odom) {
  const double dt_s = history_.size() == 0 ? 0.0 : static_cast<double>(now_ns - now_ns_) * 1e-9;
  now_ns_ = now_ns;
  odom_now_ = odom;
  history_.push(now_ns, odom);
  blend_left_s_ = std::max(0.0, blend_left_s_ - std::max(0.0, dt_s));
  map_pose_ = blended(odom);
  return map_pose_;
}

void PoseCorrector::rebase(const Pose2d& odom_new) {
  // Localized: map→odom' = map pose ∘ odom'⁻¹, the same map pose over the new odometry origin.
  // Never corrected: the map is the odometry's frame, and the odometry's new pose is the truth.
  target_ = corrected() ? compose(map_pose_, inverse(odom_new)) : Pose2d{};
  from_ = target_;
  blend_left_s_ = 0.0;
  odom_now_ = odom_new;
  map_pose_ = compose(target_, odom_new);
  history_.clear();
}

CorrectionRefusal PoseCorrector::refuse(CorrectionRefusal reason, std::uint32_t sequence) {
  ++counters_.refused[static_cast<std::size_t>(reason)];
  ++counters_.refused_in_row;
  counters_.last_refusal = reason;
  counters_.last_sequence = sequence;
  return reason;
}

CorrectionRefusal PoseCorrector::apply(const PoseCorrection& c, std::int64_t now_ns) {
  if (const CorrectionRefusal r = check_correction(c, params_); r != CorrectionRefusal::none) {
    return refuse(r, c.sequence);
  }
  const auto tolerance_ns = static_cast<std::int64_t>(params_.future_tolerance_s * 1e9);
  if (c.stamp_ns > now_ns + tolerance_ns) return refuse(CorrectionRefusal::from_future, c.sequence);
  const auto max_age_ns = static_cast<std::int64_t>(params_.max_age_s * 1e9);
  Pose2d odom_at{};
  const std::int64_t stamp_ns = std::min(c.stamp_ns, history_.newest_ns());
  if (now_ns - c.stamp_ns > max_age_ns || !history_.at(stamp_ns, odom_at)) {
    return refuse(CorrectionRefusal::too_old, c.sequence);
  }
  // map→odom at t_c, and the map pose it gives now (the odometry delta since t_c on top).
  const Pose2d map_to_odom = compose(c.map_pose, inverse(odom_at));
  const Pose2d candidate = compose(map_to_odom, odom_now_);
  const double jump_m = std::hypot(candidate.x_m - map_pose_.x_m, candidate.y_m - map_pose_.y_m);
  const double jump_rad = std::abs(wrap_angle(candidate.theta_rad - map_pose_.theta_rad));
  if (jump_m > params_.max_jump_m || jump_rad > params_.max_jump_rad) {
    return refuse(CorrectionRefusal::jump_too_large, c.sequence);
  }
  // Blend from where the map pose is now (a blend under way continues from its current point).
  from_ = compose(map_pose_, inverse(odom_now_));
  target_ = map_to_odom;
  blend_s_ = params_.blend_s;
  blend_left_s_ = params_.blend_s;
  map_pose_ = blended(odom_now_);
  ++counters_.accepted;
  counters_.refused_in_row = 0;
  counters_.last_sequence = c.sequence;
  return CorrectionRefusal::none;
}

}  // namespace tclf::firmware
