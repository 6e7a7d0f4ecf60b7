// Unit tests of the firmware core.
#include <cmath>
#include <cstdint>
#include <cstring>
#include <string>

#include "check.h"
#include "forceinv_core.h"

namespace {

bool parse(const std::string& line, fw::Command& command) {
  return fw::parseCommandLine(line.data(), line.size(), command);
}

fw::Command parsed(const std::string& line) {
  fw::Command command{-1, -1};
  CHECK(parse(line, command));
  return command;
}

bool rejected(const std::string& line) {
  fw::Command command{};
  return !parse(line, command);
}

std::string hex(const std::uint8_t* data, std::size_t length) {
  static const char digits[] = "0123456789abcdef";
  std::string out;
  for (std::size_t i = 0; i < length; ++i) {
    out += digits[data[i] >> 4];
    out += digits[data[i] & 0x0F];
  }
  return out;
}

std::string sha256Hex(const std::string& message) {
  std::uint8_t digest[fw::kSha256Bytes];
  fw::sha256(reinterpret_cast<const std::uint8_t*>(message.data()), message.size(), digest);
  return hex(digest, sizeof(digest));
}

std::string hmacHex(const std::string& key, const std::string& message) {
  std::uint8_t mac[fw::kSha256Bytes];
  fw::hmacSha256(reinterpret_cast<const std::uint8_t*>(key.data()), key.size(),
                 reinterpret_cast<const std::uint8_t*>(message.data()), message.size(), mac);
  return hex(mac, sizeof(mac));
}

const std::uint8_t kKey[] = {'s', 'e', 'c', 'r', 'e', 't', '-', 'k', 'e', 'y'};

std::string signedDatagram(std::uint64_t seq, fw::Command command) {
  char buffer[fw::kMaxDatagramBytes];
  const std::size_t n =
      fw::formatSignedDatagram(seq, command, kKey, sizeof(kKey), buffer, sizeof(buffer));
  return std::string(buffer, n);
}

fw::RxResult verify(fw::DatagramVerifier& verifier, const std::string& datagram) {
  return verifier.verify(datagram.data(), datagram.size());
}

}  // namespace

// ---- serial command lines (contract item 1) ----

TEST(parse_integers_and_decimals) {
  CHECK(parsed("1500,1500") == (fw::Command{1500, 1500}));
  CHECK(parsed("1600,1400\r") == (fw::Command{1600, 1400}));
  CHECK(parsed("  1600 , 1400  ") == (fw::Command{1600, 1400}));
  CHECK(parsed("+1600.0,\t1400.") == (fw::Command{1600, 1400}));
  CHECK(rejected("1600.25,.75e"));
  CHECK(parsed("1700.4,1299.6") == (fw::Command{1700, 1300}));
}

TEST(parse_rounds_half_away_from_zero) {
  CHECK_EQ(parsed("1500.5,1499.5").throttle_us, 1501);
  CHECK_EQ(parsed("1500.5,1499.5").steering_us, 1500);
  CHECK_EQ(parsed("1500.49999999999999999999,1500").throttle_us, 1500);
  long value = 0;
  CHECK(fw::parseRoundedNumber("-2.5", 4, value));
  CHECK_EQ(value, -3L);
  CHECK(fw::parseRoundedNumber("2.5", 3, value));
  CHECK_EQ(value, 3L);
  CHECK(fw::parseRoundedNumber("-0.4", 4, value));
  CHECK_EQ(value, 0L);
  CHECK(fw::parseRoundedNumber(".5", 2, value));
  CHECK_EQ(value, 1L);
}

TEST(parse_clamps_to_the_pulse_range) {
  CHECK(parsed("2500,500") == (fw::Command{2000, 1000}));
  CHECK(parsed("-1500,999.4") == (fw::Command{1000, 1000}));
  CHECK(parsed("999.5,2000.4") == (fw::Command{1000, 2000}));
  CHECK(parsed("99999999999999999999999,-99999999999999999999") == (fw::Command{2000, 1000}));
  CHECK_EQ(fw::clampPulse(1000), 1000);
  CHECK_EQ(fw::clampPulse(2000), 2000);
  CHECK_EQ(fw::clampPulse(2001), 2000);
  CHECK_EQ(fw::clampPulse(999), 1000);
}

