// The loop's end of the reference hand-off (reference_channel.hpp). Every operation is a few
// index moves and at most one atomic exchange: no copy of a slot, no heap, no lock.
#include <algorithm>

#include "tclf/firmware/reference/reference_channel.hpp"

namespace tclf::firmware {

void ReferenceSwitch::drop(int held) {
  drop_sequence_ = ticket(held).sequence;
  drop_reason_ = ReferenceReason::superseded;
  if (staged_ == held) staged_ = -1;
}

void ReferenceSwitch::activate(int held) {
  if (staged_ >= 0 && staged_ != held) drop(staged_);  // checked against the old generation
  if (staged_ == held) staged_ = -1;
  active_ = held;  // the previous active slot is free now
  ++generation_;
}

// A new publication, in exchange for a slot not in use (or the staged one, which it replaces).
void ReferenceSwitch::take(ControllerState state) {
  int give = staged_;  // both held slots in use: the staged one is replaced
  if (active_ != 0 && staged_ != 0) {
    give = 0;
  } else if (active_ != 1 && staged_ != 1) {
    give = 1;
  }
  const bool gives_staged = give == staged_;
  const std::uint32_t staged_sequence = gives_staged ? ticket(give).sequence : 0;
  const auto taken = channel_->references.take(held_[give]);
  if (!taken) return;
  held_[give] = *taken;
  ++taken_;
  if (gives_staged) {
    staged_ = -1;
    drop_sequence_ = staged_sequence;
    drop_reason_ = ReferenceReason::superseded;
  }
  const ReferenceTicket& t = ticket(give);
  if (t.base_generation != generation_ || (t.idle_only && state != ControllerState::idle)) {
    drop(give);  // the loop moved on since the checks: they no longer hold
  } else if (t.mode == StartMode::replace) {
    activate(give);
    replaced_ = true;
  } else {
    if (staged_ >= 0) drop(staged_);  // a cancel replaces a waiting append
    staged_ = give;
  }
}

ReferenceSwitch::Change ReferenceSwitch::poll(ControllerState state, bool running, double t_s) {
  replaced_ = false;
  take(state);
  Change change;
  if (replaced_) change = {true, StartMode::replace, 0.0};
  if (staged_ >= 0) {
    const ReferenceTicket& t = ticket(staged_);
    if (!running) {
      drop(staged_);  // the run it was to continue has ended
    } else if (t_s >= t.start_at_s) {
      change = {true, t.mode, t.start_at_s};
      activate(staged_);
    }
  }
  return change;
}

void ReferenceSwitch::publish(const LoopSnapshot& base) {
  LoopSnapshot& s = channel_->snapshots.back();
  s = base;
  s.generation = generation_;
  s.taken = taken_;
  s.runtime_active = active_ >= 0;
  s.active_slot = active_ >= 0 ? held_[active_] : 0;
  s.active_id = active_ >= 0 ? ticket(active_).trajectory_id : 0;
  s.active_sequence = active_ >= 0 ? ticket(active_).sequence : 0;
  s.staged = staged_ >= 0;
  s.staged_sequence = staged_ >= 0 ? ticket(staged_).sequence : 0;
  channel_->snapshots.publish();
}

ReferenceStatus ReferenceSwitch::status(double t_s, double duration_s) const {
  ReferenceStatus st;
  st.runtime_active = active_ >= 0;
  st.active_id = active_ >= 0 ? ticket(active_).trajectory_id : 0;
  st.t_s = t_s;
  st.remaining_s = std::max(0.0, duration_s - t_s);
  st.staged = staged_ >= 0;
  st.swaps = generation_;
  const std::uint64_t answer = channel_->last_answer.load(std::memory_order_acquire);
  st.last_sequence = static_cast<std::uint32_t>(answer & 0xFFFFFFFFU);
  const std::uint64_t stale = channel_->stale.load(std::memory_order_acquire);
  st.stale_requests = static_cast<std::uint32_t>(stale >> 32U);
  st.last_stale_sequence = static_cast<std::uint32_t>(stale & 0xFFFFFFFFU);
  const std::uint64_t refusal = channel_->last_refusal.load(std::memory_order_acquire);
  const auto service_sequence = static_cast<std::uint32_t>((refusal >> 8U) & 0xFFFFFFFFU);
  const bool service_refused = (refusal & ReferenceChannel::kValid) != 0;
  // The newer of the service's refusal and the loop's own drop (sequences only increase).
  if (service_refused &&
      (drop_reason_ == ReferenceReason::ok || service_sequence >= drop_sequence_)) {
    st.last_refusal = static_cast<ReferenceReason>(refusal & 0xFFU);
    st.last_refusal_sequence = service_sequence;
  } else {
    st.last_refusal = drop_reason_;
    st.last_refusal_sequence = drop_sequence_;
  }
  return st;
}

}  // namespace tclf::firmware
