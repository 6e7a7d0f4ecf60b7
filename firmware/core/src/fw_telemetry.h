// Telemetry packet, car -> host (contract item 5): 21 float32 little endian followed by the
// CRC-16/CCITT-FALSE of those 84 bytes, high byte first (big endian): 86 bytes.
#pragma once

#include <cstddef>
#include <cstdint>

namespace fw {

constexpr std::size_t kTelemetryFloats = 21;
constexpr std::size_t kTelemetryBytes = kTelemetryFloats * 4 + 2;
// The sequence number travels as a float32, exact below 2^24; it wraps there.
constexpr std::uint32_t kTelemetrySeqModulus = 1u << 24;

struct TelemetrySample {
  float front_accel[3];  // m/s^2
  float front_gyro[3];   // rad/s
  float rear_accel[3];   // m/s^2
  float rear_gyro[3];    // rad/s
  float steering;        // normalised [-1, 1]
  float throttle;        // normalised [-1, 1]
  float dt;              // s, integration step
  float magnetometer[3]; // uT, NaN when not fitted
  float yaw;             // rad, fused yaw
  std::uint32_t seq;     // sent as float(seq mod 2^24)
  float time;            // s, firmware time
};

// The 21 values in packet order (indices 0..20 of the contract).
void telemetryValues(const TelemetrySample& sample, float values[kTelemetryFloats]);

// Pack 21 floats (little endian on any host) and their CRC (high byte first) into out (86 bytes).
void packTelemetry(const float values[kTelemetryFloats], std::uint8_t out[kTelemetryBytes]);

// Unpack a packet; false for a wrong length or CRC.
bool unpackTelemetry(const std::uint8_t* data, std::size_t length,
                     float values[kTelemetryFloats]);

// Normalised [-1, 1] value of a pulse in [1000, 2000] (1500 -> 0).
float normalisedPulse(int pulse_us);

}  // namespace fw