TEST(parse_rejects_what_is_not_two_numbers) {
  const char* bad[] = {"",          "\r",       "1500",         "1500,",      ",1500",
                       "1500,,1500", "1,2,3",    "abc,1500",     "1500,abc",   "1e3,1500",
                       "inf,1500",  "nan,1500", "0x10,1500",    "1500,1500x", "15 00,1500",
                       "+,1500",    ".,1500",   "--1500,1500",  "1500\r\r,1", "1500,1500\r\r",
                       "1_500,1500", "+-1,1"};
  for (const char* line : bad) {
    if (!rejected(line)) check::fail(__FILE__, __LINE__, std::string("accepted: ") + line);
  }
  const std::string with_nul("1500\0,1500", 10);
  CHECK(rejected(with_nul));
}

TEST(line_assembler_splits_and_discards_long_lines) {
  fw::LineAssembler lines;
  const std::string stream = "1500,1600\n";
  fw::LineAssembler::Result result = fw::LineAssembler::Result::kNone;
  for (char c : stream) result = lines.push(c);
  CHECK(result == fw::LineAssembler::Result::kLine);
  CHECK_EQ(std::string(lines.line(), lines.length()), std::string("1500,1600"));

  // exactly 64 bytes before the LF are kept, 65 are discarded
  const std::string sixty_four = "1500,1600" + std::string(55, ' ');
  CHECK_EQ(sixty_four.size(), std::size_t{64});
  for (char c : sixty_four) CHECK(lines.push(c) == fw::LineAssembler::Result::kNone);
  CHECK(lines.push('\n') == fw::LineAssembler::Result::kLine);
  CHECK_EQ(lines.length(), std::size_t{64});
  for (char c : sixty_four + " ") lines.push(c);
  CHECK(lines.push('\n') == fw::LineAssembler::Result::kOverflow);
  // the next line is whole again
  for (char c : std::string("1700,1300")) lines.push(c);
  CHECK(lines.push('\n') == fw::LineAssembler::Result::kLine);
  CHECK_EQ(std::string(lines.line(), lines.length()), std::string("1700,1300"));
  // a very long line (many times the buffer) is one overflow
  for (int i = 0; i < 1000; ++i) CHECK(lines.push('9') == fw::LineAssembler::Result::kNone);
  CHECK(lines.push('\n') == fw::LineAssembler::Result::kOverflow);
}

// ---- watchdogs ----

TEST(watchdog_starts_expired_and_times_out) {
  fw::Watchdog dog(200);
  CHECK(dog.expired(0));
  CHECK(dog.expired(1000));
  dog.feed(1000);
  CHECK(!dog.expired(1000));
  CHECK(!dog.expired(1199));
  CHECK(dog.expired(1200));
  CHECK(dog.expired(1201));
  dog.feed(1300);
  CHECK(!dog.expired(1499));
  CHECK(dog.expired(1500));
}

TEST(watchdog_survives_the_millis_wrap) {
  fw::Watchdog dog(100);
  const std::uint32_t near_wrap = 0xFFFFFFF0u;
  dog.feed(near_wrap);
  CHECK(!dog.expired(near_wrap + 50));  // wrapped past zero
  CHECK(!dog.expired(static_cast<std::uint32_t>(near_wrap + 99)));
  CHECK(dog.expired(static_cast<std::uint32_t>(near_wrap + 100)));
  // once expired, a wrap of the counter that brings "now" close to the last feed again does
  // not revive it
  CHECK(dog.expired(near_wrap + 1));
}

// ---- reverse arming and duty ----

TEST(arming_forward_and_neutral_pass_at_once) {
  fw::ReverseArming arming;
  CHECK_EQ(arming.update(1500, 0), 1500);
  CHECK_EQ(arming.update(1800, 20), 1800);
  CHECK_EQ(arming.update(1480, 40), 1480);  // bottom of the neutral band is not reverse
  CHECK(arming.state() == fw::ReverseArming::State::kForward);
}

