#include <gtest/gtest.h>

#include <array>
#include <cstdint>

#include "tclf/protocol/crc.hpp"

namespace tclf::protocol {
namespace {

TEST(Crc8SaeJ1850, CheckValueOver123456789Is0x4B) {
  constexpr std::array<std::uint8_t, 9> check = {'1', '2', '3', '4', '5', '6', '7', '8', '9'};
  static_assert(crc8_sae_j1850(check) == 0x4B);
  EXPECT_EQ(crc8_sae_j1850(check), 0x4B);
}

TEST(Crc8SaeJ1850, AutosarExampleVectors) {
  // AUTOSAR SWS CRC Library, CRC8 (SAE J1850) examples.
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 4>{0x00, 0x00, 0x00, 0x00}), 0x59);
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 3>{0xF2, 0x01, 0x83}), 0x37);
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 4>{0x0F, 0xAA, 0x00, 0x55}), 0x79);
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 4>{0x00, 0xFF, 0x55, 0x11}), 0xB8);
  EXPECT_EQ(crc8_sae_j1850(
                std::array<std::uint8_t, 9>{0x33, 0x22, 0x55, 0xAA, 0xBB, 0xCC, 0xDD, 0xEE, 0xFF}),
            0xCB);
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 3>{0x92, 0x6B, 0x55}), 0x8C);
  EXPECT_EQ(crc8_sae_j1850(std::array<std::uint8_t, 4>{0xFF, 0xFF, 0xFF, 0xFF}), 0x74);
}

TEST(E2ECrc, CoversDataIdLowByteFirstThenBytes1To7) {
  const std::array<std::uint8_t, 8> payload = {0x00, 0x03, 0x10, 0x20, 0x30, 0x40, 0x50, 0x60};
  const std::uint16_t data_id = 0xA110;
  const std::array<std::uint8_t, 9> stream = {0x10, 0xA1, 0x03, 0x10, 0x20, 0x30, 0x40, 0x50, 0x60};
  EXPECT_EQ(e2e_crc(data_id, payload), crc8_sae_j1850(stream));
  // Byte 0 (the CRC's own place) is not covered.
  std::array<std::uint8_t, 8> other = payload;
  other[0] = 0xFF;
  EXPECT_EQ(e2e_crc(data_id, other), e2e_crc(data_id, payload));
  // A different Data ID (same payload) gives a different CRC: masquerading is detected.
  EXPECT_NE(e2e_crc(0xA120, payload), e2e_crc(data_id, payload));
  // Swapped Data ID bytes too.
  EXPECT_NE(e2e_crc(0x10A1, payload), e2e_crc(data_id, payload));
}

}  // namespace
}  // namespace tclf::protocol
