// Transmitter configuration: defaults from thesis A.2.2 and the failsafe of docs/firmware.md.
// Override any value by defining it in secrets.h (which is never committed).
#pragma once

#if __has_include("secrets.h")
#include "secrets.h"
#else
#error "copy secrets.h.example to secrets.h and set the Wi-Fi password and the datagram key"
#endif

#ifndef FW_WIFI_SSID
#define FW_WIFI_SSID "ESP32_AP"  // the receiver's access point
#endif
#ifndef FW_WIFI_PASSWORD
#error "secrets.h must define FW_WIFI_PASSWORD"
#endif
// 1: authenticated datagrams (FW_DATAGRAM_KEY in secrets.h); 0: the thesis' plain form.
#ifndef FW_AUTH
#define FW_AUTH 1
#endif
#if FW_AUTH && !defined(FW_DATAGRAM_KEY)
#error "secrets.h must define FW_DATAGRAM_KEY (or define FW_AUTH 0 for plain datagrams)"
#endif
#ifndef FW_RECEIVER_IP
#define FW_RECEIVER_IP IPAddress(192, 168, 4, 1)
#endif
#ifndef FW_RECEIVER_PORT
#define FW_RECEIVER_PORT 12345
#endif
#ifndef FW_LOCAL_PORT
#define FW_LOCAL_PORT 12346  // the transmitter's own UDP port
#endif
#ifndef FW_SEND_PERIOD_MS
#define FW_SEND_PERIOD_MS 10  // ~100 Hz
#endif
#ifndef FW_HOST_TIMEOUT_MS
#define FW_HOST_TIMEOUT_MS 200  // neutral once the host was silent this long
#endif
#ifndef FW_WIFI_RETRY_MS
#define FW_WIFI_RETRY_MS 2000  // pumpWiFiReconnect() period
#endif
#ifndef FW_SERIAL_BAUD
#define FW_SERIAL_BAUD 115200
#endif
#ifndef FW_BUTTON_PIN
#define FW_BUTTON_PIN 33  // mode button to ground, internal pull-up
#endif
#ifndef FW_DEBOUNCE_MS
#define FW_DEBOUNCE_MS 30
#endif
// Joystick potentiometers (12-bit ADC, 11 dB attenuation). The thesis names GPIO 34 and 35
// without saying which axis is which: throttle on 34, steering on 35 here.
#ifndef FW_THROTTLE_ADC_PIN
#define FW_THROTTLE_ADC_PIN 34
#endif
#ifndef FW_STEERING_ADC_PIN
#define FW_STEERING_ADC_PIN 35
#endif
