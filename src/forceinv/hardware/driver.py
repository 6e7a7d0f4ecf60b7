"""`SerialCarDriver`: the host end of the command path (thesis A.2.2).

A background thread writes the latest command to the transmitter's USB serial port as
``"<throttle_us>,<steering_us>\\n"`` at ``rate_hz`` (the keep-alive that the transmitter's
200 ms host failsafe expects) and at once whenever a new command is set, so a controller's
command leaves the host without waiting for the next tick.  The driver sends neutral
(1500, 1500) when closed, when its ``with`` block ends (also by an exception) and at
interpreter exit.
"""

from __future__ import annotations

import atexit
import collections
import threading
import time
import weakref
from dataclasses import dataclass

from forceinv.errors import OptionError
from forceinv.hardware.commands import NEUTRAL_US, clamp_us, format_command
from forceinv.hardware.pwm import PwmMap

__all__ = ["SerialCarDriver", "WriteRecord"]


@dataclass(frozen=True)
class WriteRecord:
    """One line written to the port.

    Attributes
    ----------
    set_ns : int
        ``time.monotonic_ns()`` when the command was set.
    write_ns : int
        ``time.monotonic_ns()`` right after the line was written.
    throttle_us, steering_us : int
        The pulse widths written.
    """

    set_ns: int
    write_ns: int
    throttle_us: int
    steering_us: int


def _open_port(port, baudrate: int):
    if not isinstance(port, str):
        return port  # an open serial-like object (write/flush/close)
    try:
        import serial
    except ImportError:
        from forceinv.bench.mcap_export import MissingDependencyError

        raise MissingDependencyError("SerialCarDriver needs pyserial: "
                                     "pip install 'forceinv[hardware]'") from None
    try:
        return serial.serial_for_url(port, baudrate=baudrate, timeout=0, write_timeout=0.5)
    except (serial.SerialException, ValueError) as exc:
        raise OptionError(f"cannot open serial port {port!r}: {exc}") from None


class SerialCarDriver:
    """Drive the car through the transmitter's serial port.

    Parameters
    ----------
    port : str or serial-like
        A device (``/dev/ttyUSB0``), a pyserial URL (``loop://``) or an open object with
        ``write``, ``flush`` and ``close``.
    pwm_map : PwmMap, optional
        Maps :meth:`set`'s steer angle and drive force to pulse widths (default: the
        f1tenth preset's tables).
    rate_hz : float, optional
        Keep-alive rate of the command thread [Hz].
    baudrate : int, optional
        Serial speed [baud].
    history : int, optional
        How many :class:`WriteRecord` entries :attr:`writes` keeps.

    Attributes
    ----------
    port : serial-like
        The open port.
    writes : collections.deque of WriteRecord
        The latest writes, for latency measurement.
    lines_written, write_errors, commands_set : int
        Counters.

    Raises
    ------
    OptionError
        For a rate that is not positive or a port that cannot be opened.
    """

    def __init__(self, port, pwm_map: PwmMap | None = None, rate_hz: float = 100.0,
                 baudrate: int = 115200, history: int = 100_000):
        if not rate_hz > 0:
            raise OptionError(f"rate_hz must be positive, got {rate_hz}")
        self.pwm_map = pwm_map if pwm_map is not None else PwmMap.from_preset("f1tenth")
        self.period = 1.0 / float(rate_hz)
        self.port = _open_port(port, int(baudrate))
        self._lock = threading.Lock()
        self._wake = threading.Event()
        self._stop = threading.Event()
        self._command = (NEUTRAL_US, NEUTRAL_US, time.monotonic_ns())
        self._fresh = False
        self.writes: collections.deque = collections.deque(maxlen=int(history))
        self.lines_written = 0
        self.write_errors = 0
        self.commands_set = 0
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="SerialCarDriver",
                                        daemon=True)
        self._thread.start()
        atexit.register(_close_at_exit, weakref.ref(self))

    def set_us(self, throttle_us: float, steering_us: float) -> None:
        """Command pulse widths [us] (rounded, clamped to [1000, 2000]); never blocks."""
        command = (clamp_us(throttle_us), clamp_us(steering_us), time.monotonic_ns())
        with self._lock:
            self._command = command
            self._fresh = True
            self.commands_set += 1
        self._wake.set()

    def set(self, steer: float, drive_force: float) -> None:
        """Command a road-wheel angle [rad] and a drive force [N] through the PWM map."""
        throttle_us, steering_us = self.pwm_map.to_pulses(steer, drive_force)
        self.set_us(throttle_us, steering_us)

    def neutral(self) -> None:
        """Command neutral (1500, 1500)."""
        self.set_us(NEUTRAL_US, NEUTRAL_US)

    @property
    def command_us(self) -> tuple[int, int]:
        """The latest (throttle_us, steering_us)."""
        with self._lock:
            return self._command[0], self._command[1]

    def _write(self, throttle_us: int, steering_us: int, set_ns: int) -> None:
        try:
            self.port.write(format_command(throttle_us, steering_us))
            self.port.flush()
        except Exception:  # a vanished port must not kill the thread; counted
            self.write_errors += 1
            return
        self.lines_written += 1
        self.writes.append(WriteRecord(set_ns, time.monotonic_ns(), throttle_us,
                                       steering_us))

    def _run(self) -> None:
        next_tick = time.monotonic()
        while not self._stop.is_set():
            timeout = max(0.0, next_tick - time.monotonic())
            self._wake.wait(timeout)
            self._wake.clear()
            if self._stop.is_set():
                break
            with self._lock:
                throttle, steering, set_ns = self._command
                self._fresh = False
            self._write(throttle, steering, set_ns)
            now = time.monotonic()
            next_tick = max(next_tick + self.period, now) if now >= next_tick else now + \
                self.period

    def close(self) -> None:
        """Stop the thread, write neutral once and close the port (idempotent)."""
        if self._closed:
            return
        self._closed = True
        self._stop.set()
        self._wake.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=2.0)
        self._write(NEUTRAL_US, NEUTRAL_US, time.monotonic_ns())
        try:
            self.port.close()
        except Exception:  # closing a vanished port is not an error worth raising here
            pass

    def __enter__(self) -> SerialCarDriver:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _close_at_exit(ref) -> None:
    driver = ref()
    if driver is not None:
        driver.close()
