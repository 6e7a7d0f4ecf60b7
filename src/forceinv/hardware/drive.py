"""The host control loop: any forceinv controller driving the car over serial, telemetry and NatNet.

One control step per telemetry packet.  The :class:`~forceinv.interfaces.Observation` the
controller sees is built from

* x, y, yaw: the latest motion-capture pose of the car's rigid body (NatNet; the yaw of its
  quaternion about the vertical axis);
* v_x, v_y: a least-squares line through the last few mocap positions (:class:`MocapVelocity`,
  timed by the NatNet frame number at the mocap rate), rotated into the body frame of the
  mean heading over the same poses;
* yaw_rate: the telemetry's gyroscope z (mean of the front and rear IMUs);
* steer: the road-wheel angle of the last commanded steering pulse (the car reports no
  steering angle), so the controller sees what it asked for.

A watchdog sets neutral and skips the controller whenever the newest telemetry packet or
mocap pose is older than ``stale_s``; the loop never waits longer than that for a packet.
Commands leave through :class:`SerialCarDriver` (neutral on exit and on exceptions), every
stream goes to a :class:`Recorder` session, and ``summary.json`` reports the latency from a
telemetry packet's arrival to its command's write (median, p99), the command rate and the
packets lost (sequence gaps).
"""

from __future__ import annotations

import bisect
import collections
import json
import math
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError
from forceinv.interfaces import Observation

__all__ = ["DriveSettings", "MocapVelocity", "build_host_controller", "drive", "latency_stats",
           "warm_up", "yaw_of_quaternion"]


