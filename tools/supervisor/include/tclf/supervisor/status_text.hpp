#pragma once
// tclf-supervisor status: what the controller says on the bus, as text a person reads.
// Fault and status flags carry their names from the fault table (faults.hpp) through
// flag_names(), the one place that reads it.
#include <cstdint>
#include <optional>
#include <string>

#include "tclf/hal/can_bus.hpp"
#include "tclf/protocol/protocol.hpp"

namespace tclf::supervisor {

// The names of the fault-table rows on ControllerStatus flag bit `bus_bit` (0..15), joined by
// '/' when rows share the bit ("odometry_timeout/odometry_lost"); "other" for the catch-all bit.
std::string flag_names(unsigned bus_bit);

const char* state_name(protocol::ControllerState state);  // "IDLE", "TRACKING", ...
// "estop,bus_off", or "none".
std::string fault_names(std::uint16_t fault_bits);
std::string status_names(std::uint8_t status_bits);

std::string format_status(const protocol::ControllerStatus& status);
std::string format_telemetry(const protocol::TelemetryError& error);
std::string format_telemetry(const protocol::TelemetryLyapunov& lyapunov);
std::string format_identity(const protocol::FirmwareIdentity& identity);
// "reference=runtime id=7 t=12.34 s remaining=3.10 s last_sequence=5 last_refusal=..." with what
// to do about a refusal (kReferenceReasons).
std::string format_reference(const protocol::ReferenceReport& report);

// Reads the controller's frames in order. Each ControllerStatus gives one line with the latest
// telemetry values; a complete FirmwareVersion set (all pages) gives one line when it is new or
// changed; a complete ReferenceStatus set gives one line when it is new or says something new
// (another reference, a new answer or refusal: not the progress alone). Frames that fail decode
// are counted.
class StatusMonitor {
 public:
  struct Line {
    enum Kind : std::uint8_t { status, version, reference } kind;
    std::string text;
  };

  std::optional<Line> feed(const hal::CanFrame& frame);

  [[nodiscard]] bool has_version() const { return printed_version_.has_value(); }
  [[nodiscard]] bool has_reference() const { return printed_reference_.has_value(); }
  [[nodiscard]] std::uint32_t bad_frames() const { return bad_frames_; }

 private:
  std::optional<Line> on_version(const protocol::FirmwareVersion& page);
  std::optional<Line> on_reference(const protocol::ReferenceStatus& page);

  std::optional<protocol::TelemetryError> error_;
  std::optional<protocol::TelemetryLyapunov> lyapunov_;
  protocol::FirmwareIdentity identity_{};
  unsigned pages_seen_ = 0;  // bit per VersionPage
  std::optional<protocol::FirmwareIdentity> printed_version_;
  protocol::ReferenceReport reference_{};
  unsigned reference_pages_seen_ = 0;  // bit per ReferencePage
  std::optional<protocol::ReferenceReport> printed_reference_;
  std::uint32_t bad_frames_ = 0;
};

}  // namespace tclf::supervisor