TEST(arming_brake_gap_then_reverse) {
  fw::ReverseArming arming(300);
  std::uint32_t t = 0;
  CHECK_EQ(arming.update(1600, t), 1600);
  // brake: the commanded pulse for 300 ms
  for (t = 20; t < 320; t += 20) {
    CHECK_EQ(arming.update(1300, t), 1300);
    CHECK(arming.state() == fw::ReverseArming::State::kBrake);
  }
  // 300 ms after the first reverse frame: one neutral frame
  CHECK_EQ(arming.update(1300, 320), 1500);
  CHECK(arming.state() == fw::ReverseArming::State::kNeutralGap);
  CHECK_EQ(arming.update(1250, 340), 1250);
  CHECK(arming.state() == fw::ReverseArming::State::kReverse);
  CHECK_EQ(arming.update(1000, 2000), 1000);
  CHECK(arming.state() == fw::ReverseArming::State::kReverse);
  // forward again at once; the next reverse arms again
  CHECK_EQ(arming.update(1550, 2020), 1550);
  CHECK(arming.state() == fw::ReverseArming::State::kForward);
  CHECK_EQ(arming.update(1400, 2040), 1400);
  CHECK(arming.state() == fw::ReverseArming::State::kBrake);
}

TEST(arming_interrupted_brake_restarts) {
  fw::ReverseArming arming(300);
  CHECK_EQ(arming.update(1400, 0), 1400);
  CHECK_EQ(arming.update(1400, 280), 1400);
  CHECK_EQ(arming.update(1500, 300), 1500);  // back in the band: forward
  CHECK_EQ(arming.update(1400, 320), 1400);  // a new brake starts here
  CHECK_EQ(arming.update(1400, 600), 1400);
  CHECK(arming.state() == fw::ReverseArming::State::kBrake);
  CHECK_EQ(arming.update(1400, 620), 1500);
  // leaving during the gap returns to forward
  CHECK_EQ(arming.update(1700, 640), 1700);
  CHECK(arming.state() == fw::ReverseArming::State::kForward);
}

TEST(duty_is_floor_of_the_period_fraction) {
  CHECK_EQ(fw::pulseToDuty(1000), 3276u);  // floor(1000 / 20000 * 65535) = floor(3276.75)
  CHECK_EQ(fw::pulseToDuty(1500), 4915u);  // floor(4915.125)
  CHECK_EQ(fw::pulseToDuty(2000), 6553u);  // floor(6553.5)
  CHECK_EQ(fw::pulseToDuty(20000), 65535u);
  CHECK_EQ(fw::pulseToDuty(0), 0u);
  CHECK_EQ(fw::pulseToDuty(1500, 10000), 9830u);  // a 100 Hz frame
  for (int us = 1000; us <= 2000; ++us) {
    const double exact = static_cast<double>(us) / 20000.0 * 65535.0;
    CHECK_EQ(fw::pulseToDuty(us), static_cast<std::uint32_t>(std::floor(exact)));
  }
}

// ---- joystick ----

TEST(map_voltage_ends_neutral_and_deadband) {
  CHECK_EQ(fw::mapVoltage(0), 1000);
  CHECK_EQ(fw::mapVoltage(4095), 2000);
  CHECK_EQ(fw::mapVoltage(1850), 1500);
  CHECK_EQ(fw::mapVoltage(-5), 1000);
  CHECK_EQ(fw::mapVoltage(5000), 2000);
  // +-20 us around neutral is neutral: above, 20 us = 89.8 counts; below, 20 us = 74 counts
  CHECK_EQ(fw::mapVoltage(1850 + 89), 1500);   // 19.82 us -> 20 us, inside
  CHECK_EQ(fw::mapVoltage(1850 + 92), 1500);   // 20.49 us -> 20 us, inside
  CHECK_EQ(fw::mapVoltage(1850 + 94), 1521);   // 20.94 us -> 21 us, outside
  CHECK_EQ(fw::mapVoltage(1850 - 74), 1500);   // -20 us, inside
  CHECK_EQ(fw::mapVoltage(1850 - 76), 1479);   // -20.54 us -> -21 us, outside
  CHECK_EQ(fw::mapVoltage(925), 1250);         // halfway down
  // monotone over the whole ADC range
  int previous = fw::mapVoltage(0);
  for (int count = 1; count <= 4095; ++count) {
    const int us = fw::mapVoltage(count);
    CHECK(us >= previous);
    CHECK(us == 1500 || us < 1480 || us > 1520);
    previous = us;
  }
  fw::AxisCalibration narrow;
  narrow.min_count = 500;
  narrow.max_count = 3500;
  narrow.neutral_count = 2000;
  CHECK_EQ(fw::mapVoltage(500, narrow), 1000);
  CHECK_EQ(fw::mapVoltage(100, narrow), 1000);
  CHECK_EQ(fw::mapVoltage(3500, narrow), 2000);
  CHECK_EQ(fw::mapVoltage(2750, narrow), 1750);
}

