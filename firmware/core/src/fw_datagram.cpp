#include "fw_datagram.h"

#include <cstring>

namespace fw {

namespace {

constexpr char kHex[] = "0123456789abcdef";

// Writes the decimal digits of value; returns the count (0 if it does not fit).
std::size_t writeUnsigned(std::uint64_t value, char* out, std::size_t capacity) {
  char digits[20];
  std::size_t count = 0;
  do {
    digits[count++] = static_cast<char>('0' + value % 10);
    value /= 10;
  } while (value != 0);
  if (count > capacity) return 0;
  for (std::size_t i = 0; i < count; ++i) out[i] = digits[count - 1 - i];
  return count;
}

std::size_t writeInt(int value, char* out, std::size_t capacity) {
  if (value < 0) {
    if (capacity < 2) return 0;
    out[0] = '-';
    const std::size_t n = writeUnsigned(static_cast<std::uint64_t>(-static_cast<long>(value)),
                                        out + 1, capacity - 1);
    return n == 0 ? 0 : n + 1;
  }
  return writeUnsigned(static_cast<std::uint64_t>(value), out, capacity);
}

std::size_t formatPair(const Command& command, char* out, std::size_t capacity) {
  const std::size_t a = writeInt(command.throttle_us, out, capacity);
  if (a == 0 || a + 1 >= capacity) return 0;
  out[a] = ',';
  const std::size_t b = writeInt(command.steering_us, out + a + 1, capacity - a - 1);
  return b == 0 ? 0 : a + 1 + b;
}

bool parseSeq(const char* text, std::size_t length, std::uint64_t& value) {
  if (length == 0 || length > 20) return false;
  std::uint64_t v = 0;
  for (std::size_t i = 0; i < length; ++i) {
    if (text[i] < '0' || text[i] > '9') return false;
    const std::uint64_t digit = static_cast<std::uint64_t>(text[i] - '0');
    if (v > (UINT64_MAX - digit) / 10) return false;
    v = v * 10 + digit;
  }
  value = v;
  return true;
}

// An integer pulse: optional '-', 1..9 digits, clamped.
bool parsePulse(const char* text, std::size_t length, int& value) {
  std::size_t i = 0;
  bool negative = false;
  if (length > 0 && text[0] == '-') {
    negative = true;
    i = 1;
  }
  if (length - i == 0 || length - i > 9) return false;
  long v = 0;
  for (; i < length; ++i) {
    if (text[i] < '0' || text[i] > '9') return false;
    v = v * 10 + (text[i] - '0');
  }
  value = clampPulse(negative ? -v : v);
  return true;
}

bool isTagDigit(char c) { return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'); }

}  // namespace

void datagramTag(const std::uint8_t* key, std::size_t key_length, const char* message,
                 std::size_t message_length, char tag[kTagHexDigits]) {
  std::uint8_t mac[kSha256Bytes];
  hmacSha256(key, key_length, reinterpret_cast<const std::uint8_t*>(message), message_length,
             mac);
  for (std::size_t i = 0; i < kTagHexDigits / 2; ++i) {
    tag[2 * i] = kHex[mac[i] >> 4];
    tag[2 * i + 1] = kHex[mac[i] & 0x0F];
  }
}

std::size_t formatPlainDatagram(const Command& command, char* out, std::size_t capacity) {
  return formatPair(command, out, capacity);
}

std::size_t formatSignedDatagram(std::uint64_t seq, const Command& command,
                                 const std::uint8_t* key, std::size_t key_length, char* out,
                                 std::size_t capacity) {
  std::size_t n = writeUnsigned(seq, out, capacity);
  if (n == 0 || n + 1 >= capacity) return 0;
  out[n++] = ',';
  const std::size_t pair = formatPair(command, out + n, capacity - n);
  if (pair == 0) return 0;
  n += pair;
  if (n + 1 + kTagHexDigits > capacity) return 0;
  const std::size_t message_length = n;
  out[n++] = ',';
  datagramTag(key, key_length, out, message_length, out + n);
  return n + kTagHexDigits;
}

const char* rejectName(RxReject reason) {
  switch (reason) {
    case RxReject::kNone:
      return "";
    case RxReject::kTag:
      return "tag";
    case RxReject::kReplay:
      return "replay";
    case RxReject::kPlain:
      return "plain";
    case RxReject::kMalformed:
      return "malformed";
  }
  return "malformed";
}

DatagramVerifier::DatagramVerifier(const std::uint8_t* key, std::size_t key_length) {
  if (key == nullptr || key_length == 0) return;
  if (key_length > kSha256BlockBytes) {
    sha256(key, key_length, key_);
    key_length_ = kSha256Bytes;
  } else {
    std::memcpy(key_, key, key_length);
    key_length_ = key_length;
  }
}

RxResult DatagramVerifier::verify(const char* data, std::size_t length) {
  RxResult result;
  if (data == nullptr || length == 0 || length > kMaxDatagramBytes) return result;
  std::size_t commas[4];
  std::size_t count = 0;
  for (std::size_t i = 0; i < length; ++i) {
    if (data[i] == ',') {
      if (count == 3) return result;  // more than four fields
      commas[count++] = i;
    }
  }
  if (count == 1) {
    Command command{};
    if (!parsePulse(data, commas[0], command.throttle_us) ||
        !parsePulse(data + commas[0] + 1, length - commas[0] - 1, command.steering_us)) {
      return result;
    }
    if (authenticated()) {
      result.reject = RxReject::kPlain;
      return result;
    }
    result.reject = RxReject::kNone;
    result.command = command;
    return result;
  }
  if (count != 3 || !authenticated()) return result;  // malformed (signed form without a key)
  std::uint64_t seq = 0;
  Command command{};
  if (!parseSeq(data, commas[0], seq) ||
      !parsePulse(data + commas[0] + 1, commas[1] - commas[0] - 1, command.throttle_us) ||
      !parsePulse(data + commas[1] + 1, commas[2] - commas[1] - 1, command.steering_us)) {
    return result;
  }
  const char* tag = data + commas[2] + 1;
  if (length - commas[2] - 1 != kTagHexDigits) return result;
  for (std::size_t i = 0; i < kTagHexDigits; ++i) {
    if (!isTagDigit(tag[i])) return result;
  }
  char expected[kTagHexDigits];
  datagramTag(key_, key_length_, data, commas[2], expected);
  if (!constantTimeEqual(reinterpret_cast<const std::uint8_t*>(expected),
                         reinterpret_cast<const std::uint8_t*>(tag), kTagHexDigits)) {
    result.reject = RxReject::kTag;
    return result;
  }
  result.seq = seq;
  if (seq <= last_seq_) {
    result.reject = RxReject::kReplay;
    return result;
  }
  last_seq_ = seq;
  result.reject = RxReject::kNone;
  result.command = command;
  return result;
}

}  // namespace fw