@dataclass(frozen=True)
class DriveSettings:
    """Where the host loop talks to the car and when it stops.

    Attributes
    ----------
    serial : str
        The transmitter's serial port (the twin's pty).
    telemetry_port : int
        UDP port of the telemetry packets.
    natnet_port : int
        NatNet data port.
    natnet_multicast : str or None
        Multicast group (None: unicast, as the twin sends).
    natnet_version : tuple of int
        The server's NatNet version.
    body_id : int
        The car's rigid-body id.
    mocap_hz : float
        Motion-capture frame rate [Hz] (frame numbers -> time for the velocity filter).
    stale_s : float
        [s] Watchdog: neutral when telemetry or mocap is older than this.
    laps : float
        Stop after this many laps of the path (0: do not stop on laps).
    duration : float or None
        [s] Stop after this long (None: no limit).
    start_timeout : float
        [s] Give up when no telemetry or no mocap arrived within this time of the start.
    lidar : str or None
        Serial port of the LD08 LiDAR (its scans are recorded, not used by the controller);
        None: no LiDAR.
    """

    serial: str
    telemetry_port: int = 5005
    natnet_port: int = 1511
    natnet_multicast: str | None = None
    natnet_version: tuple = (4, 1)
    body_id: int = 1
    mocap_hz: float = 120.0
    stale_s: float = 0.1
    laps: float = 1.0
    duration: float | None = None
    start_timeout: float = 60.0
    lidar: str | None = None

    def __post_init__(self):
        for name in ("mocap_hz", "stale_s", "start_timeout"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise OptionError(f"{name} must be positive, got {value!r}")
        if not (math.isfinite(self.laps) and self.laps >= 0):
            raise OptionError(f"laps must be >= 0, got {self.laps!r}")
        if self.duration is not None and not (math.isfinite(self.duration)
                                              and self.duration > 0):
            raise OptionError(f"duration must be positive, got {self.duration!r}")


def yaw_of_quaternion(qx: float, qy: float, qz: float, qw: float) -> float:
    """[rad] Yaw (rotation about +z, ISO) of a unit quaternion given as x, y, z, w."""
    return math.atan2(2.0 * (qw * qz + qx * qy), 1.0 - 2.0 * (qy * qy + qz * qz))


class MocapVelocity:
    """World velocity of the mocap positions: slope of a least-squares line over a window.

    Parameters
    ----------
    window : int, optional
        Number of poses fitted (the newest ones).
    """

    def __init__(self, window: int = 6):
        if window < 2:
            raise OptionError(f"the velocity window needs two or more poses, got {window}")
        self._poses: collections.deque = collections.deque(maxlen=int(window))

    def add(self, t: float, x: float, y: float, yaw: float = 0.0) -> None:
        """Add one pose at time ``t`` [s] (yaw [rad] for :meth:`body_velocity`); a time not
        after the last one is ignored."""
        if self._poses and t <= self._poses[-1][0]:
            return
        self._poses.append((t, x, y, math.cos(yaw), math.sin(yaw)))

    def velocity(self) -> tuple[float, float]:
        """(v_x, v_y) [m/s] in the world frame; zeros with fewer than two poses."""
        if len(self._poses) < 2:
            return 0.0, 0.0
        data = np.array(self._poses)
        t = data[:, 0] - data[:, 0].mean()
        denominator = float(t @ t)
        return (float(t @ (data[:, 1] - data[:, 1].mean()) / denominator),
                float(t @ (data[:, 2] - data[:, 2].mean()) / denominator))

    def body_velocity(self) -> tuple[float, float]:
        """(v_x, v_y) [m/s] in the body frame of the window's mean heading.

        The fitted slope is the mean velocity over the window, so it is rotated by the mean
        heading over the same window (not the newest one, which would turn it by the yaw
        rate times half the window and bias v_y in every corner).
        """
        v_x, v_y = self.velocity()
        if len(self._poses) < 2:
            return v_x, v_y
        data = np.array(self._poses)
        heading = math.atan2(float(data[:, 4].mean()), float(data[:, 3].mean()))
        c, s = math.cos(heading), math.sin(heading)
        return c * v_x + s * v_y, -s * v_x + c * v_y


def build_host_controller(controller: str, path: str, speed: float, preset: str = "f1tenth",
                          options=(), internal_model: str | None = None,
                          faithful: bool = False, plant: str = "mujoco"):
    """The controller, car, tracked and original paths as ``forceinv run`` builds them.

    ``plant`` names the car the controller is meant for (it picks the default internal
    model; ``mujoco`` for the twin).

    Returns
    -------
    tuple
        (controller, vehicle parameters, tracked path, original path).

    Raises
    ------
    OptionError, ParameterError, PathError
        As :func:`forceinv.bench.experiment.resolve`.
    """
    from forceinv.bench.experiment import (
        RunSpec,
        build_controller,
        build_path,
        default_internal_model,
        resolve_vehicle,
    )
    from forceinv.planning import FrontEnd

    internal = internal_model or default_internal_model(controller, plant)
    spec = RunSpec(controller=controller, path=path, speed=speed, internal_model=internal,
                   mode="faithful" if faithful else "default", plant=plant, preset=preset,
                   options=options)
    vehicle = resolve_vehicle(preset)
    original = build_path(spec.path, spec.speed, spec.distance)
    prepared = FrontEnd(vehicle, enabled=not faithful).prepare(original, start_speed=0.0)
    made, _ = build_controller(spec, vehicle)
    return made, vehicle, prepared.tracked, original


def latency_stats(steps, writes) -> dict:
    """Latency from telemetry arrival to the command's write.

    Parameters
    ----------
    steps : list of (arrival_ns, before_ns, after_ns)
        Per control step: the packet's arrival and times just before and just after the
        command was set (the driver stamps it in between).
    writes : iterable of WriteRecord
        The driver's writes.

    Returns
    -------
    dict
        ``latency_ms_median``, ``latency_ms_p99``, ``latency_ms_max`` and
        ``latency_samples``; a step whose command was replaced before it was written has no
        sample.
    """
    records = sorted(writes, key=lambda w: w.set_ns)
    keys = [w.set_ns for w in records]
    latencies = []
    for arrival_ns, before_ns, after_ns in steps:
        j = bisect.bisect_left(keys, before_ns)
        if j == len(keys) or keys[j] > after_ns:
            continue
        latencies.append((records[j].write_ns - arrival_ns) * 1e-6)
    if not latencies:
        return {"latency_ms_median": math.nan, "latency_ms_p99": math.nan,
                "latency_ms_max": math.nan, "latency_samples": 0}
    values = np.asarray(latencies)
    return {"latency_ms_median": float(np.median(values)),
            "latency_ms_p99": float(np.percentile(values, 99)),
            "latency_ms_max": float(values.max()), "latency_samples": int(values.size)}


def warm_up(controller, vehicle, path, speeds=(0.0, 0.3, 1.0, 2.0, 4.0)) -> None:
    """Step ``controller`` once at the path start at each of ``speeds`` [m/s], then reset it.

    A controller's first steps load or compile its kernels (numba), and an inverse
    controller switches kernels above its kinematic switch speed; doing that before the
    car moves keeps the loop from stalling mid-drive with the last command on the wire.
    """
    point = path.at(0.0)
    for speed in speeds:
        controller.reset(path, vehicle)
        controller.step(Observation(time=0.0, x=float(point.x), y=float(point.y),
                                    yaw=float(point.heading), v_x=float(speed)))
        controller.step(Observation(time=0.01, x=float(point.x), y=float(point.y),
                                    yaw=float(point.heading), v_x=float(speed)))
    controller.reset(path, vehicle)


class _LidarRecorder:
    """A thread reading the LD08's serial port into :class:`LD08Reader` and the recorder."""

    def __init__(self, port: str, recorder):
        from forceinv.hardware.driver import _open_port
        from forceinv.hardware.ld08 import LD08Reader

        self.port = _open_port(port, 115200)  # the LD08 UART: 115 200 8N1
        self.reader = LD08Reader()
        self.recorder = recorder
        self.scans = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="LD08", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.port.read(4096)
            except Exception:  # a vanished port ends the LiDAR stream, not the drive
                return
            if not data:
                time.sleep(0.005)
                continue
            for scan in self.reader.feed(data, time=time.monotonic()):
                self.scans += 1
                self.recorder.scan(scan)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        try:
            self.port.close()
        except Exception:  # closing a vanished port is not an error worth raising here
            pass


def _clean(value):
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    return value


def drive(controller, vehicle, path, settings: DriveSettings, out, record=None,
          pwm_map=None, stop: threading.Event | None = None, progress=None) -> dict:
    """Drive the car with ``controller`` until the laps, the duration or ``stop``.

    Parameters
    ----------
    controller : forceinv.control.Controller
        Reset here with ``(path, vehicle)``.
    vehicle : VehicleParams
        The controller's belief of the car.
    path : forceinv.paths.Path
        The reference (laps are counted on it from the mocap pose).
    settings : DriveSettings
        Ports and stop conditions.
    out : str or pathlib.Path
        Folder of ``summary.json`` (and of the recording by default).
    record : str or pathlib.Path, optional
        The MCAP session (default ``out/session.mcap``).
    pwm_map : PwmMap, optional
        Default: the f1tenth preset's.
    stop : threading.Event, optional
        Set it (e.g. from a signal handler) to end the loop.
    progress : callable, optional
        Called with the laps driven now and then.

    Returns
    -------
    dict
        The summary also written to ``out/summary.json``.

    Raises
    ------
    OptionError
        For ports that cannot be opened, or no telemetry/mocap within ``start_timeout``.
    """
    from forceinv.hardware.driver import SerialCarDriver
    from forceinv.hardware.listener import TelemetryListener
    from forceinv.hardware.natnet_client import NatNetClient
    from forceinv.hardware.pwm import PwmMap
    from forceinv.hardware.recorder import Recorder
    from forceinv.paths import FrenetProjector

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    record = out / "session.mcap" if record is None else Path(record)
    pwm_map = PwmMap.from_preset("f1tenth") if pwm_map is None else pwm_map
    stop = threading.Event() if stop is None else stop
    arrived = threading.Event()
    brake_force = float(getattr(vehicle, "brake_force_max", 0.0) or 0.0)
    steps: list[tuple[int, int]] = []
    counts = collections.Counter()
    summary: dict = {}
    listener = natnet_client = driver = recorder = lidar = None
    warm_up(controller, vehicle, path)  # before any stream is opened: it may compile
    started = time.monotonic()
    try:
        recorder = Recorder(record)
        listener = TelemetryListener(settings.telemetry_port, host="0.0.0.0",
                                     callback=lambda _received: arrived.set())
        natnet_client = NatNetClient(settings.natnet_port, multicast=settings.natnet_multicast,
                                     version=settings.natnet_version)
        if settings.lidar is not None:
            lidar = _LidarRecorder(settings.lidar, recorder)
        driver = SerialCarDriver(settings.serial, pwm_map=pwm_map)
        controller.reset(path, vehicle)
        projector = FrenetProjector(path)
        start_progress = None
        filter_ = MocapVelocity()
        last_frame = None
        steer = 0.0
        stale = True
        laps = 0.0
        stop_reason = "stopped"
        first_step_ns = last_step_ns = None
        while not stop.is_set():
            arrived.wait(settings.stale_s / 2)
            arrived.clear()
            packets = listener.drain()
            now = time.monotonic()
            for item in packets:
                recorder.telemetry(item.telemetry)
            pose = natnet_client.pose(settings.body_id)
            if pose is not None and pose.frame_number != last_frame:
                last_frame = pose.frame_number
                body = pose.body
                recorder.mocap(body, pose.frame_number)
                filter_.add(pose.frame_number / settings.mocap_hz, body.position[0],
                            body.position[1], yaw_of_quaternion(*body.orientation))
            latest = listener.latest
            if settings.duration is not None and now - started >= settings.duration:
                stop_reason = "duration"
                break
            if latest is None or pose is None:
                if now - started > settings.start_timeout:
                    what = "telemetry" if latest is None else "motion capture"
                    port = settings.telemetry_port if latest is None else settings.natnet_port
                    raise OptionError(f"no {what} on UDP port {port} within "
                                      f"{settings.start_timeout:g} s: is the car (or the twin) "
                                      "sending to this host?")
                continue
            age = max(now - latest.arrival_ns * 1e-9, now - pose.arrival_ns * 1e-9)
            if age > settings.stale_s or not pose.body.tracking_valid:
                if not stale:
                    counts["watchdog_events"] += 1
                    driver.neutral()
                    stale = True
                continue
            if not packets:
                continue
            stale = False
            counts["skipped_packets"] += len(packets) - 1
            newest = packets[-1]
            x, y = pose.body.position[0], pose.body.position[1]
            yaw = yaw_of_quaternion(*pose.body.orientation)
            v_x, v_y = filter_.body_velocity()
            gyro_z = 0.5 * (float(newest.telemetry.front_gyro[2])
                            + float(newest.telemetry.rear_gyro[2]))
            observation = Observation(time=now - started, x=x, y=y, yaw=yaw,
                                      v_x=v_x, v_y=v_y,
                                      yaw_rate=gyro_z if math.isfinite(gyro_z) else 0.0,
                                      steer=steer)
            command, _info = controller.step(observation)
            force = command.drive_force - command.brake * brake_force
            set_ns = time.monotonic_ns()
            driver.set(command.steer, force)
            steps.append((newest.arrival_ns, set_ns, time.monotonic_ns()))
            first_step_ns = first_step_ns or set_ns
            last_step_ns = set_ns
            throttle_us, steering_us = driver.command_us
            steer = float(pwm_map.steering.to_value(steering_us))
            recorder.command(throttle_us, steering_us, float(command.steer), float(force))
            if start_progress is None:
                start_progress = projector.reset_from_start(x, y, yaw).progress
                projection = None
            else:
                projection = projector.project(x, y, yaw)
            if projection is not None:
                laps = (projection.progress - start_progress) / path.length
                if progress is not None:
                    progress(max(0.0, laps))
                if settings.laps > 0 and laps >= settings.laps:
                    stop_reason = "laps"
                    break
        summary["stop_reason"] = stop_reason
        summary["laps"] = laps
    finally:
        if driver is not None:
            driver.close()  # neutral
        if listener is not None:
            listener.close()
        if natnet_client is not None:
            natnet_client.close()
        if lidar is not None:
            lidar.close()
            summary["lidar_scans"] = lidar.scans
            summary["lidar_packets"] = lidar.reader.packets
        if driver is not None:
            span = ((last_step_ns - first_step_ns) * 1e-9
                    if steps and last_step_ns > first_step_ns else math.nan)
            counters = listener.counters()
            summary.update(latency_stats(steps, list(driver.writes)))
            summary.update({
                "control_steps": len(steps),
                "command_rate_hz": (len(steps) - 1) / span if span == span else math.nan,
                "lines_written": driver.lines_written, "write_errors": driver.write_errors,
                "telemetry_received": counters["received"],
                "packets_lost": counters["gaps"], "telemetry_counters": counters,
                "mocap_frames": natnet_client.frames, "mocap_malformed": natnet_client.malformed,
                "watchdog_events": counts["watchdog_events"],
                "skipped_packets": counts["skipped_packets"],
                "duration_s": time.monotonic() - started,
                "recording": str(record),
            })
            summary.setdefault("stop_reason", "error")
            (out / "summary.json").write_text(json.dumps(_clean(summary), indent=2) + "\n")
        if recorder is not None:
            recorder.close()
    return summary
