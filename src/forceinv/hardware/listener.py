"""`TelemetryListener`: receive the car's 86-byte telemetry packets (thesis A.2.1).

A daemon thread reads UDP datagrams, checks and decodes them
(:func:`forceinv.hardware.telemetry.decode`), keeps the latest packet with its host arrival
time and puts every accepted packet in a bounded queue (the oldest is dropped when it is
full).  Nothing here blocks the caller.
"""

from __future__ import annotations

import collections
import threading
from dataclasses import dataclass

from forceinv.hardware._udp import UdpThread, bind_udp
from forceinv.hardware.errors import ProtocolError
from forceinv.hardware.telemetry import PACKET_SIZE, Telemetry, decode

__all__ = ["DEFAULT_PORT", "Received", "TelemetryListener"]

DEFAULT_PORT = 5005


@dataclass(frozen=True)
class Received:
    """One accepted packet and its host arrival time.

    Attributes
    ----------
    telemetry : Telemetry
        The packet.
    arrival_ns : int
        ``time.monotonic_ns()`` when the datagram was read.
    """

    telemetry: Telemetry
    arrival_ns: int


class TelemetryListener:
    """Listen for telemetry on a UDP port.

    Parameters
    ----------
    port : int, optional
        UDP port (0 = an ephemeral port, see :attr:`port`).
    host : str, optional
        Address to bind.
    queue_size : int, optional
        Capacity of the queue; the oldest packet is dropped when it is full.
    callback : callable, optional
        Called as ``callback(received)`` in the listener thread for each accepted packet;
        exceptions it raises are counted in :attr:`callback_errors`, never propagated.

    Attributes
    ----------
    port : int
        The bound port.
    received, crc_failures, malformed, duplicates, gaps, dropped, callback_errors : int
        Counters: accepted packets, CRC mismatches, datagrams of another length, packets
        whose sequence number repeats (or goes back) and are discarded, sequence numbers
        skipped, packets dropped from a full queue, callback exceptions.

    Raises
    ------
    OptionError
        When the port cannot be bound.
    """

    def __init__(self, port: int = DEFAULT_PORT, host: str = "0.0.0.0",
                 queue_size: int = 1024, callback=None):
        self._lock = threading.Lock()
        self._queue: collections.deque = collections.deque(maxlen=int(queue_size))
        self._latest: Received | None = None
        self._last_seq: int | None = None
        self._callback = callback
        self.received = self.crc_failures = self.malformed = 0
        self.duplicates = self.gaps = self.dropped = self.callback_errors = 0
        sock = bind_udp(host, port, "telemetry")
        self.port = sock.getsockname()[1]
        self._thread = UdpThread(sock, self._handle, "TelemetryListener")

    def _handle(self, data: bytes, arrival_ns: int) -> None:
        try:
            telemetry = decode(data)
        except ProtocolError:
            with self._lock:
                if len(data) == PACKET_SIZE:
                    self.crc_failures += 1
                else:
                    self.malformed += 1
            return
        received = Received(telemetry, arrival_ns)
        with self._lock:
            seq = telemetry.seq
            if self._last_seq is not None:
                if seq <= self._last_seq:
                    self.duplicates += 1
                    return
                self.gaps += seq - self._last_seq - 1
            self._last_seq = seq
            self.received += 1
            self._latest = received
            if len(self._queue) == self._queue.maxlen:
                self.dropped += 1
            self._queue.append(received)
        if self._callback is not None:
            try:
                self._callback(received)
            except Exception:  # a user's callback must not stop the listener
                self.callback_errors += 1

    @property
    def latest(self) -> Received | None:
        """The newest accepted packet, or None before the first."""
        with self._lock:
            return self._latest

    def get(self) -> Received | None:
        """The oldest queued packet (removed from the queue), or None when it is empty."""
        with self._lock:
            return self._queue.popleft() if self._queue else None

    def drain(self) -> list[Received]:
        """Every queued packet, oldest first (the queue is emptied)."""
        with self._lock:
            items = list(self._queue)
            self._queue.clear()
            return items

    def counters(self) -> dict:
        """The counters as a dict."""
        with self._lock:
            return {"received": self.received, "crc_failures": self.crc_failures,
                    "malformed": self.malformed, "duplicates": self.duplicates,
                    "gaps": self.gaps, "dropped": self.dropped,
                    "callback_errors": self.callback_errors}

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._thread.close()

    def __enter__(self) -> TelemetryListener:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