TEST(debounced_button_toggles_the_mode) {
  fw::ModeButton button(30);
  CHECK(button.mode() == fw::Mode::kSerial);
  // bounce shorter than 30 ms changes nothing
  CHECK(!button.update(true, 0));
  CHECK(!button.update(false, 5));
  CHECK(!button.update(true, 10));
  CHECK(!button.update(false, 20));
  CHECK(!button.update(false, 100));
  CHECK(button.mode() == fw::Mode::kSerial);
  // a held press toggles once
  CHECK(!button.update(true, 200));
  CHECK(!button.update(true, 229));
  CHECK(button.update(true, 230));
  CHECK(button.mode() == fw::Mode::kJoystick);
  CHECK(!button.update(true, 1000));
  // the release does not toggle, the next press does
  CHECK(!button.update(false, 1100));
  CHECK(!button.update(false, 1200));
  CHECK(!button.update(true, 1300));
  CHECK(button.update(true, 1340));
  CHECK(button.mode() == fw::Mode::kSerial);
}

// ---- checksums ----

TEST(crc16_known_answer) {
  const char* text = "123456789";
  CHECK_EQ(fw::crc16CcittFalse(reinterpret_cast<const std::uint8_t*>(text), 9), 0x29B1);
  CHECK_EQ(fw::crc16CcittFalse(nullptr, 0), 0xFFFF);
}

TEST(crc8_table_matches_the_bitwise_definition) {
  std::uint8_t data[300];
  std::uint32_t state = 12345;
  for (std::uint8_t& byte : data) {
    state = state * 1103515245u + 12345u;
    byte = static_cast<std::uint8_t>(state >> 16);
  }
  for (std::size_t n = 0; n <= sizeof(data); ++n) {
    CHECK_EQ(fw::crc8Ld08(data, n), fw::crc8Ld08Bitwise(data, n));
  }
  for (int b = 0; b < 256; ++b) {
    const std::uint8_t byte = static_cast<std::uint8_t>(b);
    CHECK_EQ(fw::crc8Ld08(&byte, 1), fw::crc8Ld08Bitwise(&byte, 1));
  }
  CHECK_EQ(fw::crc8Ld08(nullptr, 0), 0);
  // one set bit is the polynomial shifted through: 0x01 -> 0x4D (x^8 mod the polynomial)
  const std::uint8_t one = 0x01;
  CHECK_EQ(fw::crc8Ld08(&one, 1), 0x4D);
}

// ---- SHA-256 (FIPS 180-4 examples / NIST CAVP) and HMAC (RFC 4231) ----

TEST(sha256_nist_vectors) {
  CHECK_EQ(sha256Hex("abc"),
           std::string("ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad"));
  CHECK_EQ(sha256Hex(""),
           std::string("e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855"));
  CHECK_EQ(sha256Hex("abcdbcdecdefdefgefghfghighijhijkijkljklmklmnlmnomnopnopq"),
           std::string("248d6a61d20638b8e5c026930c3e6039a33ce45964ff2167f6ecedd419db06c1"));
  CHECK_EQ(sha256Hex("abcdefghbcdefghicdefghijdefghijkefghijklfghijklmghijklmnhijklmnoijklmnopjkl"
                     "mnopqklmnopqrlmnopqrsmnopqrstnopqrstu"),
           std::string("cf5b16a778af8380036ce59e7b0492370b249b11e8f07a51afac45037afee9d1"));
  // one million 'a', fed in uneven pieces to exercise the block buffering
  fw::Sha256 hash;
  const std::string chunk(997, 'a');
  std::size_t left = 1000000;
  while (left > 0) {
    const std::size_t n = left < chunk.size() ? left : chunk.size();
    hash.update(reinterpret_cast<const std::uint8_t*>(chunk.data()), n);
    left -= n;
  }
  std::uint8_t digest[fw::kSha256Bytes];
  hash.finish(digest);
  CHECK_EQ(hex(digest, sizeof(digest)),
           std::string("cdc76e5c9914fb9281a1c7e284d73e67f1809a48a497200e046d39ccc7112cd0"));
}

