// forceinv transmitter (hand-held ESP32, thesis A.2.2): host serial or joystick -> UDP.
// All decisions (parsing, clamping, failsafe, mode button, mapVoltage, signing) are in the
// portable core (../core, tested on the host); this sketch only moves bytes. Not compiled in
// the repository's tests: see docs/firmware.md for building and flashing.
#include <WiFi.h>
#include <WiFiUdp.h>
#include <forceinv_core.h>

#include "config.h"

namespace {

#if FW_AUTH
const char kKey[] = FW_DATAGRAM_KEY;
const std::size_t kKeyLength = sizeof(kKey) - 1;
#else
const char* const kKey = nullptr;
const std::size_t kKeyLength = 0;
#endif

fw::TransmitterConfig makeConfig() {
  fw::TransmitterConfig config;
  config.host_timeout_ms = FW_HOST_TIMEOUT_MS;
  config.key = reinterpret_cast<const std::uint8_t*>(kKey);
  config.key_length = kKeyLength;
  config.debounce_ms = FW_DEBOUNCE_MS;
  return config;
}

fw::Transmitter transmitter(makeConfig());
WiFiUDP udp;
bool udp_ready = false;
std::uint32_t last_attempt_ms = 0;
std::uint32_t last_send_ms = 0;

// Thesis A.2.2: retry the association every FW_WIFI_RETRY_MS after any disconnection and
// re-initialise the UDP socket on the next successful lease (polled from loop()).
void pumpWiFiReconnect(std::uint32_t now) {
  if (WiFi.status() == WL_CONNECTED) {
    if (!udp_ready) udp_ready = udp.begin(FW_LOCAL_PORT) == 1;
    return;
  }
  if (udp_ready) {
    udp.stop();
    udp_ready = false;
  }
  if (now - last_attempt_ms >= FW_WIFI_RETRY_MS) {
    last_attempt_ms = now;
    WiFi.disconnect();
    WiFi.begin(FW_WIFI_SSID, FW_WIFI_PASSWORD);
  }
}

}  // namespace

void setup() {
  Serial.begin(FW_SERIAL_BAUD);
  pinMode(FW_BUTTON_PIN, INPUT_PULLUP);
  analogReadResolution(12);
  analogSetAttenuation(ADC_11db);
  WiFi.mode(WIFI_STA);
  WiFi.begin(FW_WIFI_SSID, FW_WIFI_PASSWORD);
  last_attempt_ms = millis();
}

void loop() {
  const std::uint32_t now = millis();
  pumpWiFiReconnect(now);
  transmitter.onButton(digitalRead(FW_BUTTON_PIN) == LOW, now);
  while (Serial.available() > 0) transmitter.onSerialByte(static_cast<char>(Serial.read()), now);
  if (transmitter.mode() == fw::Mode::kJoystick) {
    transmitter.onJoystick(analogRead(FW_THROTTLE_ADC_PIN), analogRead(FW_STEERING_ADC_PIN));
  }
  // The failsafe's neutral leaves at once when the host watchdog fires, not at the next tick.
  const bool failsafe_entered = transmitter.takeFailsafeEntered(now);
  if (failsafe_entered || now - last_send_ms >= FW_SEND_PERIOD_MS) {
    last_send_ms = now;
    char datagram[fw::kMaxDatagramBytes];
    const std::size_t length = transmitter.nextDatagram(now, datagram, sizeof(datagram));
    if (udp_ready && length > 0) {
      udp.beginPacket(FW_RECEIVER_IP, FW_RECEIVER_PORT);
      udp.write(reinterpret_cast<const std::uint8_t*>(datagram), length);
      udp.endPacket();
    }
  }
}
