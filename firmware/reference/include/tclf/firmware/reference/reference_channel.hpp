#pragma once
// The hand-off between ReferenceService (validates, off the real-time thread) and the loop:
//   references  validated RuntimeTrajectory slots, service → loop (SlotExchange, 2 slots on
//               the loop's side: the active reference and one waiting for its start time)
//   snapshots   what the service's start-mode checks need, loop → service, every cycle
//   last_result the sequence number and reason of the service's last answer (for the status),
//               and the count of replayed requests
// One object built at start-up (about 4 × 73 KB, zeroed so its pages are resident and locked
// by mlockall: heap or static storage, never a thread's stack). Afterwards no side allocates or
// blocks; the loop moves references by index only and writes nothing but its snapshot (about
// 100 bytes) per cycle; the service writes its own back slot.
#include <atomic>
#include <cstdint>

#include "tclf/core/trajectories/reference_reason.hpp"
#include "tclf/core/trajectories/runtime_trajectory.hpp"
#include "tclf/firmware/reference/reference_request.hpp"
#include "tclf/firmware/reference/slot_exchange.hpp"
#include "tclf/firmware/state_machine.hpp"

namespace tclf::firmware {

// What a validated reference may take over from, and when.
struct ReferenceTicket {
  std::uint32_t sequence = 0;
  std::uint32_t trajectory_id = 0;
  StartMode mode = StartMode::replace;
  // The loop's reference generation it was checked against: if the active reference changed
  // since, the checks no longer hold and the loop drops it (superseded).
  std::uint64_t base_generation = 0;
  // append, cancel: on the active reference's clock, when this one takes over (its t = 0).
  double start_at_s = 0.0;
  // replace checked in IDLE (no distance rule): valid only while the controller is still IDLE.
  bool idle_only = false;
};

struct ReferenceSlot {
  RuntimeTrajectory trajectory;
  ReferenceTicket ticket;
};

// The loop's state as the start-mode checks need it, published at the end of each update.
struct LoopSnapshot {
  std::int64_t now_ns = 0;
  ControllerState state = ControllerState::idle;
  std::array<double, 3> pose{};  // odometry (x [m], y [m], θ [rad]) in the trajectory frame
  double t_s = 0.0;              // time on the active reference
  double duration_s = 0.0;       // of the active reference
  std::uint64_t generation = 0;  // +1 at every change of the active reference
  std::uint64_t taken = 0;       // publications the loop has taken so far
  bool runtime_active = false;   // false: the config's [trajectory]
  std::uint8_t active_slot = 0;  // references.slot() of the active one when runtime_active
  std::uint32_t active_id = 0;
  std::uint32_t active_sequence = 0;
  bool staged = false;  // an append or cancel waits for its start time
  std::uint32_t staged_sequence = 0;
};

// For the bus and telemetry (the next step's ReferenceStatus message): from the loop.
struct ReferenceStatus {
  bool runtime_active = false;      // false: the config's [trajectory]
  std::uint32_t active_id = 0;      // trajectory_id of the active run-time reference
  std::uint32_t last_sequence = 0;  // of the last request answered (accepted or refused)
  double t_s = 0.0;                 // progress on the active reference
  double remaining_s = 0.0;         // duration − t
  bool staged = false;              // an append or cancel waits for its start time
  ReferenceReason last_refusal = ReferenceReason::ok;  // of the newest refusal
  std::uint32_t last_refusal_sequence = 0;
  // Replayed or duplicated requests (stale_sequence), and the newest one's sequence. A replay is
  // not an answer: last_sequence and last_refusal keep describing the last real request.
  std::uint32_t stale_requests = 0;
  std::uint32_t last_stale_sequence = 0;
  // Changes of the active reference since start-up (a replace taken, an append or cancel
  // started; the loop's generation): a client that sees it move knows its reference took over.
  std::uint64_t swaps = 0;
};

struct ReferenceChannel {
  SlotExchange<ReferenceSlot, 2> references;
  SlotExchange<LoopSnapshot, 1> snapshots;
  // The service's answers: the sequence number of the last one, and (sequence << 8 | reason)
  // of the last refusal, each with bit 63 set once there is one.
  std::atomic<std::uint64_t> last_answer{0};
  std::atomic<std::uint64_t> last_refusal{0};
  // Requests refused as stale_sequence: (count << 32 | the newest one's sequence).
  std::atomic<std::uint64_t> stale{0};
  static constexpr std::uint64_t kValid = 1ULL << 63U;
};

// The loop's end of the channel: which reference is active, and the switch to a new one at a
// cycle boundary (one index exchange, no copy). Real-time safe.
class ReferenceSwitch {
 public:
  // What poll() did to the active reference.
  struct Change {
    bool changed = false;
    StartMode mode = StartMode::replace;
    double start_at_s = 0.0;  // append, cancel: the old reference's time of the switch
  };

  explicit ReferenceSwitch(ReferenceChannel& channel) : channel_(&channel) {}

  // At the start of a cycle: take a new publication, drop what no longer applies, and switch
  // when one is due. t_s: time on the active reference (unclamped), meaningful when running
  // (TRACKING or STOPPING).
  Change poll(ControllerState state, bool running, double t_s);
  // At the end of a cycle.
  void publish(const LoopSnapshot& base);

  // null: the config's [trajectory] is active.
  [[nodiscard]] const RuntimeTrajectory* active() const {
    return active_ < 0 ? nullptr : &channel_->references.slot(held_[active_]).trajectory;
  }
  [[nodiscard]] ReferenceStatus status(double t_s, double duration_s) const;
  [[nodiscard]] std::uint64_t generation() const { return generation_; }

 private:
  using Index = SlotExchange<ReferenceSlot, 2>::Index;
  [[nodiscard]] const ReferenceTicket& ticket(int held) const {
    return channel_->references.slot(held_[held]).ticket;
  }
  void drop(int held);
  void activate(int held);
  void take(ControllerState state);

  ReferenceChannel* channel_;
  std::array<Index, 2> held_{SlotExchange<ReferenceSlot, 2>::reader_slot(0),
                             SlotExchange<ReferenceSlot, 2>::reader_slot(1)};
  int active_ = -1;  // index into held_, or -1: the config's trajectory
  int staged_ = -1;
  std::uint64_t generation_ = 0;
  std::uint64_t taken_ = 0;
  bool replaced_ = false;            // take() activated a replace this cycle
  std::uint32_t drop_sequence_ = 0;  // the newest publication dropped, and why
  ReferenceReason drop_reason_ = ReferenceReason::ok;
};

}  // namespace tclf::firmware
