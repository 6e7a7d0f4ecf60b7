// SHA-256 (FIPS 180-4) and HMAC-SHA256 (RFC 2104), for the authenticated datagrams.
#pragma once

#include <cstddef>
#include <cstdint>

namespace fw {

constexpr std::size_t kSha256Bytes = 32;
constexpr std::size_t kSha256BlockBytes = 64;

class Sha256 {
 public:
  Sha256();
  void update(const std::uint8_t* data, std::size_t length);
  // Writes the 32-byte digest; the object must be reset() before it is used again.
  void finish(std::uint8_t digest[kSha256Bytes]);
  void reset();

 private:
  void compress(const std::uint8_t block[kSha256BlockBytes]);

  std::uint32_t state_[8];
  std::uint8_t block_[kSha256BlockBytes];
  std::size_t block_length_;
  std::uint64_t total_bytes_;
};

void sha256(const std::uint8_t* data, std::size_t length, std::uint8_t digest[kSha256Bytes]);

void hmacSha256(const std::uint8_t* key, std::size_t key_length, const std::uint8_t* message,
                std::size_t message_length, std::uint8_t mac[kSha256Bytes]);

// Compares two byte strings in time independent of where they differ.
bool constantTimeEqual(const std::uint8_t* a, const std::uint8_t* b, std::size_t length);

}  // namespace fw
