#include "fw_crc.h"

#include <array>

namespace fw {

namespace {

constexpr std::uint8_t kLd08Poly = 0x4D;

constexpr std::uint8_t crc8Step(std::uint8_t crc) {
  for (int bit = 0; bit < 8; ++bit) {
    crc = (crc & 0x80) ? static_cast<std::uint8_t>((crc << 1) ^ kLd08Poly)
                       : static_cast<std::uint8_t>(crc << 1);
  }
  return crc;
}

constexpr std::array<std::uint8_t, 256> makeCrc8Table() {
  std::array<std::uint8_t, 256> table{};
  for (int i = 0; i < 256; ++i) table[i] = crc8Step(static_cast<std::uint8_t>(i));
  return table;
}

constexpr std::array<std::uint8_t, 256> kCrc8Table = makeCrc8Table();

}  // namespace

std::uint16_t crc16CcittFalse(const std::uint8_t* data, std::size_t length) {
  std::uint16_t crc = 0xFFFF;
  for (std::size_t i = 0; i < length; ++i) {
    crc ^= static_cast<std::uint16_t>(data[i]) << 8;
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x8000) ? static_cast<std::uint16_t>((crc << 1) ^ 0x1021)
                           : static_cast<std::uint16_t>(crc << 1);
    }
  }
  return crc;
}

std::uint8_t crc8Ld08(const std::uint8_t* data, std::size_t length) {
  std::uint8_t crc = 0;
  for (std::size_t i = 0; i < length; ++i) crc = kCrc8Table[crc ^ data[i]];
  return crc;
}

std::uint8_t crc8Ld08Bitwise(const std::uint8_t* data, std::size_t length) {
  std::uint8_t crc = 0;
  for (std::size_t i = 0; i < length; ++i) {
    crc ^= data[i];
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 0x80) ? static_cast<std::uint8_t>((crc << 1) ^ kLd08Poly)
                         : static_cast<std::uint8_t>(crc << 1);
    }
  }
  return crc;
}

}  // namespace fw
