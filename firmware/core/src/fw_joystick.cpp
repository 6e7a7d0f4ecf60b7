#include "fw_joystick.h"

#include "fw_command.h"

namespace fw {

namespace {

// round(numerator / denominator) half away from zero, denominator > 0.
long roundedDivide(long numerator, long denominator) {
  if (numerator >= 0) return (2 * numerator + denominator) / (2 * denominator);
  return -((-2 * numerator + denominator) / (2 * denominator));
}

}  // namespace

int mapVoltage(int count, const AxisCalibration& calibration) {
  const long lo = calibration.min_count;
  const long mid = calibration.neutral_count;
  const long hi = calibration.max_count;
  long c = count;
  if (c < lo) c = lo;
  if (c > hi) c = hi;
  const long half_span_us = kPulseMaxUs - kNeutralUs;
  long offset_us = 0;
  if (c >= mid) {
    if (hi > mid) offset_us = roundedDivide((c - mid) * half_span_us, hi - mid);
  } else {
    if (mid > lo) offset_us = roundedDivide((c - mid) * (kNeutralUs - kPulseMinUs), mid - lo);
  }
  if (offset_us <= calibration.deadband_us && offset_us >= -calibration.deadband_us) {
    offset_us = 0;
  }
  return clampPulse(kNeutralUs + offset_us);
}

bool Debouncer::update(bool raw, std::uint32_t now_ms) {
  pressed_edge_ = false;
  if (raw != candidate_) {
    candidate_ = raw;
    candidate_since_ms_ = now_ms;
  }
  if (candidate_ != stable_ &&
      static_cast<std::uint32_t>(now_ms - candidate_since_ms_) >= debounce_ms_) {
    pressed_edge_ = candidate_ && !stable_;
    stable_ = candidate_;
  }
  return stable_;
}

const char* modeName(Mode mode) { return mode == Mode::kSerial ? "serial" : "joystick"; }

bool ModeButton::update(bool pressed, std::uint32_t now_ms) {
  debouncer_.update(pressed, now_ms);
  if (!debouncer_.pressedEdge()) return false;
  mode_ = mode_ == Mode::kSerial ? Mode::kJoystick : Mode::kSerial;
  return true;
}

}  // namespace fw
