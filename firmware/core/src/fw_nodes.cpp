#include "fw_nodes.h"

namespace fw {

Transmitter::Transmitter(const TransmitterConfig& config)
    : host_watchdog_(config.host_timeout_ms),
      button_(config.debounce_ms),
      key_(config.key),
      key_length_(config.key == nullptr ? 0 : config.key_length) {}

Transmitter::SerialEvent Transmitter::onSerialByte(char byte, std::uint32_t now_ms) {
  switch (lines_.push(byte)) {
    case LineAssembler::Result::kNone:
      return SerialEvent::kNone;
    case LineAssembler::Result::kOverflow:
      return SerialEvent::kReject;
    case LineAssembler::Result::kLine:
      break;
  }
  Command command{};
  if (!parseCommandLine(lines_.line(), lines_.length(), command)) return SerialEvent::kReject;
  host_command_ = command;
  host_watchdog_.feed(now_ms);
  return SerialEvent::kLine;
}

bool Transmitter::onButton(bool pressed, std::uint32_t now_ms) {
  return button_.update(pressed, now_ms);
}

void Transmitter::onJoystick(int throttle_count, int steering_count) {
  joystick_command_ = Command{mapVoltage(throttle_count), mapVoltage(steering_count)};
}

bool Transmitter::failsafe(std::uint32_t now_ms) {
  const bool expired = host_watchdog_.expired(now_ms);
  return mode() == Mode::kSerial && expired;
}

bool Transmitter::takeFailsafeEntered(std::uint32_t now_ms) {
  const bool now_failsafe = failsafe(now_ms);
  const bool entered = now_failsafe && !was_failsafe_;
  was_failsafe_ = now_failsafe;
  return entered;
}

bool Transmitter::failsafeDeadline(std::uint32_t* deadline_ms) const {
  if (mode() != Mode::kSerial || !host_watchdog_.alive()) return false;
  *deadline_ms = host_watchdog_.deadlineMs();
  return true;
}

Command Transmitter::currentCommand(std::uint32_t now_ms) {
  if (mode() == Mode::kJoystick) return joystick_command_;
  return failsafe(now_ms) ? kNeutralCommand : host_command_;
}

std::size_t Transmitter::nextDatagram(std::uint32_t now_ms, char* out, std::size_t capacity,
                                      Command* sent, std::uint64_t* seq) {
  const Command command = currentCommand(now_ms);
  std::size_t length = 0;
  if (key_length_ > 0) {
    length = formatSignedDatagram(seq_ + 1, command, key_, key_length_, out, capacity);
    if (length > 0) ++seq_;
  } else {
    length = formatPlainDatagram(command, out, capacity);
  }
  if (sent != nullptr) *sent = command;
  if (seq != nullptr) *seq = key_length_ > 0 ? seq_ : 0;
  return length;
}

Receiver::Receiver(const ReceiverConfig& config)
    : verifier_(config.key, config.key == nullptr ? 0 : config.key_length),
      rx_watchdog_(config.rx_timeout_ms),
      arming_(config.brake_ms),
      pwm_period_us_(config.pwm_period_us) {}

RxResult Receiver::onDatagram(const char* data, std::size_t length, std::uint32_t now_ms) {
  const RxResult result = verifier_.verify(data, length);
  if (result.accepted()) {
    command_ = result.command;
    rx_watchdog_.feed(now_ms);
  }
  return result;
}

PwmFrame Receiver::frame(std::uint32_t now_ms) {
  PwmFrame frame{};
  frame.failsafe = rx_watchdog_.expired(now_ms);
  frame.failsafe_entered = frame.failsafe && !was_failsafe_;
  was_failsafe_ = frame.failsafe;
  const Command command = frame.failsafe ? kNeutralCommand : command_;
  frame.throttle_us = arming_.update(command.throttle_us, now_ms);
  frame.steering_us = command.steering_us;
  frame.throttle_duty = pulseToDuty(frame.throttle_us, pwm_period_us_);
  frame.steering_duty = pulseToDuty(frame.steering_us, pwm_period_us_);
  return frame;
}

}  // namespace fw
