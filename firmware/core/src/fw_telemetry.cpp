#include "fw_telemetry.h"

#include <cstring>

#include "fw_command.h"
#include "fw_crc.h"

namespace fw {

void telemetryValues(const TelemetrySample& sample, float values[kTelemetryFloats]) {
  for (int i = 0; i < 3; ++i) {
    values[i] = sample.front_accel[i];
    values[3 + i] = sample.front_gyro[i];
    values[6 + i] = sample.rear_accel[i];
    values[9 + i] = sample.rear_gyro[i];
    values[15 + i] = sample.magnetometer[i];
  }
  values[12] = sample.steering;
  values[13] = sample.throttle;
  values[14] = sample.dt;
  values[18] = sample.yaw;
  values[19] = static_cast<float>(sample.seq % kTelemetrySeqModulus);
  values[20] = sample.time;
}

void packTelemetry(const float values[kTelemetryFloats], std::uint8_t out[kTelemetryBytes]) {
  static_assert(sizeof(float) == 4, "float32 expected");
  for (std::size_t i = 0; i < kTelemetryFloats; ++i) {
    std::uint32_t bits;
    std::memcpy(&bits, &values[i], 4);
    for (int b = 0; b < 4; ++b) out[4 * i + b] = static_cast<std::uint8_t>(bits >> (8 * b));
  }
  const std::uint16_t crc = crc16CcittFalse(out, kTelemetryFloats * 4);
  // high byte first, the CRC's own bit order: every burst of up to 16 bits is detected
  out[kTelemetryFloats * 4] = static_cast<std::uint8_t>(crc >> 8);
  out[kTelemetryFloats * 4 + 1] = static_cast<std::uint8_t>(crc & 0xFF);
}

bool unpackTelemetry(const std::uint8_t* data, std::size_t length,
                     float values[kTelemetryFloats]) {
  if (data == nullptr || length != kTelemetryBytes) return false;
  const std::uint16_t crc = static_cast<std::uint16_t>((data[kTelemetryFloats * 4] << 8) |
                                                       data[kTelemetryFloats * 4 + 1]);
  if (crc != crc16CcittFalse(data, kTelemetryFloats * 4)) return false;
  for (std::size_t i = 0; i < kTelemetryFloats; ++i) {
    std::uint32_t bits = 0;
    for (int b = 0; b < 4; ++b) bits |= static_cast<std::uint32_t>(data[4 * i + b]) << (8 * b);
    std::memcpy(&values[i], &bits, 4);
  }
  return true;
}

float normalisedPulse(int pulse_us) {
  return static_cast<float>(clampPulse(pulse_us) - kNeutralUs) /
         static_cast<float>(kPulseMaxUs - kNeutralUs);
}

}  // namespace fw
