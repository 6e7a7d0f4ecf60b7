// Host -> transmitter serial line: "<throttle_us>,<steering_us>\n" (contract item 1).
#pragma once

#include <cstddef>
#include <cstdint>

namespace fw {

constexpr int kPulseMinUs = 1000;
constexpr int kPulseMaxUs = 2000;
constexpr int kNeutralUs = 1500;
// A line longer than this many bytes before its LF (a CR included) is discarded.
constexpr std::size_t kMaxLineBytes = 64;

struct Command {
  int throttle_us;
  int steering_us;
};

constexpr Command kNeutralCommand{kNeutralUs, kNeutralUs};

inline bool operator==(const Command& a, const Command& b) {
  return a.throttle_us == b.throttle_us && a.steering_us == b.steering_us;
}
inline bool operator!=(const Command& a, const Command& b) { return !(a == b); }

// Clamp a pulse width to [kPulseMinUs, kPulseMaxUs].
int clampPulse(long value_us);

// Parse one decimal number: optional spaces/tabs, optional sign, digits with an optional
// fractional part ("1500", "+1500.5", "-.5", "1500."), optional spaces/tabs, nothing else.
// The value is rounded half away from zero exactly on its decimal digits (saturating far
// outside the pulse range). Returns false for anything else (empty, exponent, inf, nan...).
bool parseRoundedNumber(const char* text, std::size_t length, long& value);

// Parse a command line without its LF (one trailing CR is tolerated): two numbers separated
// by one comma, each rounded and clamped. Returns false when the line is not two numbers.
bool parseCommandLine(const char* text, std::size_t length, Command& command);

// Splits a byte stream into lines at LF, discarding lines longer than kMaxLineBytes.
class LineAssembler {
 public:
  enum class Result { kNone, kLine, kOverflow };

  // Feed one byte. kLine: line()/length() hold the line (without LF) until the next push.
  // kOverflow: an over-long line just ended and was discarded.
  Result push(char byte);
  const char* line() const { return buffer_; }
  std::size_t length() const { return ready_length_; }

 private:
  char buffer_[kMaxLineBytes + 1] = {};
  std::size_t length_ = 0;
  std::size_t ready_length_ = 0;
  bool overflow_ = false;
};

}  // namespace fw
