// Receiver configuration: defaults from thesis A.2.1/A.2.2 and the failsafe of
// docs/firmware.md. Override any value by defining it in secrets.h (never committed).
#pragma once

#if __has_include("secrets.h")
#include "secrets.h"
#else
#error "copy secrets.h.example to secrets.h and set the Wi-Fi password and the datagram key"
#endif

#ifndef FW_WIFI_SSID
#define FW_WIFI_SSID "ESP32_AP"
#endif
#ifndef FW_WIFI_PASSWORD
#error "secrets.h must define FW_WIFI_PASSWORD"
#endif
#ifndef FW_AUTH
#define FW_AUTH 1
#endif
#if FW_AUTH && !defined(FW_DATAGRAM_KEY)
#error "secrets.h must define FW_DATAGRAM_KEY (or define FW_AUTH 0 for plain datagrams)"
#endif
#ifndef FW_AP_IP
#define FW_AP_IP IPAddress(192, 168, 4, 1)
#endif
#ifndef FW_AP_NETMASK
#define FW_AP_NETMASK IPAddress(255, 255, 255, 0)
#endif
#ifndef FW_COMMAND_PORT
#define FW_COMMAND_PORT 12345
#endif
#ifndef FW_RX_TIMEOUT_MS
#define FW_RX_TIMEOUT_MS 100  // neutral once no valid datagram arrived this long
#endif
#ifndef FW_BRAKE_MS
#define FW_BRAKE_MS 300  // ESC reverse arming: brake pulse before reverse
#endif
#ifndef FW_PWM_HZ
#define FW_PWM_HZ 50
#endif
#ifndef FW_PWM_BITS
#define FW_PWM_BITS 16
#endif
#ifndef FW_ESC_PIN
#define FW_ESC_PIN 32  // LEDC channel 0
#endif
#ifndef FW_SERVO_PIN
#define FW_SERVO_PIN 33  // LEDC channel 1
#endif
// Telemetry to the host: by default broadcast on the access point's subnet, so any host that
// joined the AP receives it on port 5005.
#ifndef FW_TELEMETRY_HOST
#define FW_TELEMETRY_HOST IPAddress(192, 168, 4, 255)
#endif
#ifndef FW_TELEMETRY_PORT
#define FW_TELEMETRY_PORT 5005
#endif
#ifndef FW_TELEMETRY_PERIOD_MS
#define FW_TELEMETRY_PERIOD_MS 10  // ~100 Hz
#endif
// The two IMUs (NEEDS THE CAR'S WIRING: check pins and addresses on the car).
#ifndef FW_I2C_SDA_PIN
#define FW_I2C_SDA_PIN 21
#endif
#ifndef FW_I2C_SCL_PIN
#define FW_I2C_SCL_PIN 22
#endif
#ifndef FW_IMU_FRONT_ADDRESS
#define FW_IMU_FRONT_ADDRESS 0x6A
#endif
#ifndef FW_IMU_REAR_ADDRESS
#define FW_IMU_REAR_ADDRESS 0x6B
#endif
#ifndef FW_SERIAL_BAUD
#define FW_SERIAL_BAUD 115200
#endif
