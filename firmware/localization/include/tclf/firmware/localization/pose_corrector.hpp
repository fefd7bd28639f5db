#pragma once
// Map-frame localization on top of wheel odometry (REP 105: map → odom → base_link). A localizer
// (AMCL, lidar SLAM) sends map-frame poses stamped with the time they were measured, 10–300 ms
// late and at 1–20 Hz; odometry stays the high-rate source in between. The corrector keeps a
// fixed ring of odometry poses, one per control cycle, and applies a correction at its stamp:
//   map→odom = correction(t_c) ∘ odom(t_c)⁻¹,   map pose now = map→odom ∘ odom(now)
// so the odometry delta since t_c is composed on top of it. Accepted corrections are blended
// over blend_s: the map pose moves toward the corrected one by at most max_jump × dt / blend_s
// per cycle beyond the chair's own motion, so e does not jump. Fixed size, no heap, no
// exceptions: real-time safe after construction.
#include <array>
#include <cstddef>
#include <cstdint>

#include "tclf/firmware/odometry.hpp"

namespace tclf::firmware {

// A map-frame pose from the localizer. covariance: the (x, y, θ) block of ROS's
// PoseWithCovariance, row-major upper triangle xx, xy, xθ, yy, yθ, θθ [m², m², m·rad, m², m·rad,
// rad²].
struct PoseCorrection {
  std::int64_t stamp_ns = 0;  // loop clock: when the pose was measured
  Pose2d map_pose{};
  std::array<double, 6> covariance{};
  std::uint32_t sequence = 0;
};

// Why a correction was refused. Codes 1.. are stable (telemetry, the bus).
enum class CorrectionRefusal : std::uint8_t {
  none = 0,
  non_finite = 1,            // NaN / Inf in the stamp, pose or covariance
  bad_covariance = 2,        // a variance negative (or not a covariance at all)
  covariance_too_large = 3,  // position or heading uncertainty above the gate
  too_old = 4,               // older than the odometry history (or than max_age_ms)
  from_future = 5,           // stamped after the cycle that applies it
  jump_too_large = 6,        // would move the pose by more than max_jump_m / max_jump_rad
};
inline constexpr std::size_t kCorrectionRefusalCount = 7;
const char* to_string(CorrectionRefusal reason);

struct LocalizationParams {
  double max_age_s = 1.0;            // older corrections are refused (≤ the history's span)
  double max_position_std_m = 0.25;  // √ of the largest eigenvalue of the xy block
  double max_heading_std_rad = 0.2;
  double max_jump_m = 0.5;  // distance between the map pose before and after
  double max_jump_rad = 0.35;
  double blend_s = 0.5;  // 0: applied at once
  std::uint32_t refusals_to_report = 5;
  double future_tolerance_s = 0.0;  // a stamp this far after now still counts as now
};

// Off-thread checks: finite, a covariance, within the gates. Pure; used by the service that
// hands corrections to the loop and again by the loop.
CorrectionRefusal check_correction(const PoseCorrection& correction,
                                   const LocalizationParams& params);

struct LocalizationCounters {
  std::uint64_t accepted = 0;
  std::array<std::uint64_t, kCorrectionRefusalCount> refused{};  // by CorrectionRefusal
  std::uint32_t refused_in_row = 0;
  CorrectionRefusal last_refusal = CorrectionRefusal::none;
  std::uint32_t last_sequence = 0;  // of the last correction handled
  [[nodiscard]] std::uint64_t refused_total() const;
};

// SE(2) helpers (poses as transforms): a ∘ b, a⁻¹, and the pose on the straight line between two.
Pose2d compose(const Pose2d& a, const Pose2d& b);
Pose2d inverse(const Pose2d& a);
Pose2d interpolate(const Pose2d& a, const Pose2d& b, double s);

// The odometry poses of the last kCapacity cycles with their stamps, oldest overwritten.
class OdometryHistory {
 public:
  // 2048 cycles: 2 s at a 1 ms period, 20 s at 10 ms (config validates max_age_s against it).
  static constexpr std::size_t kCapacity = 2048;

  void clear() { count_ = 0; }
  // Stamps must not decrease; an equal stamp replaces the newest entry.
  void push(std::int64_t stamp_ns, const Pose2d& odom);
  [[nodiscard]] std::size_t size() const { return count_; }
  [[nodiscard]] std::int64_t oldest_ns() const;
  [[nodiscard]] std::int64_t newest_ns() const;
  // The odometry pose at stamp_ns, linear between the two entries around it; false outside
  // [oldest, newest]. O(log kCapacity).
  bool at(std::int64_t stamp_ns, Pose2d& out) const;

 private:
  struct Entry {
    std::int64_t stamp_ns = 0;
    Pose2d odom{};
  };
  [[nodiscard]] const Entry& entry(std::size_t k) const {  // k = 0: oldest
    return ring_[(head_ + kCapacity - count_ + k) % kCapacity];
  }
  std::array<Entry, kCapacity> ring_{};
  std::size_t head_ = 0;  // where the next push goes
  std::size_t count_ = 0;
};

class PoseCorrector {
 public:
  explicit PoseCorrector(const LocalizationParams& params) : params_(params) {}

  // Every cycle, after odometry: record odom(now) and advance the blend. Returns the map pose.
  const Pose2d& update(std::int64_t now_ns, const Pose2d& odom);
  // In the cycle, after update(): apply a correction at its stamp (O(log history), no heap).
  CorrectionRefusal apply(const PoseCorrection& correction, std::int64_t now_ns);
  // A correction refused before it got here (off-thread checks): counted with the rest.
  CorrectionRefusal count_refusal(CorrectionRefusal reason, std::uint32_t sequence) {
    return refuse(reason, sequence);
  }
  // The odometry was reset to `odom_new` (a fresh run): once corrected, the map pose carries on
  // where it was; never corrected, it is odom_new. The history (the old odometry frame) is
  // dropped.
  void rebase(const Pose2d& odom_new);

  [[nodiscard]] const Pose2d& map_pose() const { return map_pose_; }
  [[nodiscard]] const Pose2d& map_to_odom() const { return target_; }  // the latest accepted
  [[nodiscard]] const LocalizationCounters& counters() const { return counters_; }
  // refusals_to_report or more refusals in a row since the last accepted one.
  [[nodiscard]] bool degraded() const {
    return counters_.refused_in_row >= params_.refusals_to_report;
  }
  [[nodiscard]] bool blending() const { return blend_left_s_ > 0.0; }
  [[nodiscard]] bool corrected() const { return counters_.accepted > 0; }
  [[nodiscard]] const OdometryHistory& history() const { return history_; }

 private:
  CorrectionRefusal refuse(CorrectionRefusal reason, std::uint32_t sequence);
  [[nodiscard]] Pose2d blended(const Pose2d& odom) const;

  LocalizationParams params_;
  OdometryHistory history_;
  Pose2d odom_now_{};
  std::int64_t now_ns_ = 0;
  Pose2d from_{};    // map→odom the blend starts from
  Pose2d target_{};  // map→odom of the latest accepted correction
  double blend_s_ = 0.0;
  double blend_left_s_ = 0.0;  // 0: at target_
  Pose2d map_pose_{};
  LocalizationCounters counters_{};
};

}  // namespace tclf::firmware
