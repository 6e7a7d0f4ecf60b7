"""Software in the loop: the firmware twin plus the MuJoCo car, on the real protocols.

Two halves run on one machine (``docs/twin.md`` has the diagram):

* :class:`FirmwareTwin` starts the C++ ``forceinv_twin`` executable (the transmitter and
  receiver cores of ``firmware/``): the host writes ``"<throttle_us>,<steering_us>\\n"``
  lines to its pseudo-terminal, its transmitter sends (authenticated) UDP datagrams to its
  receiver, and the receiver sends the pulse widths it drives, 50 times a second, as
  ``"<t>,<throttle_us>,<steering_us>"`` datagrams to the simulator.
* :class:`Simulator` steps the MuJoCo car in real time (wall-clock paced, one plant step per
  ``dt``).  An :class:`Esc` model turns each received pulse pair into a
  :class:`~forceinv.interfaces.Command` through the preset's :class:`PwmMap`; the simulator
  sends 86-byte telemetry packets (from the simulated IMUs, or synthesised from the plant
  state when the sensors are off) to the host's telemetry port and NatNet frames of the
  car's true pose ("motion capture") to the host's NatNet data port, both on loopback, and,
  with the LiDAR, LD08 packets through a second pseudo-terminal.

The twin verifies the host's bytes, timing logic and failsafes; it does not verify radio
links, a real ESC, real IMU noise or an ESP32's timing (``docs/twin.md``).
"""

from __future__ import annotations

import math
import os
import secrets
import select
import shutil
import signal
import socket
import subprocess
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError
from forceinv.hardware import natnet, telemetry
from forceinv.hardware.commands import NEUTRAL_US
from forceinv.hardware.pwm import PwmMap
from forceinv.interfaces import Command, Observation

__all__ = ["Esc", "FirmwareTwin", "GRAVITY", "LD08_CONFIDENCE", "NEUTRAL_BAND_US", "Simulator",
           "TwinLogRow", "failsafe_delays", "ld08_packets", "read_twin_log", "synthesised_imu",
           "twin_executable", "write_key"]

GRAVITY = 9.81
"""[m/s^2] Gravity of the synthesised accelerometer readings."""
NEUTRAL_BAND_US = 20
"""[us] Half width of the ESC's neutral band around 1500 us (contract item 4)."""
STARTUP_TIMEOUT_S = 15.0


def repository_root() -> Path:
    """The source checkout holding ``firmware/`` and ``build/`` (this file's repository)."""
    return Path(__file__).resolve().parents[3]


def twin_executable(root: Path | None = None, build: bool = True) -> Path:
    """The ``forceinv_twin`` executable under ``ROOT/build/firmware``, built when missing.

    Parameters
    ----------
    root : pathlib.Path, optional
        The checkout (default: this package's repository).
    build : bool, optional
        Build it with the Makefile's ``firmware`` commands when it is missing and cmake and
        a C++ compiler exist.

    Returns
    -------
    pathlib.Path
        The executable.

    Raises
    ------
    MissingDependencyError
        When it is missing and cannot be built here (the message names ``make firmware``).
    """
    from forceinv.bench.mcap_export import MissingDependencyError

    root = repository_root() if root is None else Path(root)
    exe = root / "build" / "firmware" / "forceinv_twin"
    if exe.is_file() and os.access(exe, os.X_OK):
        return exe
    can_build = (build and (root / "firmware" / "CMakeLists.txt").is_file()
                 and shutil.which("cmake") is not None
                 and (shutil.which("g++") or shutil.which("c++")))
    if not can_build:
        raise MissingDependencyError(
            f"the firmware twin {exe} is missing: build it with 'make firmware' in the "
            "repository (needs cmake and a C++17 compiler)")
    steps = [["cmake", "-S", str(root / "firmware"), "-B", str(root / "build" / "firmware"),
              "-DCMAKE_BUILD_TYPE=Release"],
             ["cmake", "--build", str(root / "build" / "firmware"), "-j2"]]
    for step in steps:
        done = subprocess.run(step, capture_output=True, text=True)
        if done.returncode != 0:
            tail = (done.stderr or done.stdout).strip().splitlines()[-1:] or ["(no output)"]
            raise MissingDependencyError(f"building the firmware twin failed ({' '.join(step)}: "
                                         f"{tail[0]}); run 'make firmware' to see why")
    return exe


