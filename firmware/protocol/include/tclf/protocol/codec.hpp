#pragma once
// Encode and decode the tclf message set (see messages.hpp for layouts). encode() quantises
// (round to nearest, saturating at the ends of each signal's range), fills counter and CRC.
// decode() trusts nothing: it checks flags, ID, DLC, CRC, counter != 15, enum ranges and that
// every reserved bit is zero, and returns the first failure as a value.
#include <array>
#include <cstdint>
#include <expected>
#include <variant>

#include "tclf/hal/can_bus.hpp"
#include "tclf/protocol/messages.hpp"

namespace tclf::protocol {

enum class DecodeError : std::uint8_t {
  unknown_id,         // not an ID of this message (or of any, for decode_any)
  wrong_dlc,          // DLC is not 8
  extended_or_rtr,    // 29-bit ID or remote frame: never ours
  wrong_crc,          // CRC over Data ID + payload does not match byte 0
  invalid_counter,    // alive counter 15
  out_of_range,       // an enum value or raw value outside the documented range
  reserved_bits_set,  // a bit that no signal covers is 1
};
inline constexpr std::size_t kDecodeErrorCount = 7;

const char* to_string(DecodeError error);

template <class Msg>
struct Decoded {
  Msg msg;
  std::uint8_t alive_counter;
};

// One overload per message. alive_counter is taken mod 16 and 15 is sent as 0: use AliveCounter.
hal::CanFrame encode(const WheelOdometry& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const DriveStatus& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const DriveCommand& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const SupervisorCommand& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const ControllerStatus& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const TelemetryError& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const TelemetryLyapunov& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const SimGroundTruth& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const FirmwareVersion& msg, std::uint8_t alive_counter);
hal::CanFrame encode(const ReferenceStatus& msg, std::uint8_t alive_counter);

std::expected<Decoded<WheelOdometry>, DecodeError> decode_wheel_odometry(const hal::CanFrame& f);
std::expected<Decoded<DriveStatus>, DecodeError> decode_drive_status(const hal::CanFrame& f);
std::expected<Decoded<DriveCommand>, DecodeError> decode_drive_command(const hal::CanFrame& f);
std::expected<Decoded<SupervisorCommand>, DecodeError> decode_supervisor_command(
    const hal::CanFrame& f);
std::expected<Decoded<ControllerStatus>, DecodeError> decode_controller_status(
    const hal::CanFrame& f);
std::expected<Decoded<TelemetryError>, DecodeError> decode_telemetry_error(const hal::CanFrame& f);
std::expected<Decoded<TelemetryLyapunov>, DecodeError> decode_telemetry_lyapunov(
    const hal::CanFrame& f);
std::expected<Decoded<SimGroundTruth>, DecodeError> decode_sim_ground_truth(const hal::CanFrame& f);
std::expected<Decoded<FirmwareVersion>, DecodeError> decode_firmware_version(
    const hal::CanFrame& f);
std::expected<Decoded<ReferenceStatus>, DecodeError> decode_reference_status(
    const hal::CanFrame& f);

// The FirmwareVersion pages that together say `identity`, in page order: what the controller
// sends (each with the message's next alive counter).
std::array<FirmwareVersion, kVersionPageCount> version_frames(const FirmwareIdentity& identity);
// A receiver's side: the fields of one received page into identity; false for an unknown page.
bool merge_version_page(const FirmwareVersion& page, FirmwareIdentity& identity);

// The ReferenceStatus pages that together say `report`, in page order.
std::array<ReferenceStatus, kReferencePageCount> reference_frames(const ReferenceReport& report);
// One page of `report` (the fields of every page, and those of `page`).
ReferenceStatus reference_page(const ReferenceReport& report, ReferencePage page);
// A receiver's side: the fields of one received page into report; false for an unknown page.
bool merge_reference_page(const ReferenceStatus& page, ReferenceReport& report);

// What the drive will see: decode(encode(cmd)). Check *this* against the input constraint.
DriveCommand quantized(const DriveCommand& cmd);
// One wheel speed as it arrives after quantisation (0 for NaN/Inf).
double quantized_wheel_speed_radps(double speed_radps);

// Whatever arrives: kind + counter + the decoded value (std::get_if on msg; no RTTI, no heap).
using AnyMessageValue = std::variant<WheelOdometry, DriveStatus, DriveCommand, SupervisorCommand,
                                     ControllerStatus, TelemetryError, TelemetryLyapunov,
                                     SimGroundTruth, FirmwareVersion, ReferenceStatus>;
struct AnyMessage {
  MessageKind kind;
  std::uint8_t alive_counter;
  AnyMessageValue msg;  // variant index == static_cast<size_t>(kind)
};

// The error of a failed decode_any, with the message kind when the ID was one of ours.
struct AnyDecodeError {
  DecodeError error;
  bool known_kind;   // false for unknown_id / extended_or_rtr of a foreign frame
  MessageKind kind;  // valid when known_kind
};

std::expected<AnyMessage, AnyDecodeError> decode_any(const hal::CanFrame& frame);

// encode() of whichever message the variant holds.
hal::CanFrame encode_any(const AnyMessageValue& msg, std::uint8_t alive_counter);

// Rejected and accepted frame counts, with the reason (saturating). Row kMessageKindCount
// collects frames whose ID is not ours.
struct DecodeStats {
  std::array<std::array<std::uint32_t, kDecodeErrorCount>, kMessageKindCount + 1> rejected{};
  std::array<std::uint32_t, kMessageKindCount> accepted{};

  void record(const std::expected<AnyMessage, AnyDecodeError>& result);
  void record_accepted(MessageKind kind);
  void record_rejected(MessageKind kind, DecodeError error);
  void record_rejected_unknown(DecodeError error);
  [[nodiscard]] std::uint32_t rejected_total() const;
  [[nodiscard]] std::uint32_t rejected_count(MessageKind kind, DecodeError error) const;
};

// decode_any() and record the outcome in stats.
std::expected<AnyMessage, AnyDecodeError> decode_any(const hal::CanFrame& frame,
                                                     DecodeStats& stats);

}  // namespace tclf::protocol