TEST(sha256_padding_boundaries_agree_with_one_shot_and_split) {
  // lengths 55, 56, 63, 64, 65 sit on the padding boundaries; hashing in two pieces must agree
  for (std::size_t length : {55u, 56u, 63u, 64u, 65u, 119u, 120u, 128u}) {
    const std::string message(length, 'x');
    for (std::size_t split = 0; split <= length; split += 7) {
      fw::Sha256 hash;
      hash.update(reinterpret_cast<const std::uint8_t*>(message.data()), split);
      hash.update(reinterpret_cast<const std::uint8_t*>(message.data()) + split, length - split);
      std::uint8_t digest[fw::kSha256Bytes];
      hash.finish(digest);
      CHECK_EQ(hex(digest, sizeof(digest)), sha256Hex(message));
    }
  }
}

TEST(hmac_rfc4231_vectors) {
  CHECK_EQ(hmacHex(std::string(20, '\x0b'), "Hi There"),
           std::string("b0344c61d8db38535ca8afceaf0bf12b881dc200c9833da726e9376c2e32cff7"));
  CHECK_EQ(hmacHex("Jefe", "what do ya want for nothing?"),
           std::string("5bdcc146bf60754e6a042426089575c75a003f089d2739839dec58b964ec3843"));
  CHECK_EQ(hmacHex(std::string(20, '\xaa'), std::string(50, '\xdd')),
           std::string("773ea91e36800e46854db8ebd09181a72959098b3ef8c122d9635514ced565fe"));
  std::string key4;
  for (int i = 1; i <= 25; ++i) key4 += static_cast<char>(i);
  CHECK_EQ(hmacHex(key4, std::string(50, '\xcd')),
           std::string("82558a389a443c0ea4cc819899f2083a85f0faa3e578f8077a2e3ff46729665b"));
  // test case 5: truncated to 128 bits
  CHECK_EQ(hmacHex(std::string(20, '\x0c'), "Test With Truncation").substr(0, 32),
           std::string("a3b6167473100ee06e0c796c2955552b"));
  CHECK_EQ(hmacHex(std::string(131, '\xaa'),
                   "Test Using Larger Than Block-Size Key - Hash Key First"),
           std::string("60e431591ee0b67f0d8a26aacbf5b77f8e0bc6213728c5140546040f0ee37f54"));
  CHECK_EQ(hmacHex(std::string(131, '\xaa'),
                   "This is a test using a larger than block-size key and a larger than "
                   "block-size data. The key needs to be hashed before being used by the HMAC "
                   "algorithm."),
           std::string("9b09ffa71b942fcb27635fbcd5b0e944bfdc63644f0713938a7f51535c3a35e2"));
}

// ---- datagrams ----

TEST(datagram_formats) {
  char buffer[fw::kMaxDatagramBytes];
  std::size_t n = fw::formatPlainDatagram(fw::Command{1600, 1400}, buffer, sizeof(buffer));
  CHECK_EQ(std::string(buffer, n), std::string("1600,1400"));
  const std::string signed_form = signedDatagram(7, fw::Command{1600, 1400});
  const std::string tag = hmacHex("secret-key", "7,1600,1400").substr(0, 16);
  CHECK_EQ(signed_form, "7,1600,1400," + tag);
  n = fw::formatSignedDatagram(UINT64_MAX, fw::Command{2000, 1000}, kKey, sizeof(kKey), buffer,
                               sizeof(buffer));
  CHECK_EQ(n, std::size_t{20 + 1 + 4 + 1 + 4 + 1 + 16});
  CHECK_EQ(fw::formatSignedDatagram(1, fw::Command{1500, 1500}, kKey, sizeof(kKey), buffer, 20),
           std::size_t{0});  // too small: nothing
}

