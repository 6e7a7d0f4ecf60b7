// Checksums of the telemetry packet and of the LD08 LiDAR packet.
#pragma once

#include <cstddef>
#include <cstdint>

namespace fw {

// CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, xorout 0 ("123456789" -> 0x29B1).
std::uint16_t crc16CcittFalse(const std::uint8_t* data, std::size_t length);

// LD08 CRC-8: poly 0x4D, init 0, MSB first, no reflection, no xorout (table driven).
std::uint8_t crc8Ld08(const std::uint8_t* data, std::size_t length);

// The same CRC-8 computed bit by bit (the reference the table is tested against).
std::uint8_t crc8Ld08Bitwise(const std::uint8_t* data, std::size_t length);

}  // namespace fw
