#pragma once
// The one table of the controller's faults and statuses. Each row gives the internal bit (the
// state machine's fault_bit::* / status_bit::*), the bus bit (ControllerStatus flags, the
// codec's controller_fault::* / controller_status_flag::*), the reaction, the reset policy and a
// one-line doc. The state machine takes its reactions from it, messages.hpp its bus constants
// and DBC signals, tclf-protocol-doc the DBC and the fault table of docs/protocol.md
// (--faults-markdown). Edit a fault here and nowhere else.
// No dependency on the state machine: the protocol library holds the table, the firmware reads it.
#include <array>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <span>
#include <string_view>

namespace tclf::protocol {

// Which internal word a row's bit lives in.
enum class FaultWord : std::uint8_t {
  fault,   // StateMachineOutput::reasons / enable_reject (fault_bit::*)
  status,  // the loop's status word (status_bit::*): reported, never a reason to stop
};

// What the state machine does while a row's condition holds.
enum class FaultReaction : std::uint8_t {
  report,               // a status: published, changes no state
  refuse_enable,        // only refuses an enable (enable_reject); nothing moves
  stop,                 // TRACKING: STOPPING (ramp within the limits), then IDLE at rest
  stop_then_fault,      // TRACKING: STOPPING, then FAULT at rest; seen while STOPPING too
  latch,                // as stop_then_fault, and from IDLE (or in FAULT) FAULT at once
  fault_when_stopping,  // STOPPING: FAULT at once (the ramp can no longer be watched)
  fault_now,            // any state: FAULT at once, command zero this cycle
};

// How a row's bit goes away again.
enum class ResetPolicy : std::uint8_t {
  not_latched,            // nothing to reset: the state returns to IDLE, a new enable starts
  next_enable,            // held in enable_reject until the next enable attempt
  fault_reset,            // FAULT until a fault_reset carrying the current challenge
  fault_reset_when_gone,  // ... in a cycle in which the cause no longer holds
  self_clearing,          // a status: recomputed every cycle
};

// ControllerStatus carries 16 flag bits at payload bits 16..31: fault bits, and status flag k at
// flag bit kStatusFlagShift + k. Flag bit 15 is the codec's `other` (undefined bits fold into it),
// not a row of this table.
inline constexpr unsigned kStatusFlagShift = 12;
inline constexpr unsigned kStatusFlagCount = 1;  // flag bits 12 .. 12 + count - 1 are statuses
inline constexpr unsigned kBusFlagOther = 15;
inline constexpr std::int8_t kNoBusBit = -1;

struct FaultInfo {
  const char* name;  // fault_bit::name or status_bit::name
  FaultWord word;
  std::uint8_t bit;        // bit index in its word (0..31)
  std::int8_t bus_bit;     // ControllerStatus flag bit (payload bit 16 + it), or kNoBusBit
  const char* bus_signal;  // its DBC signal name (nullptr when not on the bus)
  FaultReaction reaction;  // what the state machine does
  bool refuses_enable;     // an enable is refused while the condition holds
  ResetPolicy reset;       // how the bit goes away
  const char* doc;         // one line, ASCII (it is the DBC comment too)
};

// Rows that share a bus bit share its signal; the DBC comment is the first such row's doc.
inline constexpr std::array<FaultInfo, 25> kFaultTable = {{
    {"odometry_timeout", FaultWord::fault, 0, 0, "fault_odometry_timeout", FaultReaction::stop,
     true, ResetPolicy::not_latched, "WheelOdometry timeout ([timeouts] odometry_ms)"},
    {"odometry_lost", FaultWord::fault, 1, 0, "fault_odometry_timeout",
     FaultReaction::fault_when_stopping, false, ResetPolicy::fault_reset,
     "No valid WheelOdometry within [timeouts] odometry_fault_ms while stopping"},
    {"odometry_e2e", FaultWord::fault, 2, 1, "fault_odometry_e2e", FaultReaction::latch, true,
     ResetPolicy::fault_reset_when_gone, "WheelOdometry E2E faulted"},
    {"odometry_implausible", FaultWord::fault, 3, 13, "fault_odometry_implausible",
     FaultReaction::stop_then_fault, false, ResetPolicy::fault_reset,
     "WheelOdometry tick jump beyond the wheel-speed limit"},
    {"drive_status_timeout", FaultWord::fault, 4, 2, "fault_drive_status_timeout",
     FaultReaction::stop_then_fault, true, ResetPolicy::fault_reset, "DriveStatus timeout"},
    {"drive_fault", FaultWord::fault, 5, 4, "fault_drive_fault", FaultReaction::latch, true,
     ResetPolicy::fault_reset, "The drive reports a fault"},
    {"estop", FaultWord::fault, 6, 5, "fault_estop", FaultReaction::fault_now, false,
     ResetPolicy::fault_reset_when_gone, "E-stop requested by supervisor"},
    {"bus_off", FaultWord::fault, 7, 9, "fault_can_bus", FaultReaction::fault_now, false,
     ResetPolicy::fault_reset_when_gone, "CAN bus-off or interface down"},
    {"non_finite", FaultWord::fault, 8, 6, "fault_nonfinite", FaultReaction::fault_now, false,
     ResetPolicy::fault_reset_when_gone, "NaN/Inf in state or command"},
    {"overruns", FaultWord::fault, 9, 8, "fault_loop_overrun", FaultReaction::fault_now, false,
     ResetPolicy::fault_reset_when_gone,
     "Control loop overrun ([safety] overruns_to_fault in a row)"},
    {"reverse_tracking", FaultWord::fault, 10, 14, "fault_reverse_tracking",
     FaultReaction::stop_then_fault, false, ResetPolicy::fault_reset,
     "Heading error held near pi (reverse tracking)"},
    {"trajectory_end", FaultWord::fault, 11, kNoBusBit, nullptr, FaultReaction::stop, false,
     ResetPolicy::not_latched, "Not a fault: the trajectory ended"},
    {"disabled", FaultWord::fault, 12, kNoBusBit, nullptr, FaultReaction::stop, false,
     ResetPolicy::not_latched, "Not a fault: the supervisor sent disable"},
    {"command_check", FaultWord::fault, 13, 7, "fault_constraint_check", FaultReaction::fault_now,
     false, ResetPolicy::fault_reset, "A computed command failed the input constraint check"},
    {"drive_not_neutral", FaultWord::fault, 14, kNoBusBit, nullptr, FaultReaction::refuse_enable,
     true, ResetPolicy::next_enable, "Enable refused: the drive does not report a zero setpoint"},
    {"drive_status_e2e", FaultWord::fault, 15, 3, "fault_drive_status_e2e", FaultReaction::latch,
     true, ResetPolicy::fault_reset_when_gone, "DriveStatus E2E faulted"},
    {"supervisor_e2e", FaultWord::fault, 16, 10, "fault_supervisor_e2e", FaultReaction::latch,
     false, ResetPolicy::fault_reset_when_gone, "SupervisorCommand E2E faulted"},
    {"trajectory", FaultWord::fault, 17, 11, "fault_trajectory", FaultReaction::latch, false,
     ResetPolicy::fault_reset_when_gone, "A request named a trajectory that is not configured"},
    {"localization_refused", FaultWord::fault, 18, kNoBusBit, nullptr, FaultReaction::stop, true,
     ResetPolicy::not_latched,
     "[localization] mode stop: refusals_in_row pose corrections refused in a row"},
    {"localization_outside_region", FaultWord::fault, 19, kNoBusBit, nullptr, FaultReaction::stop,
     false, ResetPolicy::not_latched,
     "A localization correction put V beyond alpha_max (outside W): stopped, not steered back"},
    {"stale_challenge", FaultWord::fault, 24, kNoBusBit, nullptr, FaultReaction::refuse_enable,
     true, ResetPolicy::next_enable,
     "Enable refused: it did not carry the current challenge (replayed or stale)"},
    {"outside_certified_region", FaultWord::status, 0, 12, "status_outside_region",
     FaultReaction::report, false, ResetPolicy::self_clearing,
     "Status, not a fault: error norm or V beyond the certified region W"},
    {"enable_rejected", FaultWord::status, 1, kNoBusBit, nullptr, FaultReaction::report, false,
     ResetPolicy::self_clearing, "The last enable was refused (see enable_reject)"},
    {"command_shrunk", FaultWord::status, 2, kNoBusBit, nullptr, FaultReaction::report, false,
     ResetPolicy::self_clearing, "Quantisation pushed the command outside U; it was shrunk"},
    {"localization_degraded", FaultWord::status, 3, kNoBusBit, nullptr, FaultReaction::report,
     false, ResetPolicy::self_clearing,
     "[localization] refusals_in_row pose corrections refused in a row (until one is accepted)"},
}};

constexpr std::uint32_t mask_of(const FaultInfo& row) { return std::uint32_t{1} << row.bit; }
constexpr bool on_bus(const FaultInfo& row) { return row.bus_bit != kNoBusBit; }
constexpr std::uint16_t bus_flag_of(const FaultInfo& row) {
  return on_bus(row) ? static_cast<std::uint16_t>(1U << static_cast<unsigned>(row.bus_bit))
                     : std::uint16_t{0};
}

constexpr const char* to_string(FaultReaction reaction) {
  switch (reaction) {
    case FaultReaction::report:
      return "report only";
    case FaultReaction::refuse_enable:
      return "refuse enable";
    case FaultReaction::stop:
      return "STOPPING, then IDLE";
    case FaultReaction::stop_then_fault:
      return "STOPPING, then FAULT";
    case FaultReaction::latch:
      return "STOPPING, then FAULT; from IDLE FAULT at once";
    case FaultReaction::fault_when_stopping:
      return "while STOPPING: FAULT at once";
    case FaultReaction::fault_now:
      return "FAULT at once, zero command";
  }
  return nullptr;  // not a reaction: fault_table_problem() reports it
}

constexpr const char* to_string(ResetPolicy reset) {
  switch (reset) {
    case ResetPolicy::not_latched:
      return "none (not latched)";
    case ResetPolicy::next_enable:
      return "next enable attempt";
    case ResetPolicy::fault_reset:
      return "fault_reset";
    case ResetPolicy::fault_reset_when_gone:
      return "fault_reset once the cause is gone";
    case ResetPolicy::self_clearing:
      return "self-clearing (every cycle)";
  }
  return nullptr;
}

// The internal bits of the rows in `word` whose reaction is one of `reactions`.
constexpr std::uint32_t reaction_mask(FaultWord word,
                                      std::initializer_list<FaultReaction> reactions,
                                      std::span<const FaultInfo> table = kFaultTable) {
  std::uint32_t mask = 0;
  for (const FaultInfo& row : table) {
    for (const FaultReaction r : reactions) {
      if (row.word == word && row.reaction == r) {
        mask |= mask_of(row);
      }
    }
  }
  return mask;
}

constexpr std::uint32_t reset_mask(ResetPolicy reset,
                                   std::span<const FaultInfo> table = kFaultTable) {
  std::uint32_t mask = 0;
  for (const FaultInfo& row : table) {
    if (row.word == FaultWord::fault && row.reset == reset) {
      mask |= mask_of(row);
    }
  }
  return mask;
}

constexpr std::uint32_t refuses_enable_mask(std::span<const FaultInfo> table = kFaultTable) {
  std::uint32_t mask = 0;
  for (const FaultInfo& row : table) {
    if (row.word == FaultWord::fault && row.refuses_enable) {
      mask |= mask_of(row);
    }
  }
  return mask;
}

// The ControllerStatus flag bits (16-bit flags field) of the rows in `word`.
constexpr std::uint16_t bus_flags_mask(FaultWord word,
                                       std::span<const FaultInfo> table = kFaultTable) {
  std::uint16_t mask = 0;
  for (const FaultInfo& row : table) {
    if (row.word == word) {
      mask = static_cast<std::uint16_t>(mask | bus_flag_of(row));
    }
  }
  return mask;
}

// Maps internal bits of `word` to ControllerStatus flag bits, row by row (several internal bits
// may share one bus bit, e.g. odometry_timeout and odometry_lost).
constexpr std::uint16_t bus_flags_of(FaultWord word, std::uint32_t bits,
                                     std::span<const FaultInfo> table = kFaultTable) {
  std::uint16_t flags = 0;
  for (const FaultInfo& row : table) {
    if (row.word == word && (bits & mask_of(row)) != 0) {
      flags = static_cast<std::uint16_t>(flags | bus_flag_of(row));
    }
  }
  return flags;
}

constexpr bool same_text(const char* a, const char* b) {
  if (a == nullptr || b == nullptr) {
    return a == b;
  }
  return std::string_view(a) == std::string_view(b);
}

// nullptr when the table is consistent, else what is wrong (tests print it; kFaultTable is
// static_assert-ed below).
constexpr const char* fault_table_problem(std::span<const FaultInfo> table) {
  for (std::size_t i = 0; i < table.size(); ++i) {
    const FaultInfo& a = table[i];
    if (a.name == nullptr || a.doc == nullptr || a.bit >= 32) {
      return "a row without a name or doc, or a bit beyond 31";
    }
    if (to_string(a.reaction) == nullptr || to_string(a.reset) == nullptr) {
      return "a row without a reaction or reset policy";
    }
    if (on_bus(a) != (a.bus_signal != nullptr)) {
      return "a bus bit without a DBC signal name, or a signal name without a bus bit";
    }
    if (on_bus(a) && (a.bus_bit < 0 || a.bus_bit > 15 || a.bus_bit == kBusFlagOther)) {
      return "a bus bit outside the ControllerStatus flags (0..14; 15 is `other`)";
    }
    const bool status_flag = on_bus(a) && static_cast<unsigned>(a.bus_bit) >= kStatusFlagShift &&
                             static_cast<unsigned>(a.bus_bit) < kStatusFlagShift + kStatusFlagCount;
    if (on_bus(a) && status_flag != (a.word == FaultWord::status)) {
      return "a fault on a status flag bit, or a status on a fault bit";
    }
    if ((a.word == FaultWord::status) !=
        (a.reaction == FaultReaction::report || a.reset == ResetPolicy::self_clearing)) {
      return "a fault that only reports, or a status with a reaction";
    }
    if ((a.word == FaultWord::status) &&
        (a.reaction != FaultReaction::report || a.reset != ResetPolicy::self_clearing ||
         a.refuses_enable)) {
      return "a status must report only and clear itself";
    }
    if ((a.reaction == FaultReaction::refuse_enable) != (a.reset == ResetPolicy::next_enable)) {
      return "refuse_enable rows (and only they) clear at the next enable";
    }
    if (a.reaction == FaultReaction::refuse_enable && !a.refuses_enable) {
      return "a refuse_enable row that does not refuse an enable";
    }
    if ((a.reset == ResetPolicy::fault_reset || a.reset == ResetPolicy::fault_reset_when_gone) &&
        !on_bus(a)) {
      return "a latched fault that ControllerStatus does not show";
    }
    if ((a.reaction == FaultReaction::stop) != (a.reset == ResetPolicy::not_latched)) {
      return "stop rows (and only they) end in IDLE without a reset";
    }
    for (std::size_t j = i + 1; j < table.size(); ++j) {
      const FaultInfo& b = table[j];
      if (same_text(a.name, b.name)) {
        return "two rows with the same name";
      }
      if (a.word == b.word && a.bit == b.bit) {
        return "two rows with the same internal bit";
      }
      if (on_bus(a) && on_bus(b) &&
          (a.bus_bit == b.bus_bit) != same_text(a.bus_signal, b.bus_signal)) {
        return "one bus bit with two signal names, or one signal name on two bus bits";
      }
    }
  }
  return nullptr;
}
static_assert(fault_table_problem(kFaultTable) == nullptr,
              "kFaultTable is inconsistent: tests/firmware/test_fault_table prints why");

namespace detail {
// Never defined: reaching it in a constant expression is a compile error that names the cause.
void name_is_not_in_kFaultTable();
}  // namespace detail

// The row of an internal name (compile-time only: an unknown name does not compile).
consteval const FaultInfo& fault_row(FaultWord word, std::string_view name) {
  for (const FaultInfo& row : kFaultTable) {
    if (row.word == word && name == row.name) {
      return row;
    }
  }
  detail::name_is_not_in_kFaultTable();
  return kFaultTable[0];
}

// The ControllerStatus flag bit of a DBC signal name (compile-time only).
consteval std::uint16_t bus_flag_of_signal(std::string_view signal) {
  for (const FaultInfo& row : kFaultTable) {
    if (row.bus_signal != nullptr && signal == row.bus_signal) {
      return bus_flag_of(row);
    }
  }
  detail::name_is_not_in_kFaultTable();
  return 0;
}

// The index in kFaultTable of the first row that puts a DBC signal on ControllerStatus flag bit
// `bus_bit`, or -1.
constexpr int fault_row_on_bus(unsigned bus_bit) {
  for (std::size_t i = 0; i < kFaultTable.size(); ++i) {
    if (on_bus(kFaultTable[i]) && static_cast<unsigned>(kFaultTable[i].bus_bit) == bus_bit) {
      return static_cast<int>(i);
    }
  }
  return -1;
}

}  // namespace tclf::protocol