def write_key(folder) -> Path:
    """A fresh random key file (64 hex digits, mode 0600) in ``folder``; its path."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "twin.key"
    if path.exists():
        path.unlink()
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w") as handle:
        handle.write(secrets.token_hex(32) + "\n")
    return path


class FirmwareTwin:
    """The ``forceinv_twin`` process: transmitter on a pty, receiver on loopback UDP.

    Parameters
    ----------
    folder : str or pathlib.Path
        Session folder: the key file and the event log ``twin_log.csv`` go here.
    pwm_port : int
        UDP port on 127.0.0.1 that receives the receiver's pulse widths (the simulator's).
    auth : bool, optional
        Authenticated datagrams with a fresh random key (default) or the plain form.
    host_timeout_ms, rx_timeout_ms : int, optional
        The transmitter's and the receiver's failsafe timeouts.
    executable : pathlib.Path, optional
        The twin (default :func:`twin_executable`).

    Attributes
    ----------
    serial_path : str
        The pty slave the host opens (its "USB serial port").
    rx_port : int
        The receiver's UDP port.
    log_path : pathlib.Path
        The twin's event log (CSV, ``t,event,a,b,c``).
    key_path : pathlib.Path or None
        The key file (None without authentication).

    Raises
    ------
    MissingDependencyError
        When the executable is missing and cannot be built.
    OptionError
        When the twin does not start (its stderr is in the message).
    """

    def __init__(self, folder, pwm_port: int, auth: bool = True, host_timeout_ms: int = 200,
                 rx_timeout_ms: int = 100, executable: Path | None = None):
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        exe = twin_executable() if executable is None else Path(executable)
        self.log_path = folder / "twin_log.csv"
        self.key_path = write_key(folder) if auth else None
        command = [str(exe), *(["--key", str(self.key_path)] if auth else ["--no-auth"]),
                   "--rx-port", "0", "--pwm-port", str(int(pwm_port)),
                   "--pwm-host", "127.0.0.1", "--log", str(self.log_path),
                   "--host-timeout-ms", str(int(host_timeout_ms)),
                   "--rx-timeout-ms", str(int(rx_timeout_ms))]
        self.process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                        bufsize=0)
        try:
            lines = [self._read_line() for _ in range(3)]
        except OptionError:
            self.close()
            raise
        if not (lines[0].startswith("serial ") and lines[1].startswith("udp ")
                and lines[2] == "ready"):
            self.close()
            raise OptionError(f"the firmware twin printed {lines!r}, expected serial/udp/ready")
        self.serial_path = lines[0].split(" ", 1)[1]
        self.rx_port = int(lines[1].split()[1])

    def _read_line(self) -> str:
        ready, _, _ = select.select([self.process.stdout], [], [], STARTUP_TIMEOUT_S)
        line = self.process.stdout.readline().decode(errors="replace").strip() if ready else ""
        if not line:
            self.process.kill()
            error = self.process.stderr.read().decode(errors="replace").strip()
            raise OptionError(f"the firmware twin did not start: {error or 'no output'}")
        return line

    def stop(self) -> int:
        """SIGTERM (the twin flushes its log and exits 0); returns the exit status."""
        if self.process.poll() is None:
            self.process.send_signal(signal.SIGTERM)
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait(timeout=10)
        return self.process.returncode

    def close(self) -> None:
        """Stop the process (if running) and close its pipes."""
        self.stop()
        for pipe in (self.process.stdout, self.process.stderr):
            if pipe is not None:
                pipe.close()

    def __enter__(self) -> FirmwareTwin:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass(frozen=True)
class TwinLogRow:
    """One row of the twin's event log (``t`` in ``time.monotonic()`` seconds)."""

    t: float
    event: str
    a: str
    b: str
    c: str


