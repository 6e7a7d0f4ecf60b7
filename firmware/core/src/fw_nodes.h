// The transmitter and receiver logic, shared by the ESP32 sketches and the host twin. The
// callers own the I/O (serial, UDP, LEDC) and the clock; these classes own every decision.
#pragma once

#include <cstddef>
#include <cstdint>

#include "fw_command.h"
#include "fw_control.h"
#include "fw_datagram.h"
#include "fw_joystick.h"

namespace fw {

// The key is not copied: it must outlive the Transmitter (the sketches keep it in flash).
struct TransmitterConfig {
  std::uint32_t host_timeout_ms = 200;
  const std::uint8_t* key = nullptr;  // nullptr / 0 length: plain datagrams (auth off)
  std::size_t key_length = 0;
  std::uint32_t debounce_ms = 30;
};

// Serial (or joystick) command in, one datagram per send out. In serial mode the host
// watchdog turns the command to neutral once no valid line arrived for host_timeout_ms.
class Transmitter {
 public:
  enum class SerialEvent { kNone, kLine, kReject };

  explicit Transmitter(const TransmitterConfig& config);

  // Feed one byte from the host; kLine: a valid line set the command (hostCommand()),
  // kReject: a line that is not two numbers, or an over-long one, was ignored.
  SerialEvent onSerialByte(char byte, std::uint32_t now_ms);
  const Command& hostCommand() const { return host_command_; }

  // The raw mode-button level (true = pressed); returns true when the mode changed.
  bool onButton(bool pressed, std::uint32_t now_ms);
  Mode mode() const { return button_.mode(); }

  // Joystick mode: the ADC counts of the two axes.
  void onJoystick(int throttle_count, int steering_count);

  // Format the next datagram into out; returns its length (0 if out is too small). The
  // command sent is stored in *sent and, with auth on, the sequence number in *seq.
  std::size_t nextDatagram(std::uint32_t now_ms, char* out, std::size_t capacity,
                           Command* sent = nullptr, std::uint64_t* seq = nullptr);

  // The command that would be sent now.
  Command currentCommand(std::uint32_t now_ms);
  // True in serial mode while the host watchdog has expired.
  bool failsafe(std::uint32_t now_ms);
  // True once per entry into the failsafe (from a live host), polled by the caller.
  bool takeFailsafeEntered(std::uint32_t now_ms);
  // While the host is live (serial mode, fed, not expired): the time its watchdog fires, so
  // the caller can wake then and send the neutral datagram at once instead of at its next
  // send tick. Returns false when no deadline is pending.
  bool failsafeDeadline(std::uint32_t* deadline_ms) const;

  std::uint64_t seq() const { return seq_; }

 private:
  LineAssembler lines_;
  Watchdog host_watchdog_;
  ModeButton button_;
  Command host_command_ = kNeutralCommand;
  Command joystick_command_ = kNeutralCommand;
  const std::uint8_t* key_;
  std::size_t key_length_;
  std::uint64_t seq_ = 0;
  bool was_failsafe_ = true;
};

struct ReceiverConfig {
  std::uint32_t rx_timeout_ms = 100;
  const std::uint8_t* key = nullptr;  // nullptr / 0 length: accept the plain form (auth off)
  std::size_t key_length = 0;
  std::uint32_t brake_ms = 300;
  std::uint32_t pwm_period_us = 20000;
};

struct PwmFrame {
  int throttle_us;             // pulse to output, after reverse arming
  int steering_us;
  std::uint32_t throttle_duty;  // 16-bit LEDC duty
  std::uint32_t steering_duty;
  bool failsafe;               // no valid datagram for rx_timeout_ms
  bool failsafe_entered;       // this frame is the first in failsafe after a live link
};

// Datagrams in, one PWM frame per period out.
class Receiver {
 public:
  explicit Receiver(const ReceiverConfig& config);
  RxResult onDatagram(const char* data, std::size_t length, std::uint32_t now_ms);
  // Compute the PWM frame for now_ms; call once per PWM period.
  PwmFrame frame(std::uint32_t now_ms);
  ReverseArming::State armingState() const { return arming_.state(); }
  const Command& lastCommand() const { return command_; }

 private:
  DatagramVerifier verifier_;
  Watchdog rx_watchdog_;
  ReverseArming arming_;
  std::uint32_t pwm_period_us_;
  Command command_ = kNeutralCommand;
  bool was_failsafe_ = true;
};

}  // namespace fw
