"""A UDP receive thread shared by the telemetry listener and the NatNet client."""

from __future__ import annotations

import socket
import threading
import time

from forceinv.errors import OptionError


class UdpThread:
    """Receive datagrams on a bound socket in a daemon thread, calling ``handle(data, ns)``."""

    def __init__(self, sock: socket.socket, handle, name: str):
        self.sock = sock
        self._handle = handle
        self._stop = threading.Event()
        sock.settimeout(0.05)
        self.thread = threading.Thread(target=self._run, name=name, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            except OSError:
                if self._stop.is_set():
                    break
                time.sleep(0.01)
                continue
            self._handle(data, time.monotonic_ns())

    def close(self) -> None:
        self._stop.set()
        if self.thread.is_alive() and threading.current_thread() is not self.thread:
            self.thread.join(timeout=1.0)
        self.sock.close()


def bind_udp(host: str, port: int, what: str) -> socket.socket:
    """A UDP socket bound to (host, port), SO_REUSEADDR set; OptionError when it cannot."""
    if not 0 <= int(port) <= 65535:
        raise OptionError(f"{what} port {port} is outside [0, 65535]")
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind((host, int(port)))
    except OSError as exc:
        sock.close()
        raise OptionError(f"cannot listen for {what} on {host}:{port}: {exc}") from None
    return sock