def read_twin_log(path) -> list[TwinLogRow]:
    """The rows of a twin event log (CSV with header ``t,event,a,b,c``).

    Raises
    ------
    OptionError
        When the file is not a twin log.
    """
    lines = Path(path).read_text().splitlines()
    if not lines or lines[0] != "t,event,a,b,c":
        raise OptionError(f"{path} is not a forceinv_twin log (header t,event,a,b,c)")
    rows = []
    for line in lines[1:]:
        parts = line.split(",")
        if len(parts) != 5:
            continue  # a line cut by a kill: ignored
        rows.append(TwinLogRow(float(parts[0]), *parts[1:]))
    return rows


def failsafe_delays(rows, after: float | None = None) -> dict:
    """How the twin reacted after the host's last valid line.

    Parameters
    ----------
    rows : list of TwinLogRow
        The twin's log.
    after : float, optional
        Only host lines before this time count (default: all).

    Returns
    -------
    dict
        ``last_host_line`` [s], ``tx_neutral_s`` (first neutral datagram sent after it,
        relative to it), ``pwm_neutral_s`` (first neutral PWM frame after it, relative),
        ``tx_failsafe_events`` and ``rx_failsafe_events`` (counts in the whole log); NaN
        where an event did not happen.
    """
    lines = [r.t for r in rows if r.event == "serial_line" and (after is None or r.t <= after)]
    result = {"last_host_line": math.nan, "tx_neutral_s": math.nan, "pwm_neutral_s": math.nan,
              "tx_failsafe_events": sum(r.event == "tx_failsafe" for r in rows),
              "rx_failsafe_events": sum(r.event == "rx_failsafe" for r in rows)}
    if not lines:
        return result
    last = max(lines)
    result["last_host_line"] = last
    neutral = str(NEUTRAL_US)
    sends = [r.t for r in rows if r.event == "tx_send" and r.t > last
             and (r.b, r.c) == (neutral, neutral)]
    pwm = [r.t for r in rows if r.event == "pwm" and r.t > last
           and (r.a, r.b) == (neutral, neutral)]
    if sends:
        result["tx_neutral_s"] = sends[0] - last
    if pwm:
        result["pwm_neutral_s"] = pwm[0] - last
    return result


class Esc:
    """A hobby ESC and servo behind the receiver's pulses: pulse widths -> :class:`Command`.

    Above 1500 us the throttle table of the :class:`PwmMap` gives the drive force (the
    table, a calibration of this ESC, holds its soft start near neutral); from 1480 to
    1500 us (the lower half of the 1500 +- 20 us neutral band) the motor is off, and so is
    it up to 1520 us while reverse is armed.  Below the band the ESC brakes until it has seen
    a neutral pulse after the brake (the receiver's arming sequence: brake pulse, one
    neutral frame, then the reverse command), then reverses with the table's (negative)
    force; a forward pulse disarms reverse again.  While braking, the table's force at the
    pulse (negative) is the service brake's force: ``brake = -force / brake_force_max``.

    Parameters
    ----------
    pwm_map : PwmMap
        The car's tables.
    brake_force_max : float
        [N] The car's service-brake force at ``brake = 1``.

    Raises
    ------
    OptionError
        When ``brake_force_max`` is not positive.
    """

    def __init__(self, pwm_map: PwmMap, brake_force_max: float):
        if not (math.isfinite(brake_force_max) and brake_force_max > 0):
            raise OptionError(f"brake_force_max must be positive, got {brake_force_max!r}")
        self.pwm_map = pwm_map
        self.brake_force_max = float(brake_force_max)
        self.reverse_armed = False
        self._braked = False

    def command(self, throttle_us: float, steering_us: float) -> Command:
        """The command of one PWM frame (updates the arming state)."""
        steer, force = self.pwm_map.to_command(throttle_us, steering_us)
        low, high = NEUTRAL_US - NEUTRAL_BAND_US, NEUTRAL_US + NEUTRAL_BAND_US
        if throttle_us > high or (throttle_us > NEUTRAL_US and not self.reverse_armed):
            self.reverse_armed = self._braked = False
            return Command(float(steer), max(0.0, float(force)))
        if throttle_us >= low:
            if self._braked:
                self.reverse_armed = True
            return Command(float(steer), 0.0)
        if self.reverse_armed:
            return Command(float(steer), float(force))
        self._braked = True
        brake = min(1.0, max(0.0, -float(force) / self.brake_force_max))
        return Command(float(steer), 0.0, brake=brake)


