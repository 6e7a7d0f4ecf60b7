// forceinv_twin: the transmitter and the receiver of the car, in one host process, running the
// same core code as the ESP32 sketches (docs/firmware.md, contract item 7).
//
// The transmitter's "USB serial" is a pseudo-terminal whose slave the host opens; it sends one
// datagram per send period to the receiver on UDP 127.0.0.1:<rx-port>. The receiver computes
// one PWM frame per PWM period and reports the pulse widths it would drive as UDP datagrams
// "<t>,<throttle_us>,<steering_us>" to pwm-host:pwm-port and in a CSV log. Times are
// CLOCK_MONOTONIC seconds (the clock Python's time.monotonic() reads on Linux).
#include <arpa/inet.h>
#include <fcntl.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <termios.h>
#include <time.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <vector>

#include "forceinv_core.h"

namespace {

const char kUsage[] =
    "usage: forceinv_twin [--key FILE | --no-auth] [--rx-port N] [--pwm-port N] "
    "[--pwm-host 127.0.0.1] [--log FILE] [--host-timeout-ms 200] [--rx-timeout-ms 100] "
    "[--send-hz 100] [--pwm-hz 50] [--duration S] [--drop-every N]";

struct Options {
  std::string key_file;
  bool no_auth = false;
  long rx_port = 0;
  long pwm_port = 0;  // 0: no PWM datagrams
  std::string pwm_host = "127.0.0.1";
  std::string log_file;
  long host_timeout_ms = 200;
  long rx_timeout_ms = 100;
  double send_hz = 100.0;
  double pwm_hz = 50.0;
  double duration_s = 0.0;  // 0: until SIGTERM/SIGINT
  long drop_every = 0;
};

[[noreturn]] void fatal(const std::string& message, int status = 2) {
  std::fprintf(stderr, "forceinv_twin: error: %s\n", message.c_str());
  std::exit(status);
}

long parseLong(const std::string& name, const std::string& text, long lo, long hi) {
  char* end = nullptr;
  errno = 0;
  const long value = std::strtol(text.c_str(), &end, 10);
  if (text.empty() || *end != '\0' || errno != 0 || value < lo || value > hi) {
    fatal(name + " expects an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) +
          "], got '" + text + "'");
  }
  return value;
}

double parseDouble(const std::string& name, const std::string& text, double lo, double hi) {
  char* end = nullptr;
  const double value = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(value) || value < lo || value > hi) {
    char range[64];
    std::snprintf(range, sizeof(range), "[%g, %g]", lo, hi);
    fatal(name + " expects a number in " + range + ", got '" + text + "'");
  }
  return value;
}

Options parseOptions(int argc, char** argv) {
  Options options;
  bool key_given = false;
  for (int i = 1; i < argc; ++i) {
    std::string name = argv[i];
    std::string value;
    bool has_value = false;
    const std::size_t equals = name.find('=');
    if (name.rfind("--", 0) == 0 && equals != std::string::npos) {
      value = name.substr(equals + 1);
      name = name.substr(0, equals);
      has_value = true;
    }
    if (name == "--help" || name == "-h") {
      std::printf("%s\n", kUsage);
      std::exit(0);
    }
    if (name == "--no-auth") {
      if (has_value) fatal("--no-auth takes no value");
      options.no_auth = true;
      continue;
    }
    static const char* const kValued[] = {
        "--key",           "--rx-port", "--pwm-port", "--pwm-host", "--log", "--host-timeout-ms",
        "--rx-timeout-ms", "--send-hz", "--pwm-hz",   "--duration", "--drop-every"};
    bool known = false;
    for (const char* option : kValued) known = known || name == option;
    if (!known) fatal("unknown option '" + name + "' (" + kUsage + ")");
    if (!has_value) {
      if (i + 1 >= argc) fatal(name + " needs a value");
      value = argv[++i];
    }
    if (name == "--key") {
      options.key_file = value;
      key_given = true;
    } else if (name == "--rx-port") {
      options.rx_port = parseLong(name, value, 0, 65535);
    } else if (name == "--pwm-port") {
      options.pwm_port = parseLong(name, value, 0, 65535);
    } else if (name == "--pwm-host") {
      options.pwm_host = value;
    } else if (name == "--log") {
      options.log_file = value;
    } else if (name == "--host-timeout-ms") {
      options.host_timeout_ms = parseLong(name, value, 1, 600000);
    } else if (name == "--rx-timeout-ms") {
      options.rx_timeout_ms = parseLong(name, value, 1, 600000);
    } else if (name == "--send-hz") {
      options.send_hz = parseDouble(name, value, 0.1, 2000.0);
    } else if (name == "--pwm-hz") {
      options.pwm_hz = parseDouble(name, value, 1.0, 500.0);
    } else if (name == "--duration") {
      options.duration_s = parseDouble(name, value, 0.0, 1e7);
    } else if (name == "--drop-every") {
      options.drop_every = parseLong(name, value, 0, 1000000000L);
    }
  }
  if (key_given && options.no_auth) fatal("--key and --no-auth exclude each other");
  return options;
}