TEST(verifier_accepts_in_order_and_rejects_replays) {
  fw::DatagramVerifier verifier(kKey, sizeof(kKey));
  fw::RxResult result = verify(verifier, signedDatagram(1, fw::Command{1600, 1400}));
  CHECK(result.accepted());
  CHECK_EQ(result.seq, std::uint64_t{1});
  CHECK(result.command == (fw::Command{1600, 1400}));
  CHECK(verify(verifier, signedDatagram(5, fw::Command{1700, 1400})).accepted());  // gap ok
  CHECK(verify(verifier, signedDatagram(5, fw::Command{1700, 1400})).reject ==
        fw::RxReject::kReplay);
  CHECK(verify(verifier, signedDatagram(4, fw::Command{1700, 1400})).reject ==
        fw::RxReject::kReplay);
  CHECK(verify(verifier, signedDatagram(0, fw::Command{1700, 1400})).reject ==
        fw::RxReject::kReplay);
  CHECK(verify(verifier, signedDatagram(6, fw::Command{1700, 1400})).accepted());
  CHECK_EQ(verifier.lastSeq(), std::uint64_t{6});
}

TEST(verifier_rejects_forgeries) {
  fw::DatagramVerifier verifier(kKey, sizeof(kKey));
  std::string good = signedDatagram(10, fw::Command{1600, 1400});
  // every single-character change of the signed part or the tag is rejected
  for (std::size_t i = 0; i < good.size(); ++i) {
    for (char replacement : {'0', '1', '9', 'a', 'f', ','}) {
      if (good[i] == replacement) continue;
      std::string forged = good;
      forged[i] = replacement;
      const fw::RxResult result = verify(verifier, forged);
      if (result.accepted()) check::fail(__FILE__, __LINE__, "accepted forgery " + forged);
    }
  }
  CHECK_EQ(verifier.lastSeq(), std::uint64_t{0});
  // a valid tag under another key
  char buffer[fw::kMaxDatagramBytes];
  const std::uint8_t other[] = {'o', 't', 'h', 'e', 'r'};
  std::size_t n = fw::formatSignedDatagram(11, fw::Command{1600, 1400}, other, sizeof(other),
                                           buffer, sizeof(buffer));
  CHECK(verifier.verify(buffer, n).reject == fw::RxReject::kTag);
  // the plain form with auth on
  CHECK(verify(verifier, "1600,1400").reject == fw::RxReject::kPlain);
  CHECK(verify(verifier, "1600,1400,5").reject == fw::RxReject::kMalformed);
  CHECK(verify(verifier, good + "\n").reject == fw::RxReject::kMalformed);
  CHECK(verify(verifier, "").reject == fw::RxReject::kMalformed);
  std::string upper = good;
  for (char& c : upper) c = static_cast<char>(c >= 'a' && c <= 'f' ? c - 32 : c);
  CHECK(verify(verifier, upper).reject == fw::RxReject::kMalformed);
  CHECK(verify(verifier, "99999999999999999999999,1600,1400,0123456789abcdef").reject ==
        fw::RxReject::kMalformed);  // seq beyond uint64
  CHECK(verify(verifier, good).accepted());
}

TEST(verifier_plain_mode) {
  fw::DatagramVerifier verifier(nullptr, 0);
  CHECK(!verifier.authenticated());
  fw::RxResult result = verify(verifier, "1600,1400");
  CHECK(result.accepted());
  CHECK(result.command == (fw::Command{1600, 1400}));
  CHECK(verify(verifier, "2600,-5").command == (fw::Command{2000, 1000}));  // clamped
  CHECK(verify(verifier, signedDatagram(1, fw::Command{1600, 1400})).reject ==
        fw::RxReject::kMalformed);
  CHECK(verify(verifier, "1600.5,1400").reject == fw::RxReject::kMalformed);
  CHECK(verify(verifier, "1600, 1400").reject == fw::RxReject::kMalformed);
  CHECK(verify(verifier, "1600,").reject == fw::RxReject::kMalformed);
}

TEST(verifier_long_key_is_its_hash) {
  const std::string long_key(131, '\xaa');
  fw::DatagramVerifier verifier(reinterpret_cast<const std::uint8_t*>(long_key.data()),
                                long_key.size());
  char buffer[fw::kMaxDatagramBytes];
  const std::size_t n = fw::formatSignedDatagram(
      3, fw::Command{1500, 1500}, reinterpret_cast<const std::uint8_t*>(long_key.data()),
      long_key.size(), buffer, sizeof(buffer));
  CHECK(verifier.verify(buffer, n).accepted());
}

// ---- telemetry ----