def _rotation(quat_wxyz) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
    ])


def _chassis(plant):
    """(position, quaternion wxyz, world linear velocity, body angular velocity) of the car."""
    d, qa, qv = plant.data, plant._free_qpos, plant._free_qvel
    return (np.array(d.qpos[qa:qa + 3]), np.array(d.qpos[qa + 3:qa + 7]),
            np.array(d.qvel[qv:qv + 3]), np.array(d.qvel[qv + 3:qv + 6]))


def synthesised_imu(quat_wxyz, velocity_world, previous_velocity_world, dt: float,
                    angular_velocity_body) -> tuple[np.ndarray, np.ndarray]:
    """Accelerometer and gyroscope readings of an ideal IMU at the CG, from the car's state.

    Specific force = body acceleration - gravity, in the body axes (``+9.81`` on z at rest);
    the acceleration is the finite difference of the world-frame velocity over ``dt``.  The
    gyroscope reads the body angular velocity.

    Parameters
    ----------
    quat_wxyz : array_like
        (4,) chassis orientation (w, x, y, z).
    velocity_world, previous_velocity_world : array_like
        (3,) CG velocity now and ``dt`` earlier [m/s], world frame.
    dt : float
        [s] Time between the two velocities.
    angular_velocity_body : array_like
        (3,) [rad/s] in the body axes.

    Returns
    -------
    tuple of numpy.ndarray
        (accel [m/s^2], gyro [rad/s]), each (3,).
    """
    rotation = _rotation(np.asarray(quat_wxyz, float))
    accel_world = (np.asarray(velocity_world, float)
                   - np.asarray(previous_velocity_world, float)) / dt
    specific = rotation.T @ (accel_world + np.array([0.0, 0.0, GRAVITY]))
    return specific, np.asarray(angular_velocity_body, float).copy()


LD08_CONFIDENCE = 200
"""Confidence byte of a valid simulated LD08 return (invalid returns: distance 0,
confidence 0)."""


def ld08_packets(raw_angles, raw_ranges, rate_hz: float, time_s: float) -> list[bytes]:
    """A LiDAR revolution as LD08 packets (12 points each, in emission order).

    Parameters
    ----------
    raw_angles : array_like
        [rad] Clockwise from the sensor's forward mark, in [0, 2 pi) (the LD08's own
        convention, :attr:`forceinv.plants.mujoco.lidar.LidarScan.raw_angles`).
    raw_ranges : array_like
        [m] Range of each beam; NaN for no return.
    rate_hz : float
        Revolutions per second (the packets' speed field is ``360 * rate_hz`` deg/s).
    time_s : float
        [s] Time of the revolution (the time stamp field, in ms modulo 65536).

    Returns
    -------
    list of bytes
        47-byte packets; trailing beams that do not fill a packet are left out.
    """
    from forceinv.hardware.ld08 import POINTS_PER_PACKET, encode_packet

    angles = np.degrees(np.asarray(raw_angles, float))
    ranges = np.asarray(raw_ranges, float)
    valid = np.isfinite(ranges)
    distances = np.where(valid, np.clip(np.nan_to_num(ranges) * 1000.0, 0, 65535), 0)
    confidences = np.where(valid, LD08_CONFIDENCE, 0)
    stamp = int(round(time_s * 1000.0))
    packets = []
    for start in range(0, len(angles) - POINTS_PER_PACKET + 1, POINTS_PER_PACKET):
        chunk = slice(start, start + POINTS_PER_PACKET)
        packets.append(encode_packet(360.0 * rate_hz, angles[start] % 360.0,
                                     angles[start + POINTS_PER_PACKET - 1] % 360.0, stamp,
                                     distances[chunk], confidences[chunk]))
    return packets