// The key file's raw bytes, one trailing "\n" or "\r\n" stripped (contract item 2).
std::vector<std::uint8_t> loadKey(const std::string& path) {
  FILE* file = std::fopen(path.c_str(), "rb");
  if (file == nullptr) fatal("cannot read the key file '" + path + "': " + std::strerror(errno));
  std::vector<std::uint8_t> key;
  std::uint8_t chunk[4096];
  std::size_t n;
  while ((n = std::fread(chunk, 1, sizeof(chunk), file)) > 0) key.insert(key.end(), chunk, chunk + n);
  std::fclose(file);
  if (!key.empty() && key.back() == '\n') {
    key.pop_back();
    if (!key.empty() && key.back() == '\r') key.pop_back();
  }
  if (key.empty()) fatal("the key file '" + path + "' is empty");
  return key;
}

// Without --key and --no-auth, authentication is on with a fresh random key: the host never
// needs the key, only the two nodes share it.
std::vector<std::uint8_t> randomKey() {
  std::vector<std::uint8_t> key(32);
  FILE* file = std::fopen("/dev/urandom", "rb");
  if (file == nullptr || std::fread(key.data(), 1, key.size(), file) != key.size()) {
    fatal("cannot read /dev/urandom for a random key (pass --key FILE or --no-auth)", 1);
  }
  std::fclose(file);
  return key;
}

std::int64_t monotonicNs() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);
  return static_cast<std::int64_t>(now.tv_sec) * 1000000000LL + now.tv_nsec;
}

// The core's millisecond clock: wraps at 2^32 like Arduino's millis().
std::uint32_t coreMs(std::int64_t ns) { return static_cast<std::uint32_t>(ns / 1000000LL); }

std::string seconds(std::int64_t ns) {
  char text[40];
  std::snprintf(text, sizeof(text), "%lld.%06lld", static_cast<long long>(ns / 1000000000LL),
                static_cast<long long>((ns % 1000000000LL) / 1000LL));
  return text;
}

volatile sig_atomic_t g_stop = 0;
int g_signal_pipe[2] = {-1, -1};

void onSignal(int) {
  g_stop = 1;
  const char byte = 1;
  const ssize_t ignored = write(g_signal_pipe[1], &byte, 1);
  (void)ignored;
}

void setNonBlocking(int fd) {
  const int flags = fcntl(fd, F_GETFL, 0);
  fcntl(fd, F_SETFL, flags | O_NONBLOCK);
}

class Log {
 public:
  explicit Log(const std::string& path) {
    if (path.empty()) return;
    file_ = std::fopen(path.c_str(), "w");
    if (file_ == nullptr) fatal("cannot write the log '" + path + "': " + std::strerror(errno));
    std::fputs("t,event,a,b,c\n", file_);
  }
  ~Log() { close(); }
  void event(std::int64_t ns, const char* name, const std::string& a = "",
             const std::string& b = "", const std::string& c = "") {
    if (file_ == nullptr) return;
    std::fprintf(file_, "%s,%s,%s,%s,%s\n", seconds(ns).c_str(), name, a.c_str(), b.c_str(),
                 c.c_str());
  }
  void flushEvery(std::int64_t ns, std::int64_t period_ns) {
    if (file_ != nullptr && ns - last_flush_ns_ >= period_ns) {
      std::fflush(file_);
      last_flush_ns_ = ns;
    }
  }
  void close() {
    if (file_ != nullptr) {
      std::fclose(file_);
      file_ = nullptr;
    }
  }

 private:
  FILE* file_ = nullptr;
  std::int64_t last_flush_ns_ = 0;
};

// The pty master, its slave path, and a slave descriptor the twin keeps open so the master
// never sees a hang-up when the host closes (or dies with) its end.
struct Pty {
  int master = -1;
  int slave_keep = -1;
  std::string slave_path;
};

Pty openPty() {
  Pty pty;
  pty.master = posix_openpt(O_RDWR | O_NOCTTY);
  if (pty.master < 0 || grantpt(pty.master) != 0 || unlockpt(pty.master) != 0) {
    fatal(std::string("cannot open a pseudo-terminal: ") + std::strerror(errno), 1);
  }
  const char* name = ptsname(pty.master);
  if (name == nullptr) fatal("ptsname failed", 1);
  pty.slave_path = name;
  pty.slave_keep = open(name, O_RDWR | O_NOCTTY);
  if (pty.slave_keep < 0) fatal("cannot open the pty slave " + pty.slave_path, 1);
  termios mode{};
  if (tcgetattr(pty.slave_keep, &mode) == 0) {
    cfmakeraw(&mode);  // bytes through unchanged: no echo, no line editing, no CR/LF mapping
    cfsetispeed(&mode, B115200);
    cfsetospeed(&mode, B115200);
    tcsetattr(pty.slave_keep, TCSANOW, &mode);
  }
  setNonBlocking(pty.master);
  return pty;
}

