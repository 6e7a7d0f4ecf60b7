// Minimal LSM6DSOX reader for the receiver's two IMUs (thesis A.1.1: front and rear
// LSM6DSOX+LIS3MDL breakouts). NEEDS THE CAR'S WIRING: the I2C pins and addresses in config.h
// and the axis mapping below (sensor axes -> the car's ISO 8855 x forward, y left, z up) are
// assumptions to check on the car; the LIS3MDL magnetometer is not read (telemetry sends NaN).
#pragma once

#include <Arduino.h>
#include <Wire.h>

namespace imu {

constexpr std::uint8_t kWhoAmI = 0x0F;  // reads 0x6C
constexpr std::uint8_t kCtrl1Xl = 0x10;
constexpr std::uint8_t kCtrl2G = 0x11;
constexpr std::uint8_t kCtrl3C = 0x12;
constexpr std::uint8_t kOutxLG = 0x22;  // gyro x,y,z then accel x,y,z, 16-bit little endian
constexpr float kAccelPerLsb = 0.488e-3f * 9.80665f;         // +-16 g: 0.488 mg/LSB
constexpr float kGyroPerLsb = 70e-3f * 3.14159265f / 180.0f;  // +-2000 dps: 70 mdps/LSB

// The sensor axes in the car's frame: +1/-1 per axis, and which sensor axis feeds car x, y, z.
constexpr int kAxis[3] = {0, 1, 2};
constexpr float kSign[3] = {1.0f, 1.0f, 1.0f};

struct Reading {
  float accel[3];  // m/s^2, car frame
  float gyro[3];   // rad/s, car frame
};

inline bool writeRegister(TwoWire& wire, std::uint8_t address, std::uint8_t reg,
                          std::uint8_t value) {
  wire.beginTransmission(address);
  wire.write(reg);
  wire.write(value);
  return wire.endTransmission() == 0;
}

// 104 Hz accelerometer at +-16 g and gyroscope at +-2000 dps (thesis A.2.1), block data update.
inline bool begin(TwoWire& wire, std::uint8_t address) {
  wire.beginTransmission(address);
  wire.write(kWhoAmI);
  if (wire.endTransmission(false) != 0 || wire.requestFrom(address, std::uint8_t{1}) != 1 ||
      wire.read() != 0x6C) {
    return false;
  }
  return writeRegister(wire, address, kCtrl3C, 0x44) &&
         writeRegister(wire, address, kCtrl1Xl, 0x44) &&
         writeRegister(wire, address, kCtrl2G, 0x4C);
}

inline bool read(TwoWire& wire, std::uint8_t address, Reading& reading) {
  wire.beginTransmission(address);
  wire.write(kOutxLG);
  if (wire.endTransmission(false) != 0 || wire.requestFrom(address, std::uint8_t{12}) != 12) {
    return false;
  }
  std::int16_t raw[6];
  for (std::int16_t& value : raw) {
    const std::uint8_t low = wire.read();
    const std::uint8_t high = wire.read();
    value = static_cast<std::int16_t>(low | (high << 8));
  }
  for (int i = 0; i < 3; ++i) {
    reading.gyro[i] = kSign[i] * raw[kAxis[i]] * kGyroPerLsb;
    reading.accel[i] = kSign[i] * raw[3 + kAxis[i]] * kAccelPerLsb;
  }
  return true;
}

}  // namespace imu
