// Failsafe watchdogs, the ESC reverse-arming state machine and the LEDC duty (contract 3, 4).
#pragma once

#include <cstdint>

namespace fw {

// "Nothing valid arrived for timeout_ms": starts expired (both nodes start in neutral), is
// alive from feed() until timeout_ms have passed. Times are milliseconds from any counter
// that wraps at 2^32 (Arduino millis()); differences are taken modulo 2^32. Once expired it
// stays expired until the next feed(), so a wrap of the counter never revives it.
class Watchdog {
 public:
  explicit Watchdog(std::uint32_t timeout_ms) : timeout_ms_(timeout_ms) {}
  void feed(std::uint32_t now_ms) {
    last_ms_ = now_ms;
    alive_ = true;
  }
  bool expired(std::uint32_t now_ms) {
    if (alive_ && static_cast<std::uint32_t>(now_ms - last_ms_) >= timeout_ms_) alive_ = false;
    return !alive_;
  }
  std::uint32_t timeoutMs() const { return timeout_ms_; }
  // Fed and not yet seen expired: deadlineMs() is when it will expire.
  bool alive() const { return alive_; }
  std::uint32_t deadlineMs() const { return last_ms_ + timeout_ms_; }

 private:
  std::uint32_t timeout_ms_;
  std::uint32_t last_ms_ = 0;
  bool alive_ = false;
};

// Reverse arming of a hobby ESC (the "double tap"), evaluated once per PWM frame:
//   FORWARD --(cmd < band_low)--> BRAKE: output the command (the ESC brakes), start a timer
//   BRAKE --(brake_ms elapsed, cmd still < band_low)--> NEUTRAL_GAP: output neutral, one frame
//   NEUTRAL_GAP --(next frame, cmd still < band_low)--> REVERSE: output the command
//   any state --(cmd >= band_low)--> FORWARD: output the command at once.
class ReverseArming {
 public:
  enum class State { kForward, kBrake, kNeutralGap, kReverse };

  explicit ReverseArming(std::uint32_t brake_ms = 300, int band_low_us = 1480,
                         int neutral_us = 1500)
      : brake_ms_(brake_ms), band_low_us_(band_low_us), neutral_us_(neutral_us) {}

  // The throttle pulse to output this frame for the commanded throttle_us.
  int update(int throttle_us, std::uint32_t now_ms);
  State state() const { return state_; }

 private:
  std::uint32_t brake_ms_;
  int band_low_us_;
  int neutral_us_;
  State state_ = State::kForward;
  std::uint32_t brake_start_ms_ = 0;
};

const char* stateName(ReverseArming::State state);

// LEDC duty for a pulse of pulse_us in a period_us frame at `bits` resolution:
// floor(pulse_us / period_us * (2^bits - 1)) (thesis A.2.2), exact integer arithmetic.
std::uint32_t pulseToDuty(int pulse_us, std::uint32_t period_us = 20000, unsigned bits = 16);

}  // namespace fw
