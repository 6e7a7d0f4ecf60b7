// forceinv receiver (on the car, thesis A.2.1/A.2.2): UDP commands -> ESC and servo PWM, and
// IMU telemetry -> host. All decisions (datagram checks, replay counter, failsafe, reverse
// arming, duty, telemetry packing and CRC) are in the portable core (../core, tested on the
// host); this sketch only moves bytes. Not compiled in the repository's tests: see
// docs/firmware.md for building and flashing.
#include <WiFi.h>
#include <WiFiUdp.h>
#include <Wire.h>
#include <forceinv_core.h>

#include <cmath>

#include "config.h"
#include "imu.h"

namespace {

#if FW_AUTH
const char kKey[] = FW_DATAGRAM_KEY;
const std::size_t kKeyLength = sizeof(kKey) - 1;
#else
const char* const kKey = nullptr;
const std::size_t kKeyLength = 0;
#endif

fw::ReceiverConfig makeConfig() {
  fw::ReceiverConfig config;
  config.rx_timeout_ms = FW_RX_TIMEOUT_MS;
  config.key = reinterpret_cast<const std::uint8_t*>(kKey);
  config.key_length = kKeyLength;
  config.brake_ms = FW_BRAKE_MS;
  config.pwm_period_us = 1000000UL / FW_PWM_HZ;
  return config;
}

fw::Receiver receiver(makeConfig());
WiFiUDP command_udp;
WiFiUDP telemetry_udp;
std::uint32_t last_frame_ms = 0;
std::uint32_t last_telemetry_ms = 0;
std::uint32_t telemetry_seq = 0;
float yaw = 0.0f;
bool front_ok = false;
bool rear_ok = false;
fw::PwmFrame last_frame{};

void writePwm(const fw::PwmFrame& frame) {
#if ESP_ARDUINO_VERSION_MAJOR >= 3
  ledcWrite(FW_ESC_PIN, frame.throttle_duty);
  ledcWrite(FW_SERVO_PIN, frame.steering_duty);
#else
  ledcWrite(0, frame.throttle_duty);
  ledcWrite(1, frame.steering_duty);
#endif
}

void sendTelemetry(std::uint32_t now) {
  fw::TelemetrySample sample{};
  imu::Reading front{};
  imu::Reading rear{};
  if (front_ok) imu::read(Wire, FW_IMU_FRONT_ADDRESS, front);
  if (rear_ok) imu::read(Wire, FW_IMU_REAR_ADDRESS, rear);
  const float dt = (now - last_telemetry_ms) * 1e-3f;
  for (int i = 0; i < 3; ++i) {
    sample.front_accel[i] = front.accel[i];
    sample.front_gyro[i] = front.gyro[i];
    sample.rear_accel[i] = rear.accel[i];
    sample.rear_gyro[i] = rear.gyro[i];
    sample.magnetometer[i] = NAN;  // LIS3MDL not read
  }
  // Fused yaw: the mean of the two gyros' z integrated (not the thesis' Madgwick/Mahony).
  yaw += 0.5f * (front.gyro[2] + rear.gyro[2]) * dt;
  yaw = std::remainder(yaw, 2.0f * static_cast<float>(M_PI));
  sample.steering = fw::normalisedPulse(last_frame.steering_us);
  sample.throttle = fw::normalisedPulse(last_frame.throttle_us);
  sample.dt = dt;
  sample.yaw = yaw;
  sample.seq = ++telemetry_seq;
  sample.time = now * 1e-3f;
  float values[fw::kTelemetryFloats];
  fw::telemetryValues(sample, values);
  std::uint8_t packet[fw::kTelemetryBytes];
  fw::packTelemetry(values, packet);
  telemetry_udp.beginPacket(FW_TELEMETRY_HOST, FW_TELEMETRY_PORT);
  telemetry_udp.write(packet, sizeof(packet));
  telemetry_udp.endPacket();
}

}  // namespace

void setup() {
  Serial.begin(FW_SERIAL_BAUD);
#if ESP_ARDUINO_VERSION_MAJOR >= 3
  ledcAttach(FW_ESC_PIN, FW_PWM_HZ, FW_PWM_BITS);
  ledcAttach(FW_SERVO_PIN, FW_PWM_HZ, FW_PWM_BITS);
#else
  ledcSetup(0, FW_PWM_HZ, FW_PWM_BITS);
  ledcSetup(1, FW_PWM_HZ, FW_PWM_BITS);
  ledcAttachPin(FW_ESC_PIN, 0);
  ledcAttachPin(FW_SERVO_PIN, 1);
#endif
  last_frame = receiver.frame(millis());  // starts in neutral
  writePwm(last_frame);
  WiFi.mode(WIFI_AP);
  WiFi.softAPConfig(FW_AP_IP, FW_AP_IP, FW_AP_NETMASK);
  WiFi.softAP(FW_WIFI_SSID, FW_WIFI_PASSWORD);
  command_udp.begin(FW_COMMAND_PORT);
  telemetry_udp.begin(FW_TELEMETRY_PORT + 1);
  Wire.begin(FW_I2C_SDA_PIN, FW_I2C_SCL_PIN);
  front_ok = imu::begin(Wire, FW_IMU_FRONT_ADDRESS);
  rear_ok = imu::begin(Wire, FW_IMU_REAR_ADDRESS);
  last_telemetry_ms = millis();
}

void loop() {
  const std::uint32_t now = millis();
  for (int size = command_udp.parsePacket(); size > 0; size = command_udp.parsePacket()) {
    char datagram[fw::kMaxDatagramBytes + 1];
    const int length = command_udp.read(datagram, sizeof(datagram));
    // A datagram longer than the buffer arrives truncated to kMaxDatagramBytes + 1 bytes,
    // which the verifier rejects as malformed.
    if (length > 0) receiver.onDatagram(datagram, static_cast<std::size_t>(length), now);
  }
  if (now - last_frame_ms >= 1000UL / FW_PWM_HZ) {
    last_frame_ms = now;
    last_frame = receiver.frame(now);
    writePwm(last_frame);
  }
  if (now - last_telemetry_ms >= FW_TELEMETRY_PERIOD_MS) {
    sendTelemetry(now);
    last_telemetry_ms = now;
  }
}
