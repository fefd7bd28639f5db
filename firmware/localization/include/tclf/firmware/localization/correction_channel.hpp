#pragma once
// The hand-off of pose corrections from the localizer's thread (a DDS front end, the SIL's
// simulated localizer) to the loop: the same SlotExchange as run-time references
// (reference_channel.hpp), one slot on each side. CorrectionService runs the checks that need
// no history (finite, a covariance, the gates: check_correction) on the caller's thread and
// publishes the correction with its verdict; the loop takes the newest one at a cycle boundary
// and does the rest (stamp against the odometry history, jump gate, blend), and counts every
// correction, refused off-thread or in the loop, in one place. A correction the loop had not
// taken when the next one came is superseded (newest wins), counted here. No side blocks or
// allocates after construction.
#include <atomic>
#include <cstdint>

#include "tclf/firmware/localization/pose_corrector.hpp"
#include "tclf/firmware/reference/slot_exchange.hpp"

namespace tclf::firmware {

struct CorrectionSlot {
  PoseCorrection correction{};
  CorrectionRefusal precheck = CorrectionRefusal::none;  // check_correction, off-thread
};

struct CorrectionChannel {
  SlotExchange<CorrectionSlot, 1> corrections;
  std::atomic<std::uint64_t> submitted{0};
  std::atomic<std::uint64_t> superseded{0};  // replaced before the loop took them
};

// The writer's side. One thread calls submit().
class CorrectionService {
 public:
  CorrectionService(const LocalizationParams& params, CorrectionChannel& channel)
      : params_(params), channel_(&channel) {}
  // Checks and publishes; returns the off-thread verdict (none: the loop decides the rest).
  CorrectionRefusal submit(const PoseCorrection& correction);

 private:
  LocalizationParams params_;
  CorrectionChannel* channel_;
};

// The loop's side: takes the newest correction, if any, since the last call.
class CorrectionReader {
 public:
  explicit CorrectionReader(CorrectionChannel& channel) : channel_(&channel) {}
  // null: nothing new. The pointer is valid until the next call.
  [[nodiscard]] const CorrectionSlot* take();

 private:
  CorrectionChannel* channel_;
  SlotExchange<CorrectionSlot, 1>::Index held_ = SlotExchange<CorrectionSlot, 1>::reader_slot(0);
};

}  // namespace tclf::firmware

namespace tclf::firmware {

// What the loop reports of localization (telemetry, the bus).
struct LocalizationStatus {
  bool enabled = false;
  bool degraded = false;  // refusals_to_report or more refused in a row
  LocalizationCounters counters{};
  std::uint64_t superseded = 0;  // replaced in the channel before the loop took them
  Pose2d map_to_odom{};          // of the latest accepted correction
};

// The loop's localization: the channel (built here, at start-up), its reader and the
// corrector. step() once per cycle after odometry; real-time safe.
class LoopLocalization {
 public:
  explicit LoopLocalization(const LocalizationParams& params)
      : corrector_(params), reader_(channel_) {}
  LoopLocalization(const LoopLocalization&) = delete;
  LoopLocalization& operator=(const LoopLocalization&) = delete;

  // Records odom(now), applies the newest correction handed in (if any) and returns the map
  // pose.
  const Pose2d& step(std::int64_t now_ns, const Pose2d& odom);
  void rebase(const Pose2d& odom_new) { corrector_.rebase(odom_new); }

  [[nodiscard]] bool accepted_now() const { return accepted_now_; }
  // A correction was accepted this cycle, or one is still being blended in.
  [[nodiscard]] bool correcting() const { return accepted_now_ || corrector_.blending(); }
  [[nodiscard]] bool degraded() const { return corrector_.degraded(); }
  [[nodiscard]] const PoseCorrector& corrector() const { return corrector_; }
  [[nodiscard]] LocalizationStatus status() const;
  [[nodiscard]] CorrectionChannel& channel() { return channel_; }

 private:
  CorrectionChannel channel_;
  PoseCorrector corrector_;
  CorrectionReader reader_;
  bool accepted_now_ = false;
};

}  // namespace tclf::firmware