class _LidarPort:
    """A pseudo-terminal the simulated LD08 writes to (the host opens the slave)."""

    def __init__(self):
        import tty

        self.master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.path = os.ttyname(self._slave)
        os.set_blocking(self.master, False)
        self.dropped = 0

    def write(self, data: bytes) -> None:
        try:
            os.write(self.master, data)
        except (BlockingIOError, OSError):  # nobody reads and the buffer is full: dropped
            self.dropped += 1

    def close(self) -> None:
        for fd in (self.master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass


@dataclass
class SimulatorStats:
    """What a :class:`Simulator` run did (counters and the true trajectory)."""

    steps: int = 0
    telemetry_sent: int = 0
    mocap_sent: int = 0
    lidar_packets: int = 0
    pwm_frames: int = 0
    resyncs: int = 0
    behind_max_s: float = 0.0
    completed: bool = False
    stop_reason: str = ""
    first_motion_time: float = math.nan
    trace: list = field(default_factory=list)  # (sim time, x, y, yaw, speed, cte or nan)


class Simulator:
    """The MuJoCo car stepped in real time, listening to PWM and streaming telemetry/mocap.

    Parameters
    ----------
    telemetry_port : int
        Host UDP port of the telemetry packets (on ``host``).
    natnet_port : int
        Host UDP port of the NatNet frames (loopback unicast to ``host``).
    preset : str, optional
        The car (must have ``[hardware.pwm]`` maps).
    host : str, optional
        Address the packets are sent to.
    sensors : bool, optional
        Telemetry from the simulated IMUs (with their noise model) or, when False,
        synthesised from the plant state (:func:`synthesised_imu`).
    dt : float, optional
        [s] Plant step (real-time paced); the default puts the 100 Hz telemetry and the
        120 Hz mocap frames on whole steps.
    telemetry_hz, mocap_hz : float, optional
        Packet rates.
    body_id : int, optional
        The rigid-body id of the car in the NatNet frames.
    natnet_version : tuple of int, optional
        Version of the NatNet frames.
    start : Observation, optional
        Where the car starts (default: at rest at the origin).
    path : forceinv.paths.Path, optional
        Reference for the true cross-track error and the lap; the run stops when the car
        has driven ``laps`` of it.
    laps : float, optional
        Laps of ``path`` after which the run stops (``math.inf``: never).
    seed : int, optional
        Seed of the sensor noise.
    lidar : bool, optional
        Carry the simulated LD08 and stream its revolutions as LD08 packets through a
        pseudo-terminal (:attr:`lidar_path`); the car then drives in a walled room.
    room : (float, float), optional
        [m] Length and width of that room, centred on the origin.

    Attributes
    ----------
    pwm_port : int
        The bound port receiving the twin's pulse widths.
    lidar_path : str or None
        The LiDAR's pty slave (None without ``lidar``).
    stats : SimulatorStats
        Counters and the true trajectory.
    pulses : tuple of int
        The latest (throttle_us, steering_us) received.

    Raises
    ------
    OptionError
        For a bad rate or step.
    """

    def __init__(self, telemetry_port: int, natnet_port: int, preset: str = "f1tenth",
                 host: str = "127.0.0.1", sensors: bool = True, dt: float = 1.0 / 600.0,
                 telemetry_hz: float = 100.0, mocap_hz: float = 120.0, body_id: int = 1,
                 natnet_version=(4, 1), start: Observation | None = None, path=None,
                 laps: float = 1.0, seed: int | None = 0, lidar: bool = False,
                 room=(8.0, 8.0)):
        from forceinv import params as parameters
        from forceinv.plants.mujoco import MujocoPlant
        from forceinv.plants.mujoco.sensors import ImuConfig, LidarConfig, SensorConfig

        for name, value in (("dt", dt), ("telemetry_hz", telemetry_hz),
                            ("mocap_hz", mocap_hz)):
            if not (math.isfinite(value) and value > 0):
                raise OptionError(f"{name} must be positive, got {value!r}")
        if not laps > 0:
            raise OptionError(f"laps must be positive (inf: never stop on laps), got {laps!r}")
        self.vehicle = parameters.resolve(preset)
        self.pwm_map = PwmMap.from_preset(preset) if not Path(preset).is_file() \
            else PwmMap.from_file(preset)
        self.esc = Esc(self.pwm_map, self.vehicle.brake_force_max)
        self.sensors_on = bool(sensors)
        config = None
        if sensors or lidar:
            config = SensorConfig(imu=ImuConfig(rate=telemetry_hz) if sensors else None,
                                  wheel_speeds=None, lidar=LidarConfig() if lidar else None,
                                  seed=seed)
        self.plant = MujocoPlant(self.vehicle, dt=dt, sensors=config,
                                 arena=("room", *room) if lidar else None)
        self._lidar = _LidarPort() if lidar else None
        self.lidar_path = self._lidar.path if lidar else None
        self.lidar_rate = config.lidar.rate if lidar else None
        self.dt = dt
        self.telemetry_period = 1.0 / telemetry_hz
        self.mocap_period = 1.0 / mocap_hz
        self.body_id = int(body_id)
        self.natnet_version = natnet._check_version(natnet_version)
        self.destination = (host, int(telemetry_port))
        self.natnet_destination = (host, int(natnet_port))
        self.start = start or Observation(0.0, 0.0, 0.0, 0.0, 0.0)
        self.path = path
        self.laps = float(laps)
        self._pwm = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._pwm.bind(("127.0.0.1", 0))
        self._pwm.setblocking(False)
        self.pwm_port = self._pwm.getsockname()[1]
        self._out = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.pulses = (NEUTRAL_US, NEUTRAL_US)
        self.command = Command(0.0, 0.0)
        self.stats = SimulatorStats()
        self._stop = threading.Event()

    def stop(self) -> None:
        """Ask :meth:`run` to return after the current step (thread-safe)."""
        self._stop.set()

    def _read_pwm(self) -> None:
        while True:
            try:
                data = self._pwm.recv(256)
            except (BlockingIOError, InterruptedError):
                return
            try:
                _, throttle, steering = data.decode().split(",")
                pulses = (int(throttle), int(steering))
            except ValueError:
                continue
            self.stats.pwm_frames += 1
            self.pulses = pulses
            self.command = self.esc.command(*pulses)

    def _send(self, data: bytes, destination) -> None:
        try:
            self._out.sendto(data, destination)
        except OSError:  # nobody listening yet (connection refused on loopback): dropped
            pass

    def _telemetry(self, seq: int, front, rear, yaw: float, sim_time: float) -> None:
        throttle_us, steering_us = self.pulses
        values = [*front[0], *front[1], *rear[0], *rear[1],
                  (steering_us - NEUTRAL_US) / 500.0, (throttle_us - NEUTRAL_US) / 500.0,
                  self.telemetry_period, math.nan, math.nan, math.nan,
                  yaw, float(seq), sim_time]
        self._send(telemetry.encode(values), self.destination)
        self.stats.telemetry_sent += 1

    def _mocap(self, frame_number: int) -> None:
        position, quat, _, _ = _chassis(self.plant)
        w, x, y, z = (float(v) for v in quat)
        body = natnet.RigidBody(self.body_id, tuple(float(v) for v in position), (x, y, z, w),
                                0.0, True)
        self._send(natnet.encode_frame(frame_number, [body], version=self.natnet_version),
                   self.natnet_destination)
        self.stats.mocap_sent += 1

    def run(self, duration: float | None = None, progress=None,
            from_first_command: bool = False, command_timeout: float | None = None
            ) -> SimulatorStats:
        """Step the car in real time until :meth:`stop`, ``duration`` or the lap's end.

        Parameters
        ----------
        duration : float, optional
            [s] Longest run (default: until stopped or the lap is done).
        progress : callable, optional
            Called with the lap fraction driven (0..laps) now and then.
        from_first_command : bool, optional
            Count ``duration`` from the first non-neutral pulse (the host's start-up, such
            as compiling its controller, does not eat into it).
        command_timeout : float, optional
            [s] With ``from_first_command``: stop when no non-neutral pulse came this long
            after the start (``stop_reason`` ``"no_command"``).

        Returns
        -------
        SimulatorStats
        """
        from forceinv.paths import FrenetProjector

        plant, stats = self.plant, self.stats
        observation = plant.reset(self.start)
        projector = None
        start_progress = 0.0
        if self.path is not None:
            projector = FrenetProjector(self.path)
            start_progress = projector.reset_from_start(observation.x, observation.y,
                                                        observation.yaw).progress
        fused_yaw = observation.yaw
        _, _, previous_velocity, _ = _chassis(plant)
        next_telemetry = next_mocap = plant.time
        seq = frame = 0
        wall_start = time.monotonic()
        sim_start = plant.time
        commanded_at = None
        stats.stop_reason = "stopped"
        while not self._stop.is_set():
            target = wall_start + (plant.time - sim_start)
            behind = time.monotonic() - target
            if behind < 0:
                time.sleep(-behind)
            elif behind > 0.1:  # the machine stalled: skip ahead rather than race
                stats.resyncs += 1
                stats.behind_max_s = max(stats.behind_max_s, behind)
                wall_start += behind
            self._read_pwm()
            try:
                observation = plant.step(self.command)
            except FloatingPointError:
                stats.stop_reason = "nonfinite_state"
                break
            stats.steps += 1
            _, quat, velocity, omega = _chassis(plant)
            readings = plant.sensors.pop() if plant.sensors is not None else None
            if self._lidar is not None:
                for scan in readings.lidar:
                    for packet in ld08_packets(scan.raw_angles, scan.raw_ranges,
                                               self.lidar_rate, scan.time):
                        self._lidar.write(packet)
                        stats.lidar_packets += 1
            if self.sensors_on:
                front = rear = None
                for reading in readings.imu:
                    pair = (reading.accel, reading.gyro)
                    if reading.name == "front":
                        front = pair
                    else:
                        rear = pair
                    if front is not None and rear is not None:
                        seq += 1
                        fused_yaw += 0.5 * (front[1][2] + rear[1][2]) * self.telemetry_period
                        self._telemetry(seq, front, rear, fused_yaw, reading.time)
                        front = rear = None
            elif plant.time >= next_telemetry - 1e-9:
                accel, gyro = synthesised_imu(quat, velocity, previous_velocity, self.dt, omega)
                seq += 1
                fused_yaw += gyro[2] * self.telemetry_period
                self._telemetry(seq, (accel, gyro), (accel, gyro), fused_yaw, plant.time)
                next_telemetry += self.telemetry_period
            previous_velocity = velocity
            if plant.time >= next_mocap - 1e-9:
                frame += 1
                self._mocap(frame)
                next_mocap += self.mocap_period
            if stats.steps % 5 == 0 and self._record(observation, projector, start_progress,
                                                     progress):
                break
            if plant.upset:
                stats.stop_reason = "upset"
                break
            if commanded_at is None and self.pulses != (NEUTRAL_US, NEUTRAL_US):
                commanded_at = plant.time
            if from_first_command and commanded_at is None:
                if command_timeout is not None and plant.time - sim_start >= command_timeout:
                    stats.stop_reason = "no_command"
                    break
            elif duration is not None and plant.time - (
                    commanded_at if from_first_command else sim_start) >= duration:
                stats.stop_reason = "duration"
                break
        return stats

    def _record(self, observation, projector, start_progress, progress) -> bool:
        stats = self.stats
        cte = math.nan
        if projector is not None:
            projection = projector.project(observation.x, observation.y, observation.yaw)
            cte = projection.cross_track_error
            driven = (projection.progress - start_progress) / self.path.length
            if progress is not None:
                progress(max(0.0, driven))
            if driven >= self.laps:
                stats.completed, stats.stop_reason = True, "completed"
        speed = math.hypot(observation.v_x, observation.v_y)
        if math.isnan(stats.first_motion_time) and speed > 0.05:
            stats.first_motion_time = observation.time
        stats.trace.append((observation.time, observation.x, observation.y, observation.yaw,
                            speed, cte))
        return stats.completed

    def rms_cte(self) -> float:
        """[m] RMS true cross-track error from the first motion on (NaN without a path)."""
        start = self.stats.first_motion_time
        values = [row[5] for row in self.stats.trace
                  if not math.isnan(row[5]) and row[0] >= start]
        return float(np.sqrt(np.mean(np.square(values)))) if values else math.nan

    def close(self) -> None:
        """Close the sockets (and the LiDAR's pty)."""
        self._pwm.close()
        self._out.close()
        if self._lidar is not None:
            self._lidar.close()

    def __enter__(self) -> Simulator:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
