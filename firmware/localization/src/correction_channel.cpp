#include "tclf/firmware/localization/correction_channel.hpp"

namespace tclf::firmware {

CorrectionRefusal CorrectionService::submit(const PoseCorrection& correction) {
  CorrectionSlot& slot = channel_->corrections.back();
  slot.correction = correction;
  slot.precheck = check_correction(correction, params_);
  // A publication still pending is replaced by this one (newest wins).
  if (channel_->corrections.pending()) {
    channel_->superseded.fetch_add(1, std::memory_order_relaxed);
  }
  const CorrectionRefusal verdict = slot.precheck;
  channel_->corrections.publish();
  channel_->submitted.fetch_add(1, std::memory_order_relaxed);
  return verdict;
}

const CorrectionSlot* CorrectionReader::take() {
  const auto taken = channel_->corrections.take(held_);
  if (!taken) return nullptr;
  held_ = *taken;
  return &channel_->corrections.slot(held_);
}

const Pose2d& LoopLocalization::step(std::int64_t now_ns, const Pose2d& odom) {
  accepted_now_ = false;
  corrector_.update(now_ns, odom);
  if (const CorrectionSlot* slot = reader_.take(); slot != nullptr) {
    const CorrectionRefusal result =
        slot->precheck != CorrectionRefusal::none
            ? corrector_.count_refusal(slot->precheck, slot->correction.sequence)
            : corrector_.apply(slot->correction, now_ns);
    accepted_now_ = result == CorrectionRefusal::none;
  }
  return corrector_.map_pose();
}

LocalizationStatus LoopLocalization::status() const {
  LocalizationStatus s;
  s.enabled = true;
  s.degraded = corrector_.degraded();
  s.counters = corrector_.counters();
  s.superseded = channel_.superseded.load(std::memory_order_relaxed);
  s.map_to_odom = corrector_.map_to_odom();
  return s;
}

}  // namespace tclf::firmware