int udpSocket() {
  const int fd = socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) fatal(std::string("cannot open a UDP socket: ") + std::strerror(errno), 1);
  setNonBlocking(fd);
  return fd;
}

sockaddr_in loopback(std::uint16_t port) {
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(port);
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  return address;
}

sockaddr_in resolve(const std::string& host, long port) {
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* found = nullptr;
  if (getaddrinfo(host.c_str(), nullptr, &hints, &found) != 0 || found == nullptr) {
    fatal("cannot resolve --pwm-host '" + host + "'");
  }
  sockaddr_in address{};
  std::memcpy(&address, found->ai_addr, sizeof(address));
  freeaddrinfo(found);
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  return address;
}

std::int64_t periodNs(double hz) { return static_cast<std::int64_t>(std::llround(1e9 / hz)); }

// Advance a periodic deadline; after a stall it restarts from now instead of bursting.
void advance(std::int64_t& deadline, std::int64_t period, std::int64_t now) {
  deadline += period;
  if (deadline <= now) deadline = now + period;
}

}  // namespace

int main(int argc, char** argv) {
  const Options options = parseOptions(argc, argv);
  std::vector<std::uint8_t> key;
  if (!options.no_auth) key = options.key_file.empty() ? randomKey() : loadKey(options.key_file);

  Log log(options.log_file);

  fw::TransmitterConfig tx_config;
  tx_config.host_timeout_ms = static_cast<std::uint32_t>(options.host_timeout_ms);
  tx_config.key = key.empty() ? nullptr : key.data();
  tx_config.key_length = key.size();
  fw::Transmitter transmitter(tx_config);

  fw::ReceiverConfig rx_config;
  rx_config.rx_timeout_ms = static_cast<std::uint32_t>(options.rx_timeout_ms);
  rx_config.key = tx_config.key;
  rx_config.key_length = key.size();
  rx_config.pwm_period_us = static_cast<std::uint32_t>(std::llround(1e6 / options.pwm_hz));
  fw::Receiver receiver(rx_config);

  if (pipe(g_signal_pipe) != 0) fatal("pipe failed", 1);
  setNonBlocking(g_signal_pipe[0]);
  setNonBlocking(g_signal_pipe[1]);
  struct sigaction action {};
  action.sa_handler = onSignal;
  sigemptyset(&action.sa_mask);
  sigaction(SIGTERM, &action, nullptr);
  sigaction(SIGINT, &action, nullptr);
  signal(SIGPIPE, SIG_IGN);

  const Pty pty = openPty();

  const int rx_fd = udpSocket();
  const int receive_buffer = 1 << 20;  // room for bursts while the process is not scheduled
  setsockopt(rx_fd, SOL_SOCKET, SO_RCVBUF, &receive_buffer, sizeof(receive_buffer));
  sockaddr_in rx_address = loopback(static_cast<std::uint16_t>(options.rx_port));
  if (bind(rx_fd, reinterpret_cast<sockaddr*>(&rx_address), sizeof(rx_address)) != 0) {
    fatal("cannot bind UDP 127.0.0.1:" + std::to_string(options.rx_port) + ": " +
              std::strerror(errno),
          1);
  }
  socklen_t length = sizeof(rx_address);
  getsockname(rx_fd, reinterpret_cast<sockaddr*>(&rx_address), &length);
  const int tx_fd = udpSocket();
  const int pwm_fd = options.pwm_port > 0 ? udpSocket() : -1;
  const sockaddr_in pwm_address =
      options.pwm_port > 0 ? resolve(options.pwm_host, options.pwm_port) : sockaddr_in{};

  std::printf("serial %s\nudp %u\nready\n", pty.slave_path.c_str(),
              static_cast<unsigned>(ntohs(rx_address.sin_port)));
  std::fflush(stdout);

  const std::int64_t send_period = periodNs(options.send_hz);
  const std::int64_t pwm_period = periodNs(options.pwm_hz);
  const std::int64_t start = monotonicNs();
  const std::int64_t end =
      options.duration_s > 0 ? start + static_cast<std::int64_t>(options.duration_s * 1e9) : 0;
  std::int64_t next_send = start;
  std::int64_t next_pwm = start;
  std::uint64_t datagrams_formed = 0;

  while (!g_stop) {
    std::int64_t now = monotonicNs();
    std::int64_t wake = next_send < next_pwm ? next_send : next_pwm;
    std::uint32_t failsafe_ms = 0;
    if (transmitter.failsafeDeadline(&failsafe_ms)) {  // wake when the host watchdog fires
      // milliseconds left, modulo 2^32 like the core's clock
      const std::int32_t left_ms = static_cast<std::int32_t>(failsafe_ms - coreMs(now));
      const std::int64_t failsafe_ns = (now / 1000000LL + (left_ms > 0 ? left_ms : 0)) * 1000000LL;
      if (failsafe_ns < wake) wake = failsafe_ns;
    }
    if (end != 0 && end < wake) wake = end;
    const int timeout_ms = wake <= now ? 0 : static_cast<int>((wake - now + 999999) / 1000000);
    pollfd fds[3] = {{pty.master, POLLIN, 0}, {rx_fd, POLLIN, 0}, {g_signal_pipe[0], POLLIN, 0}};
    const int ready = poll(fds, 3, timeout_ms);
    if (ready < 0 && errno != EINTR) fatal(std::string("poll: ") + std::strerror(errno), 1);
    now = monotonicNs();
    if (g_stop) break;

    if (ready > 0 && (fds[0].revents & POLLIN)) {
      char bytes[512];
      const ssize_t n = read(pty.master, bytes, sizeof(bytes));
      for (ssize_t i = 0; i < n; ++i) {
        switch (transmitter.onSerialByte(bytes[i], coreMs(now))) {
          case fw::Transmitter::SerialEvent::kLine:
            log.event(now, "serial_line", std::to_string(transmitter.hostCommand().throttle_us),
                      std::to_string(transmitter.hostCommand().steering_us));
            break;
          case fw::Transmitter::SerialEvent::kReject:
            log.event(now, "serial_reject");
            break;
          case fw::Transmitter::SerialEvent::kNone:
            break;
        }
      }
    }
    if (ready > 0 && (fds[1].revents & POLLIN)) {
      char datagram[512];
      for (int burst = 0; burst < 256; ++burst) {
        const ssize_t n = recv(rx_fd, datagram, sizeof(datagram), 0);
        if (n < 0) break;
        const fw::RxResult result =
            receiver.onDatagram(datagram, static_cast<std::size_t>(n), coreMs(now));
        if (result.accepted()) {
          log.event(now, "rx_accept", key.empty() ? "" : std::to_string(result.seq),
                    std::to_string(result.command.throttle_us),
                    std::to_string(result.command.steering_us));
        } else {
          log.event(now, "rx_reject", fw::rejectName(result.reject));
        }
      }
    }

    // The failsafe's neutral leaves at once when the host watchdog fires, not at the next tick.
    const bool failsafe_entered = transmitter.takeFailsafeEntered(coreMs(now));
    if (failsafe_entered) log.event(now, "tx_failsafe");
    if (failsafe_entered || now >= next_send) {
      char datagram[fw::kMaxDatagramBytes];
      fw::Command sent{};
      std::uint64_t seq = 0;
      const std::size_t n =
          transmitter.nextDatagram(coreMs(now), datagram, sizeof(datagram), &sent, &seq);
      ++datagrams_formed;
      const bool dropped = options.drop_every > 0 &&
                           datagrams_formed % static_cast<std::uint64_t>(options.drop_every) == 0;
      if (n > 0 && !dropped) {
        sendto(tx_fd, datagram, n, 0, reinterpret_cast<const sockaddr*>(&rx_address),
               sizeof(rx_address));
        log.event(now, "tx_send", key.empty() ? "" : std::to_string(seq),
                  std::to_string(sent.throttle_us), std::to_string(sent.steering_us));
      }
      if (failsafe_entered) {
        next_send = now + send_period;
      } else {
        advance(next_send, send_period, now);
      }
    }
    if (now >= next_pwm) {
      const fw::PwmFrame frame = receiver.frame(coreMs(now));
      if (frame.failsafe_entered) log.event(now, "rx_failsafe");
      log.event(now, "pwm", std::to_string(frame.throttle_us), std::to_string(frame.steering_us),
                std::to_string(frame.throttle_duty));
      if (pwm_fd >= 0) {
        const std::string text = seconds(now) + "," + std::to_string(frame.throttle_us) + "," +
                                 std::to_string(frame.steering_us);
        sendto(pwm_fd, text.data(), text.size(), 0,
               reinterpret_cast<const sockaddr*>(&pwm_address), sizeof(pwm_address));
      }
      advance(next_pwm, pwm_period, now);
    }
    log.flushEvery(now, 200000000LL);
    if (end != 0 && now >= end) break;
  }
  log.close();
  return 0;
}
