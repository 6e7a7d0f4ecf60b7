#include "fw_command.h"

namespace fw {

namespace {

constexpr long kSaturation = 1000000000L;  // far outside the pulse range, far from overflow

bool isBlank(char c) { return c == ' ' || c == '\t'; }
bool isDigit(char c) { return c >= '0' && c <= '9'; }

}  // namespace

int clampPulse(long value_us) {
  if (value_us < kPulseMinUs) return kPulseMinUs;
  if (value_us > kPulseMaxUs) return kPulseMaxUs;
  return static_cast<int>(value_us);
}

bool parseRoundedNumber(const char* text, std::size_t length, long& value) {
  std::size_t begin = 0;
  std::size_t end = length;
  while (begin < end && isBlank(text[begin])) ++begin;
  while (end > begin && isBlank(text[end - 1])) --end;
  std::size_t i = begin;
  bool negative = false;
  if (i < end && (text[i] == '+' || text[i] == '-')) {
    negative = text[i] == '-';
    ++i;
  }
  long integer = 0;
  std::size_t digits = 0;
  for (; i < end && isDigit(text[i]); ++i, ++digits) {
    integer = integer * 10 + (text[i] - '0');
    if (integer > kSaturation) integer = kSaturation;
  }
  bool round_up = false;
  if (i < end && text[i] == '.') {
    ++i;
    bool first = true;
    for (; i < end && isDigit(text[i]); ++i, ++digits) {
      if (first) round_up = text[i] >= '5';  // the first decimal decides half away from zero
      first = false;
    }
  }
  if (digits == 0 || i != end) return false;
  long magnitude = integer + (round_up ? 1 : 0);
  value = negative ? -magnitude : magnitude;
  return true;
}

bool parseCommandLine(const char* text, std::size_t length, Command& command) {
  if (length > 0 && text[length - 1] == '\r') --length;
  std::size_t comma = length;
  for (std::size_t i = 0; i < length; ++i) {
    if (text[i] == ',') {
      if (comma != length) return false;  // more than two fields
      comma = i;
    }
  }
  if (comma == length) return false;
  long throttle = 0;
  long steering = 0;
  if (!parseRoundedNumber(text, comma, throttle)) return false;
  if (!parseRoundedNumber(text + comma + 1, length - comma - 1, steering)) return false;
  command.throttle_us = clampPulse(throttle);
  command.steering_us = clampPulse(steering);
  return true;
}

LineAssembler::Result LineAssembler::push(char byte) {
  if (byte == '\n') {
    const bool overflowed = overflow_;
    ready_length_ = length_;
    buffer_[length_] = '\0';
    length_ = 0;
    overflow_ = false;
    if (overflowed) {
      ready_length_ = 0;
      return Result::kOverflow;
    }
    return Result::kLine;
  }
  if (length_ < kMaxLineBytes) {
    buffer_[length_++] = byte;
  } else {
    overflow_ = true;
  }
  return Result::kNone;
}

}  // namespace fw
