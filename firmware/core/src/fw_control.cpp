#include "fw_control.h"

namespace fw {

int ReverseArming::update(int throttle_us, std::uint32_t now_ms) {
  if (throttle_us >= band_low_us_) {
    state_ = State::kForward;
    return throttle_us;
  }
  switch (state_) {
    case State::kForward:
      state_ = State::kBrake;
      brake_start_ms_ = now_ms;
      return throttle_us;
    case State::kBrake:
      if (static_cast<std::uint32_t>(now_ms - brake_start_ms_) >= brake_ms_) {
        state_ = State::kNeutralGap;
        return neutral_us_;
      }
      return throttle_us;
    case State::kNeutralGap:
      state_ = State::kReverse;
      return throttle_us;
    case State::kReverse:
      return throttle_us;
  }
  return neutral_us_;
}

const char* stateName(ReverseArming::State state) {
  switch (state) {
    case ReverseArming::State::kForward:
      return "forward";
    case ReverseArming::State::kBrake:
      return "brake";
    case ReverseArming::State::kNeutralGap:
      return "neutral_gap";
    case ReverseArming::State::kReverse:
      return "reverse";
  }
  return "?";
}

std::uint32_t pulseToDuty(int pulse_us, std::uint32_t period_us, unsigned bits) {
  if (pulse_us <= 0 || period_us == 0) return 0;
  const std::uint64_t full = (std::uint64_t{1} << bits) - 1;
  std::uint64_t duty = static_cast<std::uint64_t>(pulse_us) * full / period_us;
  if (duty > full) duty = full;
  return static_cast<std::uint32_t>(duty);
}

}  // namespace fw
