// forceinv_fw_tests: runs the core's unit tests; with an option, one helper computation for
// the Python/C++ identity tests (tests/hardware/test_firmware_core.py):
//   (no option) [FILTER]            run the tests whose name contains FILTER
//   --pack-telemetry v0,...,v20     the 86-byte packet, hex
//   --crc8 HEX | --crc16 HEX        the LD08 CRC-8 / CRC-16/CCITT-FALSE of the bytes, hex
//   --hmac KEYHEX MSGHEX            HMAC-SHA256, hex
//   --sign SEQ THR STR KEYHEX       the authenticated datagram (SEQ 0: the plain form)
//   --parse-line TEXT               "<thr>,<str>" or "reject"
//   --map-voltage COUNT             mapVoltage(COUNT) in us
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "check.h"
#include "forceinv_core.h"

namespace {

int usage(const char* message) {
  std::fprintf(stderr, "forceinv_fw_tests: %s\n", message);
  return 2;
}

bool fromHex(const char* text, std::vector<std::uint8_t>& out) {
  const std::size_t n = std::strlen(text);
  if (n % 2 != 0) return false;
  for (std::size_t i = 0; i < n; i += 2) {
    char pair[3] = {text[i], text[i + 1], 0};
    char* end = nullptr;
    const long value = std::strtol(pair, &end, 16);
    if (end != pair + 2) return false;
    out.push_back(static_cast<std::uint8_t>(value));
  }
  return true;
}

void printHex(const std::uint8_t* data, std::size_t length) {
  for (std::size_t i = 0; i < length; ++i) std::printf("%02x", data[i]);
  std::printf("\n");
}

int packTelemetry(const char* list) {
  float values[fw::kTelemetryFloats];
  std::size_t count = 0;
  const char* p = list;
  while (*p != '\0') {
    char* end = nullptr;
    const double value = std::strtod(p, &end);  // correctly rounded, like Python's float()
    if (end == p || count == fw::kTelemetryFloats) return usage("--pack-telemetry: 21 numbers");
    values[count++] = static_cast<float>(value);  // round to nearest, like struct.pack('<f')
    p = end;
    if (*p == ',') ++p;
    else if (*p != '\0') return usage("--pack-telemetry: comma-separated numbers");
  }
  if (count != fw::kTelemetryFloats) return usage("--pack-telemetry: 21 numbers");
  std::uint8_t packet[fw::kTelemetryBytes];
  fw::packTelemetry(values, packet);
  printHex(packet, sizeof(packet));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || std::strncmp(argv[1], "--", 2) != 0) {
    return check::runAllTests(argc >= 2 ? argv[1] : nullptr);
  }
  const std::string option = argv[1];
  std::vector<std::uint8_t> bytes;
  if (option == "--pack-telemetry" && argc == 3) return packTelemetry(argv[2]);
  if ((option == "--crc8" || option == "--crc16") && argc == 3) {
    if (!fromHex(argv[2], bytes)) return usage("expected hex bytes");
    if (option == "--crc8") std::printf("%02x\n", fw::crc8Ld08(bytes.data(), bytes.size()));
    else std::printf("%04x\n", fw::crc16CcittFalse(bytes.data(), bytes.size()));
    return 0;
  }
  if (option == "--hmac" && argc == 4) {
    std::vector<std::uint8_t> message;
    if (!fromHex(argv[2], bytes) || !fromHex(argv[3], message)) return usage("expected hex");
    std::uint8_t mac[fw::kSha256Bytes];
    fw::hmacSha256(bytes.data(), bytes.size(), message.data(), message.size(), mac);
    printHex(mac, sizeof(mac));
    return 0;
  }
  if (option == "--sign" && argc == 6) {
    if (!fromHex(argv[5], bytes)) return usage("expected a hex key");
    const std::uint64_t seq = std::strtoull(argv[2], nullptr, 10);
    const fw::Command command{std::atoi(argv[3]), std::atoi(argv[4])};
    char out[fw::kMaxDatagramBytes];
    const std::size_t n =
        seq == 0 ? fw::formatPlainDatagram(command, out, sizeof(out))
                 : fw::formatSignedDatagram(seq, command, bytes.data(), bytes.size(), out,
                                            sizeof(out));
    std::printf("%.*s\n", static_cast<int>(n), out);
    return 0;
  }
  if (option == "--parse-line" && argc == 3) {
    fw::Command command{};
    if (fw::parseCommandLine(argv[2], std::strlen(argv[2]), command)) {
      std::printf("%d,%d\n", command.throttle_us, command.steering_us);
    } else {
      std::printf("reject\n");
    }
    return 0;
  }
  if (option == "--map-voltage" && argc == 3) {
    std::printf("%d\n", fw::mapVoltage(std::atoi(argv[2])));
    return 0;
  }
  return usage(("unknown option or wrong arguments: " + option).c_str());
}