TEST(telemetry_layout_and_crc) {
  fw::TelemetrySample sample{};
  for (int i = 0; i < 3; ++i) {
    sample.front_accel[i] = 1.0f + i;
    sample.front_gyro[i] = 4.0f + i;
    sample.rear_accel[i] = 7.0f + i;
    sample.rear_gyro[i] = 10.0f + i;
    sample.magnetometer[i] = 16.0f + i;
  }
  sample.steering = 13.0f;
  sample.throttle = 14.0f;
  sample.dt = 15.0f;
  sample.yaw = 19.0f;
  sample.seq = 20;
  sample.time = 21.0f;
  float values[fw::kTelemetryFloats];
  fw::telemetryValues(sample, values);
  for (std::size_t i = 0; i < fw::kTelemetryFloats; ++i) {
    CHECK_EQ(values[i], static_cast<float>(i + 1));
  }
  std::uint8_t packet[fw::kTelemetryBytes];
  fw::packTelemetry(values, packet);
  // 1.0f little endian is 00 00 80 3f
  CHECK_EQ(hex(packet, 4), std::string("0000803f"));
  const std::uint16_t crc = fw::crc16CcittFalse(packet, 84);
  CHECK_EQ(packet[84], static_cast<std::uint8_t>(crc >> 8));  // CRC high byte first
  CHECK_EQ(packet[85], static_cast<std::uint8_t>(crc & 0xFF));
  float back[fw::kTelemetryFloats];
  CHECK(fw::unpackTelemetry(packet, sizeof(packet), back));
  CHECK(std::memcmp(back, values, sizeof(values)) == 0);
  CHECK(!fw::unpackTelemetry(packet, 85, back));
  for (std::size_t bit = 0; bit < 8 * fw::kTelemetryBytes; ++bit) {
    packet[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
    CHECK(!fw::unpackTelemetry(packet, sizeof(packet), back));
    packet[bit / 8] ^= static_cast<std::uint8_t>(1u << (bit % 8));
  }
}

TEST(telemetry_seq_wraps_at_2_pow_24) {
  fw::TelemetrySample sample{};
  float values[fw::kTelemetryFloats];
  sample.seq = (1u << 24) - 1;
  fw::telemetryValues(sample, values);
  CHECK_EQ(values[19], 16777215.0f);
  sample.seq = (1u << 24) + 3;
  fw::telemetryValues(sample, values);
  CHECK_EQ(values[19], 3.0f);
  CHECK_EQ(fw::normalisedPulse(2000), 1.0f);
  CHECK_EQ(fw::normalisedPulse(1000), -1.0f);
  CHECK_EQ(fw::normalisedPulse(1750), 0.5f);
}

// ---- the nodes ----

namespace {

std::size_t feed(fw::Transmitter& tx, const std::string& text, std::uint32_t now,
                 int* lines = nullptr, int* rejects = nullptr) {
  std::size_t events = 0;
  for (char c : text) {
    const fw::Transmitter::SerialEvent event = tx.onSerialByte(c, now);
    if (event == fw::Transmitter::SerialEvent::kLine && lines) ++*lines;
    if (event == fw::Transmitter::SerialEvent::kReject && rejects) ++*rejects;
    if (event != fw::Transmitter::SerialEvent::kNone) ++events;
  }
  return events;
}

}  // namespace

TEST(transmitter_host_failsafe) {
  fw::TransmitterConfig config;
  config.host_timeout_ms = 200;
  fw::Transmitter tx(config);
  CHECK(tx.currentCommand(0) == fw::kNeutralCommand);  // starts neutral
  CHECK(!tx.takeFailsafeEntered(0));                    // starting neutral is not an entry
  int lines = 0;
  int rejects = 0;
  feed(tx, "1700,1300\nbad\n", 1000, &lines, &rejects);
  CHECK_EQ(lines, 1);
  CHECK_EQ(rejects, 1);
  CHECK(tx.currentCommand(1000) == (fw::Command{1700, 1300}));
  std::uint32_t deadline = 0;
  CHECK(tx.failsafeDeadline(&deadline));  // the caller wakes then to send neutral at once
  CHECK_EQ(deadline, 1200u);
  CHECK(tx.currentCommand(1199) == (fw::Command{1700, 1300}));
  CHECK(!tx.takeFailsafeEntered(1199));
  feed(tx, "nonsense\n", 1150);  // a rejected line does not feed the watchdog
  CHECK(tx.currentCommand(1200) == fw::kNeutralCommand);
  CHECK(tx.takeFailsafeEntered(1200));
  CHECK(!tx.failsafeDeadline(&deadline));  // expired: nothing pending
  CHECK(!tx.takeFailsafeEntered(1210));
  feed(tx, "1600,1500\n", 1300);
  CHECK(tx.currentCommand(1300) == (fw::Command{1600, 1500}));
  char buffer[fw::kMaxDatagramBytes];
  fw::Command sent{};
  std::uint64_t seq = 99;
  const std::size_t n = tx.nextDatagram(1310, buffer, sizeof(buffer), &sent, &seq);
  CHECK_EQ(std::string(buffer, n), std::string("1600,1500"));
  CHECK_EQ(seq, std::uint64_t{0});
}

TEST(transmitter_signs_with_increasing_seq_and_joystick_mode) {
  fw::TransmitterConfig config;
  config.key = kKey;
  config.key_length = sizeof(kKey);
  fw::Transmitter tx(config);
  fw::DatagramVerifier verifier(kKey, sizeof(kKey));
  char buffer[fw::kMaxDatagramBytes];
  for (std::uint64_t expected = 1; expected <= 5; ++expected) {
    std::uint64_t seq = 0;
    const std::size_t n = tx.nextDatagram(0, buffer, sizeof(buffer), nullptr, &seq);
    CHECK_EQ(seq, expected);
    const fw::RxResult result = verifier.verify(buffer, n);
    CHECK(result.accepted());
    CHECK(result.command == fw::kNeutralCommand);
  }
  // the button switches to joystick mode, where the host watchdog does not apply
  tx.onButton(true, 100);
  CHECK(tx.onButton(true, 130));
  CHECK(tx.mode() == fw::Mode::kJoystick);
  tx.onJoystick(4095, 0);
  CHECK(tx.currentCommand(5000) == (fw::Command{2000, 1000}));
  CHECK(!tx.failsafe(5000));
}

TEST(receiver_failsafe_and_arming) {
  fw::ReceiverConfig config;
  config.key = kKey;
  config.key_length = sizeof(kKey);
  config.rx_timeout_ms = 100;
  fw::Receiver rx(config);
  fw::PwmFrame frame = rx.frame(0);
  CHECK(frame.failsafe);
  CHECK(!frame.failsafe_entered);
  CHECK_EQ(frame.throttle_us, 1500);
  CHECK_EQ(frame.throttle_duty, 4915u);
  const std::string d1 = signedDatagram(1, fw::Command{1700, 1600});
  CHECK(rx.onDatagram(d1.data(), d1.size(), 10).accepted());
  frame = rx.frame(20);
  CHECK(!frame.failsafe);
  CHECK_EQ(frame.throttle_us, 1700);
  CHECK_EQ(frame.steering_us, 1600);
  CHECK_EQ(frame.steering_duty, fw::pulseToDuty(1600));
  // a replay does not feed the watchdog
  CHECK(rx.onDatagram(d1.data(), d1.size(), 60).reject == fw::RxReject::kReplay);
  frame = rx.frame(109);
  CHECK(!frame.failsafe);
  frame = rx.frame(110);  // 100 ms after the last valid datagram
  CHECK(frame.failsafe);
  CHECK(frame.failsafe_entered);
  CHECK_EQ(frame.throttle_us, 1500);
  CHECK_EQ(frame.steering_us, 1500);
  CHECK(!rx.frame(130).failsafe_entered);
  // reverse through the arming sequence, then the failsafe cuts it
  std::uint64_t seq = 2;
  std::uint32_t t = 200;
  int neutral_frames = 0;
  for (; t < 700; t += 20) {
    const std::string d = signedDatagram(seq++, fw::Command{1200, 1500});
    rx.onDatagram(d.data(), d.size(), t);
    frame = rx.frame(t + 5);
    if (frame.throttle_us == 1500) ++neutral_frames;
    if (t + 5 < 200 + 5 + 300) CHECK_EQ(frame.throttle_us, 1200);  // brake pulse
  }
  CHECK_EQ(neutral_frames, 1);
  CHECK(rx.armingState() == fw::ReverseArming::State::kReverse);
  frame = rx.frame(t + 200);
  CHECK(frame.failsafe);
  CHECK_EQ(frame.throttle_us, 1500);
  CHECK(rx.armingState() == fw::ReverseArming::State::kForward);
}
