"""`NatNetClient`: rigid-body poses from OptiTrack Motive over NatNet (thesis A.2.4).

Listens on the data port (1511 by default), joining the multicast group
(239.255.42.99 by default) or, with ``multicast=None``, taking unicast datagrams.  A daemon
thread parses frame-of-data messages (:func:`forceinv.hardware.natnet.parse_frame`) and
keeps the latest pose of each rigid body with its host arrival time; the caller only reads
it, never waits.  The client does not talk to the command port: the stream version is set
by the caller (Motive's streaming settings show it).
"""

from __future__ import annotations

import socket
import struct
import threading
from dataclasses import dataclass

from forceinv.errors import OptionError
from forceinv.hardware._udp import UdpThread, bind_udp
from forceinv.hardware.errors import ProtocolError
from forceinv.hardware.natnet import (
    DATA_PORT,
    MESSAGE_FRAME_OF_DATA,
    MULTICAST_ADDRESS,
    RigidBody,
    _check_version,
    parse_frame,
)

__all__ = ["NatNetClient", "Pose"]


@dataclass(frozen=True)
class Pose:
    """The latest pose of one rigid body.

    Attributes
    ----------
    body : RigidBody
        Id, position, quaternion, mean error and tracking flag.
    frame_number : int
        Motive's frame counter of the message.
    arrival_ns : int
        ``time.monotonic_ns()`` when the datagram was read.
    """

    body: RigidBody
    frame_number: int
    arrival_ns: int


class NatNetClient:
    """Receive NatNet frames in a thread.

    Parameters
    ----------
    port : int, optional
        Data port (0 = ephemeral, see :attr:`port`).
    multicast : str or None, optional
        Multicast group to join; None for unicast.
    interface : str, optional
        Local interface address for the multicast join and the bind.
    version : tuple of int, optional
        The server's NatNet version (3.x or 4.x).

    Attributes
    ----------
    port : int
        The bound port.
    frames, malformed, other_messages : int
        Counters: parsed frames, datagrams that failed to parse, messages other than frames
        of data.

    Raises
    ------
    OptionError
        When the socket cannot be bound or the group joined.
    ProtocolError
        For an unsupported version.
    """

    def __init__(self, port: int = DATA_PORT, multicast: str | None = MULTICAST_ADDRESS,
                 interface: str = "0.0.0.0", version=(4, 1)):
        self.version = _check_version(version)
        self._lock = threading.Lock()
        self._poses: dict[int, Pose] = {}
        self.frames = self.malformed = self.other_messages = 0
        self.last_error = ""
        sock = bind_udp(interface if multicast is None else "", port, "NatNet")
        if multicast is not None:
            try:
                group = struct.pack("4s4s", socket.inet_aton(multicast),
                                    socket.inet_aton(interface))
                sock.setsockopt(socket.IPPROTO_IP, socket.IP_ADD_MEMBERSHIP, group)
            except OSError as exc:
                sock.close()
                raise OptionError(f"cannot join NatNet multicast group {multicast} on "
                                  f"{interface}: {exc}") from None
        self.port = sock.getsockname()[1]
        self._thread = UdpThread(sock, self._handle, "NatNetClient")

    def _handle(self, data: bytes, arrival_ns: int) -> None:
        if len(data) >= 2 and int.from_bytes(data[:2], "little") != MESSAGE_FRAME_OF_DATA:
            with self._lock:
                self.other_messages += 1
            return
        try:
            frame = parse_frame(data, self.version)
        except ProtocolError as exc:
            with self._lock:
                self.malformed += 1
                self.last_error = str(exc)
            return
        with self._lock:
            self.frames += 1
            for body in frame.rigid_bodies:
                self._poses[body.id] = Pose(body, frame.frame_number, arrival_ns)

    def pose(self, body_id: int) -> Pose | None:
        """The latest pose of a rigid body, or None if it has not been seen."""
        with self._lock:
            return self._poses.get(int(body_id))

    def poses(self) -> dict[int, Pose]:
        """The latest pose of every rigid body seen, by id."""
        with self._lock:
            return dict(self._poses)

    def close(self) -> None:
        """Stop the thread and close the socket."""
        self._thread.close()

    def __enter__(self) -> NatNetClient:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
