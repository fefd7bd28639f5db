#pragma once
// Controller state machine: IDLE -> TRACKING -> STOPPING -> IDLE, plus a latched FAULT.
// Pure logic: the loop gathers the facts of one cycle into StateMachineInputs, step() decides.
// No I/O, no clock, no allocation.
#include <cstdint>

#include "tclf/firmware/faults.hpp"
#include "tclf/hal/clock.hpp"
#include "tclf/protocol/messages.hpp"

namespace tclf::firmware {

using hal::TimeNs;  // one clock type for the whole firmware

// The one state enum: the bus's (ControllerStatus.controller_state), no cast in between.
using ControllerState = protocol::ControllerState;

const char* to_string(ControllerState state);

// The freshness challenge that enable and fault_reset must carry (docs/protocol.md, "Fresh
// enable and reset"). The E2E alive counter has 15 values and the checker forgets it after its
// timeout, so a recorded frame passes it again later; the challenge changes on every state change
// and every enable/reset attempt, so a recorded frame matches only the moment it was made for.
// Value k is mix16(seed + k): seed + k (mod 2^16) takes 2^16 different values for k = 0..65535
// and mix16 is a bijection, so no value repeats within one run; after 65536 values the sequence
// is used up and every enable/reset is refused until a restart (a wrap would bring old values
// back). The seed is random at start-up, so the sequence of the last run does not come back: a
// frame recorded before a restart matches with probability 2^-16 per try, and each try moves on.
class FreshnessChallenge {
 public:
  static constexpr std::uint32_t kValues = 1u << 16;

  explicit FreshnessChallenge(std::uint16_t seed) : seed_(seed) {}

  [[nodiscard]] std::uint16_t value() const;
  [[nodiscard]] bool used_up() const { return used_up_; }
  [[nodiscard]] bool accepts(std::uint16_t challenge) const {
    return !used_up_ && challenge == value();
  }
  void advance() {
    if (index_ + 1 < kValues) {
      ++index_;
    } else {
      used_up_ = true;
    }
  }

 private:
  std::uint16_t seed_;
  std::uint32_t index_ = 0;
  bool used_up_ = false;
};

struct StateMachineConfig {
  std::uint16_t challenge_seed = 0;  // random at start-up (see FreshnessChallenge)
};

// The facts of one cycle (no time: every timeout is judged where its data is, e.g. a stream's
// freshness and E2E health by its one owner, protocol::StreamHealth); the state machine decides.
struct StateMachineInputs {
  // The faults whose condition holds this cycle, each reacting as kFaultReactions says
  // (fault_reactions.hpp). The loop raises every one where its data is (UpdateStage::
  // machine_inputs, the loop's own overruns and send errors), but stale_challenge, which step()
  // raises from the enable's challenge; those found after step() in the same cycle (a
  // non-finite output, the write stage's command check) come through fault_now().
  FaultSet raised;
  // Faults held against an enable only: a stream fresh again whose E2E check has not cleared
  // its hysteresis (e2e.hpp) refuses an enable without latching anew.
  FaultSet blocks_enable;
  // Supervisor requests received valid this cycle (estop and disable are faults in `raised`),
  // each with the challenge it carried (SupervisorCommand.challenge). step() checks both against
  // the current challenge: an enable without it raises stale_challenge, a reset without it is
  // ignored.
  bool enable_request = false;
  std::uint16_t enable_challenge = 0;
  bool fault_reset_request = false;
  std::uint16_t fault_reset_challenge = 0;
  // An enable or fault_reset frame arrived this cycle, even one the loop dropped (bad counter,
  // no trajectory): the challenge moves on, so that frame cannot be sent again later.
  bool challenge_used = false;
  bool stopped = false;  // command is zero and the chair is at rest
};

struct StateMachineOutput {
  ControllerState state = ControllerState::idle;
  bool entered_tracking = false;  // start the trajectory clock and reset odometry this cycle
  bool fault_cleared = false;     // a reset took FAULT to IDLE this cycle
  // FaultSet bits (fault_bit::*): why we are stopping / faulted (latched), and what blocked the
  // last enable (0 = accepted).
  std::uint32_t reasons = fault_bit::none;
  std::uint32_t enable_reject = fault_bit::none;
};

class StateMachine {
 public:
  explicit StateMachine(const StateMachineConfig& config) : challenge_(config.challenge_seed) {}

  StateMachineOutput step(const StateMachineInputs& in);

  // Faults found after step() in the same cycle (a NaN controller output, the write stage's
  // command check), each a fault_now row of kFaultReactions: FAULT at once, as in step().
  void fault_now(FaultSet faults) {
    if (state_ != ControllerState::fault) {
      reasons_ = FaultSet{};
      challenge_.advance();  // a state change
    }
    state_ = ControllerState::fault;
    reasons_ |= faults;
  }

  [[nodiscard]] ControllerState state() const { return state_; }
  [[nodiscard]] std::uint32_t reasons() const { return reasons_.bits(); }
  // What the next enable / fault_reset must carry; publish it in ControllerStatus.
  [[nodiscard]] std::uint16_t challenge() const { return challenge_.value(); }

 private:
  // Whether a request of this cycle is there and carries the current challenge (the one rule for
  // enable and fault_reset, docs/protocol.md "Fresh enable and reset").
  [[nodiscard]] bool fresh(bool request, std::uint16_t challenge) const {
    return request && challenge_.accepts(challenge);
  }
  // One state each; `present` is the cycle's raised faults.
  void step_idle(const StateMachineInputs& in, FaultSet present, StateMachineOutput& out);
  void step_tracking(FaultSet present);
  void step_stopping(const StateMachineInputs& in, FaultSet present);
  void step_fault(FaultSet present, bool reset, StateMachineOutput& out);

  ControllerState state_ = ControllerState::idle;
  FaultSet reasons_;
  FaultSet enable_reject_;
  FreshnessChallenge challenge_;
};

}  // namespace tclf::firmware
