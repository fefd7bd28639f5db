#pragma once
// The fuzzer's input format, shared by the harness and the seed generator: a sequence of
// 12-byte records, one received frame each:
//   bytes 0-1   CAN ID (bits 0..10), bit 14 = extended, bit 15 = RTR (little-endian)
//   byte  2     DLC as received (may be > 8)
//   bytes 3-10  data
//   byte  11    time since the previous record [ms]
#include <array>
#include <cstddef>
#include <cstdint>

#include "tclf/hal/can_bus.hpp"

namespace tclf::protocol::fuzz {

inline constexpr std::size_t kRecordSize = 12;

inline hal::CanFrame frame_from_record(const std::uint8_t* record) {
  hal::CanFrame frame;
  const auto word = static_cast<std::uint16_t>(record[0] | (record[1] << 8U));
  frame.id = word & 0x7FFU;
  frame.extended = (word & 0x4000U) != 0;
  frame.rtr = (word & 0x8000U) != 0;
  frame.dlc = record[2];
  for (std::size_t i = 0; i < 8; ++i) {
    frame.data[i] = record[3 + i];
  }
  return frame;
}

inline std::array<std::uint8_t, kRecordSize> record_from_frame(const hal::CanFrame& frame,
                                                               std::uint8_t dt_ms) {
  std::array<std::uint8_t, kRecordSize> record{};
  const auto word = static_cast<std::uint16_t>(
      (frame.id & 0x7FFU) | (frame.extended ? 0x4000U : 0U) | (frame.rtr ? 0x8000U : 0U));
  record[0] = static_cast<std::uint8_t>(word & 0xFFU);
  record[1] = static_cast<std::uint8_t>(word >> 8U);
  record[2] = frame.dlc;
  for (std::size_t i = 0; i < 8; ++i) {
    record[3 + i] = frame.data[i];
  }
  record[11] = dt_ms;
  return record;
}

}  // namespace tclf::protocol::fuzz
