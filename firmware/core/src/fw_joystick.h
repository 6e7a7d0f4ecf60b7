// Transmitter joystick mode: ADC count -> pulse (mapVoltage, thesis A.2.2) and the debounced
// mode button that switches between serial and joystick modes.
#pragma once

#include <cstdint>

namespace fw {

// Calibration of one joystick axis. The thesis gives the 12-bit range (0..4095), the neutral
// count 1850 and the +-20 us deadband; it does not give the ends of the map, so the defaults
// map the full ADC range onto the full pulse range: 0 -> 1000 us, 4095 -> 2000 us.
struct AxisCalibration {
  int min_count = 0;
  int neutral_count = 1850;
  int max_count = 4095;
  int deadband_us = 20;
};

// Piecewise-linear ADC count -> pulse width: [min, neutral] -> [1000, 1500] and
// [neutral, max] -> [1500, 2000], rounded half away from zero; a result within deadband_us of
// 1500 (inclusive) is snapped to 1500; counts outside [min, max] and the result are clamped.
int mapVoltage(int count, const AxisCalibration& calibration = AxisCalibration{});

// A level that must hold for debounce_ms before it is believed.
class Debouncer {
 public:
  explicit Debouncer(std::uint32_t debounce_ms = 30, bool initial = false)
      : debounce_ms_(debounce_ms), stable_(initial), candidate_(initial) {}
  // Feed the raw level; returns the debounced level.
  bool update(bool raw, std::uint32_t now_ms);
  bool stable() const { return stable_; }
  // True when the last update() turned the debounced level from false to true.
  bool pressedEdge() const { return pressed_edge_; }

 private:
  std::uint32_t debounce_ms_;
  bool stable_;
  bool candidate_;
  bool pressed_edge_ = false;
  std::uint32_t candidate_since_ms_ = 0;
};

enum class Mode { kSerial, kJoystick };

const char* modeName(Mode mode);

// Each debounced press toggles the mode; serial mode is the default (thesis A.2.2).
class ModeButton {
 public:
  explicit ModeButton(std::uint32_t debounce_ms = 30) : debouncer_(debounce_ms, false) {}
  // pressed: the raw button level (true = pressed). Returns true when the mode changed.
  bool update(bool pressed, std::uint32_t now_ms);
  Mode mode() const { return mode_; }

 private:
  Debouncer debouncer_;
  Mode mode_ = Mode::kSerial;
};

}  // namespace fw
