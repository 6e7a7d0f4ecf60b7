// Transmitter -> receiver UDP datagrams (contract item 2): plain "<thr>,<str>" or
// authenticated "<seq>,<thr>,<str>,<tag>", tag = first 16 lowercase hex digits of
// HMAC-SHA256(key, "<seq>,<thr>,<str>"); seq > the last accepted one (replay counter).
#pragma once

#include <cstddef>
#include <cstdint>

#include "fw_command.h"
#include "fw_sha256.h"

namespace fw {

constexpr std::size_t kTagHexDigits = 16;
// Longest datagram either form produces (20-digit seq), with room to spare; longer is malformed.
constexpr std::size_t kMaxDatagramBytes = 96;

// Format the plain form into out (not NUL-terminated beyond the returned length, which is 0
// when capacity is too small).
std::size_t formatPlainDatagram(const Command& command, char* out, std::size_t capacity);

// Format the authenticated form.
std::size_t formatSignedDatagram(std::uint64_t seq, const Command& command,
                                 const std::uint8_t* key, std::size_t key_length, char* out,
                                 std::size_t capacity);

// The tag of a signed message (its first 16 lowercase hex digits of the HMAC).
void datagramTag(const std::uint8_t* key, std::size_t key_length, const char* message,
                 std::size_t message_length, char tag[kTagHexDigits]);

enum class RxReject { kNone, kTag, kReplay, kPlain, kMalformed };

// "tag", "replay", "plain", "malformed" (the twin log's reasons), "" for kNone.
const char* rejectName(RxReject reason);

struct RxResult {
  RxReject reject = RxReject::kMalformed;
  std::uint64_t seq = 0;  // 0 for the plain form
  Command command = kNeutralCommand;
  bool accepted() const { return reject == RxReject::kNone; }
};

// The receiver's check of one datagram. With a key (auth on) only a valid tag with a sequence
// number above the last accepted one passes, and the plain form is rejected; without a key
// (auth off) only the plain form passes. Pulse values are integers, clamped to [1000, 2000].
class DatagramVerifier {
 public:
  // key_length 0 turns authentication off. A key longer than one SHA-256 block is stored as
  // its hash, which RFC 2104 makes equivalent.
  DatagramVerifier(const std::uint8_t* key, std::size_t key_length);
  RxResult verify(const char* data, std::size_t length);
  bool authenticated() const { return key_length_ > 0; }
  std::uint64_t lastSeq() const { return last_seq_; }

 private:
  std::uint8_t key_[kSha256BlockBytes] = {};
  std::size_t key_length_ = 0;
  std::uint64_t last_seq_ = 0;
};

}  // namespace fw
