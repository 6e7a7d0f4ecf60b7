#include "fw_sha256.h"

#include <cstring>

namespace fw {

namespace {

// FIPS 180-4 section 4.2.2: the first 32 bits of the fractional parts of the cube roots of the
// first 64 primes.
constexpr std::uint32_t kRound[64] = {
    0x428a2f98, 0x71374491, 0xb5c0fbcf, 0xe9b5dba5, 0x3956c25b, 0x59f111f1, 0x923f82a4,
    0xab1c5ed5, 0xd807aa98, 0x12835b01, 0x243185be, 0x550c7dc3, 0x72be5d74, 0x80deb1fe,
    0x9bdc06a7, 0xc19bf174, 0xe49b69c1, 0xefbe4786, 0x0fc19dc6, 0x240ca1cc, 0x2de92c6f,
    0x4a7484aa, 0x5cb0a9dc, 0x76f988da, 0x983e5152, 0xa831c66d, 0xb00327c8, 0xbf597fc7,
    0xc6e00bf3, 0xd5a79147, 0x06ca6351, 0x14292967, 0x27b70a85, 0x2e1b2138, 0x4d2c6dfc,
    0x53380d13, 0x650a7354, 0x766a0abb, 0x81c2c92e, 0x92722c85, 0xa2bfe8a1, 0xa81a664b,
    0xc24b8b70, 0xc76c51a3, 0xd192e819, 0xd6990624, 0xf40e3585, 0x106aa070, 0x19a4c116,
    0x1e376c08, 0x2748774c, 0x34b0bcb5, 0x391c0cb3, 0x4ed8aa4a, 0x5b9cca4f, 0x682e6ff3,
    0x748f82ee, 0x78a5636f, 0x84c87814, 0x8cc70208, 0x90befffa, 0xa4506ceb, 0xbef9a3f7,
    0xc67178f2};

// FIPS 180-4 section 5.3.3: the initial hash value.
constexpr std::uint32_t kInitial[8] = {0x6a09e667, 0xbb67ae85, 0x3c6ef372, 0xa54ff53a,
                                       0x510e527f, 0x9b05688c, 0x1f83d9ab, 0x5be0cd19};

inline std::uint32_t rotr(std::uint32_t x, int n) { return (x >> n) | (x << (32 - n)); }

}  // namespace

Sha256::Sha256() { reset(); }

void Sha256::reset() {
  std::memcpy(state_, kInitial, sizeof(state_));
  block_length_ = 0;
  total_bytes_ = 0;
}

// FIPS 180-4 section 6.2.2: the hash computation of one 512-bit block.
void Sha256::compress(const std::uint8_t block[kSha256BlockBytes]) {
  std::uint32_t w[64];
  for (int t = 0; t < 16; ++t) {
    w[t] = (static_cast<std::uint32_t>(block[4 * t]) << 24) |
           (static_cast<std::uint32_t>(block[4 * t + 1]) << 16) |
           (static_cast<std::uint32_t>(block[4 * t + 2]) << 8) |
           static_cast<std::uint32_t>(block[4 * t + 3]);
  }
  for (int t = 16; t < 64; ++t) {
    const std::uint32_t s0 = rotr(w[t - 15], 7) ^ rotr(w[t - 15], 18) ^ (w[t - 15] >> 3);
    const std::uint32_t s1 = rotr(w[t - 2], 17) ^ rotr(w[t - 2], 19) ^ (w[t - 2] >> 10);
    w[t] = w[t - 16] + s0 + w[t - 7] + s1;
  }
  std::uint32_t a = state_[0], b = state_[1], c = state_[2], d = state_[3];
  std::uint32_t e = state_[4], f = state_[5], g = state_[6], h = state_[7];
  for (int t = 0; t < 64; ++t) {
    const std::uint32_t sigma1 = rotr(e, 6) ^ rotr(e, 11) ^ rotr(e, 25);
    const std::uint32_t choose = (e & f) ^ (~e & g);
    const std::uint32_t t1 = h + sigma1 + choose + kRound[t] + w[t];
    const std::uint32_t sigma0 = rotr(a, 2) ^ rotr(a, 13) ^ rotr(a, 22);
    const std::uint32_t majority = (a & b) ^ (a & c) ^ (b & c);
    const std::uint32_t t2 = sigma0 + majority;
    h = g;
    g = f;
    f = e;
    e = d + t1;
    d = c;
    c = b;
    b = a;
    a = t1 + t2;
  }
  state_[0] += a;
  state_[1] += b;
  state_[2] += c;
  state_[3] += d;
  state_[4] += e;
  state_[5] += f;
  state_[6] += g;
  state_[7] += h;
}

void Sha256::update(const std::uint8_t* data, std::size_t length) {
  total_bytes_ += length;
  while (length > 0) {
    const std::size_t take = kSha256BlockBytes - block_length_ < length
                                 ? kSha256BlockBytes - block_length_
                                 : length;
    std::memcpy(block_ + block_length_, data, take);
    block_length_ += take;
    data += take;
    length -= take;
    if (block_length_ == kSha256BlockBytes) {
      compress(block_);
      block_length_ = 0;
    }
  }
}

// FIPS 180-4 section 5.1.1: pad with 0x80, zeros and the 64-bit big-endian bit length.
void Sha256::finish(std::uint8_t digest[kSha256Bytes]) {
  const std::uint64_t bits = total_bytes_ * 8;
  block_[block_length_++] = 0x80;
  if (block_length_ > kSha256BlockBytes - 8) {
    std::memset(block_ + block_length_, 0, kSha256BlockBytes - block_length_);
    compress(block_);
    block_length_ = 0;
  }
  std::memset(block_ + block_length_, 0, kSha256BlockBytes - 8 - block_length_);
  for (int i = 0; i < 8; ++i) {
    block_[kSha256BlockBytes - 1 - i] = static_cast<std::uint8_t>(bits >> (8 * i));
  }
  compress(block_);
  for (int i = 0; i < 8; ++i) {
    digest[4 * i] = static_cast<std::uint8_t>(state_[i] >> 24);
    digest[4 * i + 1] = static_cast<std::uint8_t>(state_[i] >> 16);
    digest[4 * i + 2] = static_cast<std::uint8_t>(state_[i] >> 8);
    digest[4 * i + 3] = static_cast<std::uint8_t>(state_[i]);
  }
}

void sha256(const std::uint8_t* data, std::size_t length, std::uint8_t digest[kSha256Bytes]) {
  Sha256 hash;
  hash.update(data, length);
  hash.finish(digest);
}

// RFC 2104: H((K0 ^ opad) || H((K0 ^ ipad) || message)), K0 the key hashed when longer than a
// block and zero-padded to one block.
void hmacSha256(const std::uint8_t* key, std::size_t key_length, const std::uint8_t* message,
                std::size_t message_length, std::uint8_t mac[kSha256Bytes]) {
  std::uint8_t block_key[kSha256BlockBytes] = {};
  if (key_length > kSha256BlockBytes) {
    sha256(key, key_length, block_key);
  } else if (key_length > 0) {
    std::memcpy(block_key, key, key_length);
  }
  std::uint8_t pad[kSha256BlockBytes];
  for (std::size_t i = 0; i < kSha256BlockBytes; ++i) pad[i] = block_key[i] ^ 0x36;
  std::uint8_t inner[kSha256Bytes];
  Sha256 hash;
  hash.update(pad, kSha256BlockBytes);
  hash.update(message, message_length);
  hash.finish(inner);
  for (std::size_t i = 0; i < kSha256BlockBytes; ++i) pad[i] = block_key[i] ^ 0x5c;
  hash.reset();
  hash.update(pad, kSha256BlockBytes);
  hash.update(inner, kSha256Bytes);
  hash.finish(mac);
}

bool constantTimeEqual(const std::uint8_t* a, const std::uint8_t* b, std::size_t length) {
  std::uint8_t difference = 0;
  for (std::size_t i = 0; i < length; ++i) difference |= a[i] ^ b[i];
  return difference == 0;
}

}  // namespace fw
