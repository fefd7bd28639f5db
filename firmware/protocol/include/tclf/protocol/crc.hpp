#pragma once
// CRC-8 SAE J1850 as used by AUTOSAR E2E Profile 1 and 11: polynomial 0x1D, initial value 0xFF,
// final XOR 0xFF, no reflection. Check value over ASCII "123456789" is 0x4B.
#include <array>
#include <cstddef>
#include <cstdint>
#include <span>

namespace tclf::protocol {

namespace detail {
constexpr std::array<std::uint8_t, 256> make_crc8_sae_j1850_table() {
  std::array<std::uint8_t, 256> table{};
  for (std::size_t i = 0; i < table.size(); ++i) {
    auto crc = static_cast<std::uint8_t>(i);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x80U) != 0 ? static_cast<std::uint8_t>((crc << 1U) ^ 0x1DU)
                               : static_cast<std::uint8_t>(crc << 1U);
    }
    table[i] = crc;
  }
  return table;
}
inline constexpr std::array<std::uint8_t, 256> kCrc8SaeJ1850Table = make_crc8_sae_j1850_table();
}  // namespace detail

inline constexpr std::uint8_t kCrc8SaeJ1850Init = 0xFF;
inline constexpr std::uint8_t kCrc8SaeJ1850XorOut = 0xFF;

// Continues a CRC over more bytes: `crc` is the register value *before* the final XOR.
constexpr std::uint8_t crc8_sae_j1850_update(std::uint8_t crc,
                                             std::span<const std::uint8_t> bytes) {
  for (const std::uint8_t byte : bytes) {
    crc = detail::kCrc8SaeJ1850Table[static_cast<std::uint8_t>(crc ^ byte)];
  }
  return crc;
}

// The complete CRC (init 0xFF, final XOR 0xFF) over `bytes`.
constexpr std::uint8_t crc8_sae_j1850(std::span<const std::uint8_t> bytes) {
  return static_cast<std::uint8_t>(crc8_sae_j1850_update(kCrc8SaeJ1850Init, bytes) ^
                                   kCrc8SaeJ1850XorOut);
}

// The E2E CRC of one frame: over the 16-bit Data ID, low byte first then high byte (Profile 1
// "both bytes" mode), then payload bytes 1..7 (everything after the CRC byte).
constexpr std::uint8_t e2e_crc(std::uint16_t data_id, const std::array<std::uint8_t, 8>& payload) {
  const std::array<std::uint8_t, 2> id_bytes = {static_cast<std::uint8_t>(data_id & 0xFFU),
                                                static_cast<std::uint8_t>(data_id >> 8U)};
  std::uint8_t crc = crc8_sae_j1850_update(kCrc8SaeJ1850Init, id_bytes);
  crc = crc8_sae_j1850_update(crc, std::span<const std::uint8_t>(payload).subspan(1));
  return static_cast<std::uint8_t>(crc ^ kCrc8SaeJ1850XorOut);
}

}  // namespace tclf::protocol
