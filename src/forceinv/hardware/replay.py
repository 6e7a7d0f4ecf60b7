"""Hardware session logs in MuJoCo: load a log, replay its PWM commands, compare the IMUs.

Thesis C.3.2: the throttle and steering pulse widths of a recorded run are converted to
drive force and road-wheel angle through the car's :class:`~forceinv.hardware.pwm.PwmMap`
and applied, as recorded over time (held between commands), to the MuJoCo car of a preset
carrying two ideal IMUs at the car's mounts.  The simulated front/rear accelerometer and
gyroscope channels are interpolated onto the logged IMU times and compared channel by
channel (RMSE).  A simulator that matches the car scores near zero; the residual is the
model error the calibration and the residual learners work on.

Logs (:func:`load_log`):

* an MCAP session of :class:`~forceinv.hardware.recorder.Recorder` (``/commands``,
  ``/telemetry``, optionally ``/mocap``), times relative to the first command;
* the thesis' ``raw_stream_log<TS>.csv`` (:data:`forceinv.hardware.lines.RAW_STREAM_LOG`):
  every row carries the received pulse widths and both IMUs, so it is its own command and
  IMU stream.

:func:`simulate_session` writes the MCAP session a car driven with a known pulse-width
programme would produce (telemetry from the simulated IMUs through the real codec,
motion capture from the true pose); the tests use it, and it makes a demo log.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError, PathError

__all__ = ["IMU_CHANNELS", "ReplayResult", "SessionLog", "load_log", "log_kind", "replay",
           "simulate_session"]

IMU_GROUPS = ("front_accel", "front_gyro", "rear_accel", "rear_gyro")
IMU_CHANNELS = tuple(f"{group}_{axis}" for group in IMU_GROUPS for axis in "xyz")
"""The twelve compared channels: front/rear accelerometer [m/s^2] and gyroscope [rad/s]."""
_UNITS = {"accel": "m/s^2", "gyro": "rad/s"}


@dataclass
class SessionLog:
    """A log's command, IMU and motion-capture streams on one clock.

    Attributes
    ----------
    path : pathlib.Path
        The file.
    kind : str
        ``"mcap"`` or ``"raw_stream_log"``.
    start_ns : int
        The log time [ns] that is time 0 (the first command).
    command_time : numpy.ndarray
        (N,) command times [s].
    throttle_us, steering_us : numpy.ndarray
        (N,) pulse widths [us].
    imu_time : numpy.ndarray
        (M,) IMU sample times [s].
    imu : numpy.ndarray
        (M, 12) channels :data:`IMU_CHANNELS` (NaN where a value is missing).
    mocap_time : numpy.ndarray
        (K,) times of the motion-capture poses of the tracked body [s] (empty if none).
    mocap_position : numpy.ndarray
        (K, 3) positions [m].
    mocap_orientation : numpy.ndarray
        (K, 4) quaternions (x, y, z, w).
    mocap_valid : numpy.ndarray
        (K,) tracking-valid flags.
    body_id : int or None
        The rigid body tracked.
    """

    path: Path
    kind: str
    start_ns: int
    command_time: np.ndarray
    throttle_us: np.ndarray
    steering_us: np.ndarray
    imu_time: np.ndarray
    imu: np.ndarray
    mocap_time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    mocap_position: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    mocap_orientation: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    mocap_valid: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    body_id: int | None = None

    @property
    def duration(self) -> float:
        """Time from the first command to the last command or IMU sample [s]."""
        ends = [a[-1] for a in (self.command_time, self.imu_time) if a.size]
        return float(max(ends)) if ends else 0.0


def _numbers(values) -> list:
    return [math.nan if v is None else float(v) for v in values]


def log_kind(path) -> str:
    """``"mcap"``, or the thesis CSV layout name of a log (by its magic bytes or header).

    Raises
    ------
    PathError
        When the file is missing, or is neither MCAP nor a known thesis CSV layout.
    """
    from forceinv.hardware import lines

    path = Path(path)
    if not path.is_file():
        raise PathError(f"log not found: {path}")
    with path.open("rb") as handle:
        head = handle.read(8)
        handle.seek(0)
        first = handle.readline(4096).decode("utf-8", errors="replace")
    if head.startswith(b"\x89MCAP"):
        with path.open("rb") as handle:
            handle.seek(max(0, path.stat().st_size - 8))
            tail = handle.read(8)
        if tail != head:
            raise PathError(f"{path}: truncated MCAP session (it ends without the closing "
                            "magic: the recording was cut short before it was finished)")
        return "mcap"
    header = {name.strip() for name in first.strip().split(",")}
    for layout in (lines.RAW_STREAM_LOG, lines.LIDAR_STREAM_LOG, lines.TELEMETRY_LOG,
                   lines.APRILTAG_LOG):
        if set(layout.columns) <= header:
            return layout.name
    raise PathError(f"{path}: neither an MCAP session nor a thesis CSV log (header "
                    f"{first.strip()[:80]!r} matches no layout: raw_stream_log, "
                    "lidar_stream_log, Telemetry, apriltag_log)")


def load_log(path, body_id: int | None = None) -> SessionLog:
    """Load the command, IMU and motion-capture streams of a session log.

    Parameters
    ----------
    path : str or pathlib.Path
        An MCAP session or a thesis ``raw_stream_log`` CSV.
    body_id : int, optional
        The motion-capture rigid body of the car (default: the first one in the log).

    Returns
    -------
    SessionLog
        The streams, times relative to the first command.

    Raises
    ------
    PathError
        For a missing, damaged or truncated file, a CSV of another layout, a log without
        commands, or an unknown ``body_id``.
    """
    path = Path(path)
    kind = log_kind(path)
    if kind == "mcap":
        return _load_mcap(path, body_id)
    if kind == "raw_stream_log":
        return _load_raw_stream(path)
    raise PathError(f"{path}: a {kind} CSV holds no pulse-width commands; replay and "
                    "calibration need an MCAP session or a raw_stream_log")


def _load_mcap(path: Path, body_id) -> SessionLog:
    from forceinv.hardware.recorder import read_session

    session = read_session(path)
    commands = session.get("/commands", [])
    if not commands:
        raise PathError(f"{path}: the session has no /commands messages (channels with "
                        f"messages: {', '.join(t for t, m in session.items() if m) or 'none'})")
    start = int(commands[0][0])
    try:
        command_time = np.array([(stamp - start) * 1e-9 for stamp, _ in commands])
        throttle = np.array(_numbers(m["throttle_us"] for _, m in commands))
        steering = np.array(_numbers(m["steering_us"] for _, m in commands))
        telemetry = session.get("/telemetry", [])
        imu_time = np.array([(stamp - start) * 1e-9 for stamp, _ in telemetry])
        imu = np.array([sum((_numbers(m[g]) for g in IMU_GROUPS), []) for _, m in telemetry],
                       dtype=float).reshape(-1, 12)
    except (KeyError, TypeError, ValueError) as exc:
        raise PathError(f"{path}: a /commands or /telemetry message lacks a field or holds "
                        f"a non-number ({type(exc).__name__}: {exc})") from None
    log = SessionLog(path, "mcap", start, command_time, throttle, steering, imu_time, imu)
    mocap = session.get("/mocap", [])
    if mocap:
        ids = [int(m["id"]) for _, m in mocap]
        chosen = ids[0] if body_id is None else int(body_id)
        if chosen not in ids:
            raise PathError(f"{path}: no motion-capture body {chosen} (bodies: "
                            f"{sorted(set(ids))})")
        rows = [(stamp, m) for (stamp, m), i in zip(mocap, ids, strict=True) if i == chosen]
        try:
            log.mocap_time = np.array([(stamp - start) * 1e-9 for stamp, _ in rows])
            log.mocap_position = np.array([_numbers(m["position"]) for _, m in rows])
            log.mocap_orientation = np.array([_numbers(m["orientation"]) for _, m in rows])
            log.mocap_valid = np.array([bool(m.get("tracking_valid", True)) for _, m in rows])
        except (KeyError, TypeError, ValueError) as exc:
            raise PathError(f"{path}: a /mocap message lacks a field ({exc})") from None
        log.body_id = chosen
    elif body_id is not None:
        raise PathError(f"{path}: the session has no /mocap messages (body {body_id} asked)")
    return log


def _load_raw_stream(path: Path) -> SessionLog:
    from forceinv.hardware.lines import RAW_STREAM_LOG, read_log

    data = read_log(path, RAW_STREAM_LOG)
    if data["time_ns"].size == 0:
        raise PathError(f"{path}: the raw stream log has no rows")
    start = int(data["time_ns"][0])
    time = (data["time_ns"] - start) * 1e-9
    columns = []
    for group in ("accel1", "gyro1", "accel2", "gyro2"):  # front, rear (lines.ESP32_COLUMNS)
        columns += [data[f"{group}_{axis}"] for axis in "xyz"]
    return SessionLog(path, "raw_stream_log", start, time, data["throttle"], data["steering"],
                      time.copy(), np.column_stack(columns))


def _quaternion(yaw: float, roll: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw) Rx(roll)."""
    cy, sy = math.cos(0.5 * yaw), math.sin(0.5 * yaw)
    cr, sr = math.cos(0.5 * roll), math.sin(0.5 * roll)
    return (cy * sr, sy * sr, sy * cr, cy * cr)


def yaw_roll(orientation) -> tuple[np.ndarray, np.ndarray]:
    """Yaw and roll [rad] (ZYX Euler angles) of (x, y, z, w) quaternions, shape (K, 4)."""
    q = np.asarray(orientation, dtype=float).reshape(-1, 4)
    x, y, z, w = q.T
    yaw = np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    roll = np.arctan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    return yaw, roll


def _hold(times: np.ndarray, t: float, tolerance: float) -> int:
    """Index of the latest command at or before ``t`` (-1 before the first)."""
    return int(np.searchsorted(times, t + tolerance, side="right")) - 1


def _imu_plant(params, dt: float, plant_mu: float, tire: str):
    from forceinv.plants.mujoco import MujocoPlant
    from forceinv.plants.mujoco.sensors import ImuConfig, SensorConfig

    sensors = SensorConfig(imu=ImuConfig.ideal(rate=1.0 / dt), wheel_speeds=None, lidar=None)
    return MujocoPlant(params, mu=plant_mu, dt=dt, tire=tire, sensors=sensors)


def _initial(log: SessionLog):
    """Start pose and speed from the motion capture (at rest at the origin without it)."""
    from forceinv.interfaces import Observation

    if log.mocap_time.size < 3:
        return Observation(time=0.0, x=0.0, y=0.0, yaw=0.0, v_x=0.0)
    yaw, roll = yaw_roll(log.mocap_orientation[:3])
    p, t = log.mocap_position[:3], log.mocap_time[:3]
    velocity = (p[2, :2] - p[0, :2]) / max(t[2] - t[0], 1e-9)
    c, s = math.cos(yaw[0]), math.sin(yaw[0])
    v_x = c * velocity[0] + s * velocity[1]
    v_y = -s * velocity[0] + c * velocity[1]
    return Observation(time=0.0, x=float(p[0, 0]), y=float(p[0, 1]), yaw=float(yaw[0]),
                       v_x=float(v_x), v_y=float(v_y))


@dataclass
class ReplayResult:
    """Logged and simulated IMU channels of a replay and their RMSE.

    Attributes
    ----------
    time : numpy.ndarray
        (M,) logged IMU times inside the replayed span [s].
    logged, simulated : numpy.ndarray
        (M, 12) channels :data:`IMU_CHANNELS`.
    rmse : dict
        Channel -> RMSE over the samples where both are finite.
    settings : dict
        Preset, plant settings, dt and the log it came from.
    """

    time: np.ndarray
    logged: np.ndarray
    simulated: np.ndarray
    rmse: dict
    settings: dict

    def table(self) -> str:
        """RMSE per channel as a plain-text table."""
        lines = [f"{'channel':<16}{'unit':<8}{'RMSE':>12}{'logged RMS':>14}"]
        for index, name in enumerate(IMU_CHANNELS):
            logged = self.logged[:, index]
            finite = logged[np.isfinite(logged)]
            rms = float(np.sqrt(np.mean(finite ** 2))) if finite.size else math.nan
            unit = _UNITS[name.split("_")[1]]
            lines.append(f"{name:<16}{unit:<8}{self.rmse[name]:>12.5g}{rms:>14.5g}")
        return "\n".join(lines)

    def to_json(self) -> dict:
        """``replay.json``: settings, samples compared and RMSE per channel (null: none)."""
        return {"settings": self.settings, "samples": int(self.time.size),
                "rmse": {k: (v if math.isfinite(v) else None) for k, v in self.rmse.items()},
                "units": {name: _UNITS[name.split("_")[1]] for name in IMU_CHANNELS}}

    def figure(self, path) -> Path:
        """Logged vs simulated, one panel per channel over time (PNG)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        figure, axes = plt.subplots(4, 3, figsize=(13, 10), sharex=True)
        for index, name in enumerate(IMU_CHANNELS):
            axis = axes[index // 3][index % 3]
            axis.plot(self.time, self.logged[:, index], lw=1.0, label="logged")
            axis.plot(self.time, self.simulated[:, index], lw=1.0, ls="--", label="simulated")
            unit = _UNITS[name.split("_")[1]]
            axis.set_title(f"{name} [{unit}]  RMSE {self.rmse[name]:.3g}", fontsize=9)
            axis.grid(alpha=0.3)
        for axis in axes[-1]:
            axis.set_xlabel("time [s]")
        axes[0][0].legend(fontsize=8)
        figure.suptitle(f"replay of {Path(self.settings['log']).name} on "
                        f"{self.settings['preset']} (MuJoCo)", fontsize=10)
        figure.tight_layout()
        path = Path(path)
        figure.savefig(path, dpi=110)
        plt.close(figure)
        return path

    def write(self, out_dir) -> list[Path]:
        """Write ``replay.json``, ``replay.csv`` (both series) and ``replay.png``."""
        from forceinv.files import atomic_write_text

        out = Path(out_dir)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise PathError(f"cannot create {out}: {exc}") from None
        files = [atomic_write_text(out / "replay.json",
                                   json.dumps(self.to_json(), indent=2) + "\n")]
        table = out / "replay.csv"
        with table.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(["time"] + [f"logged_{c}" for c in IMU_CHANNELS]
                            + [f"simulated_{c}" for c in IMU_CHANNELS])
            for t, a, b in zip(self.time, self.logged, self.simulated, strict=True):
                writer.writerow([repr(float(t))] + [repr(float(v)) for v in a]
                                + [repr(float(v)) for v in b])
        files.append(table)
        files.append(self.figure(out / "replay.png"))
        return files


def replay(log: SessionLog, params, pwm_map, *, dt: float = 0.004, plant_mu: float = 1.0,
           tire: str = "contact", preset_name: str | None = None,
           progress=None) -> ReplayResult:
    """Apply a log's pulse widths to the MuJoCo car and compare its IMUs with the log's.

    Parameters
    ----------
    log : SessionLog
        From :func:`load_log`; needs commands and IMU samples.
    params : VehicleParams
        The simulated car.
    pwm_map : PwmMap
        Pulse widths -> (steer, drive force).
    dt : float, default 0.004
        [s] Simulation step; a command acts from the first step at or after its time.
    plant_mu : float, default 1.0
        Ground friction of the MuJoCo plant.
    tire : str, default "contact"
        MuJoCo tire mode (:mod:`forceinv.plants.mujoco.contact_tires`).
    preset_name : str, optional
        Name recorded in the settings (default the parameters' name).
    progress : object with ``update(seconds)``, optional
        Told the simulated seconds as they pass (a :class:`~forceinv.progress.Progress`).

    Returns
    -------
    ReplayResult
        Both series on the logged IMU times and the RMSE per channel.

    Raises
    ------
    PathError
        When the log has no IMU samples after its first command.
    OptionError
        For an invalid ``dt``.
    """
    from forceinv.interfaces import Command

    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and 0 < dt <= 0.05):
        raise OptionError(f"invalid dt={dt!r}: must be in (0, 0.05] s")
    inside = (log.imu_time >= 0.0) & np.all(np.isfinite(log.imu_time[:, None]), axis=1)
    if not np.any(inside):
        raise PathError(f"{log.path}: no IMU samples (/telemetry) after the first command; "
                        "replay compares IMU channels")
    end = float(log.imu_time[inside].max())
    plant = _imu_plant(params, dt, plant_mu, tire)
    plant.reset(_initial(log))
    plant.sensors.pop()
    steps = int(math.ceil(end / dt - 1e-9)) + 1
    sim_time, sim_imu = [], []
    throttle = np.where(np.isfinite(log.throttle_us), log.throttle_us, 1500.0)
    steering = np.where(np.isfinite(log.steering_us), log.steering_us, 1500.0)
    for k in range(steps):
        index = _hold(log.command_time, k * dt, 0.25 * dt)
        if index < 0:
            steer, force = pwm_map.to_command(1500.0, 1500.0)
        else:
            steer, force = pwm_map.to_command(throttle[index], steering[index])
        plant.step(Command(float(steer), float(force)), dt)
        if progress is not None and (k + 1) % 250 == 0:
            progress.update(250 * dt)
        readings = plant.sensors.pop().imu
        for front, rear in zip(readings[0::2], readings[1::2], strict=True):
            sim_time.append(front.time)
            sim_imu.append(np.concatenate([front.accel, front.gyro, rear.accel, rear.gyro]))
    sim_time = np.asarray(sim_time)
    sim_imu = np.asarray(sim_imu).reshape(-1, 12)
    keep = inside & (log.imu_time >= sim_time[0] - 1e-9) & (log.imu_time <= sim_time[-1] + 1e-9)
    time = log.imu_time[keep]
    logged = log.imu[keep]
    simulated = np.column_stack([np.interp(time, sim_time, sim_imu[:, c]) for c in range(12)])
    rmse = {}
    for index, name in enumerate(IMU_CHANNELS):
        error = simulated[:, index] - logged[:, index]
        error = error[np.isfinite(error)]
        rmse[name] = float(np.sqrt(np.mean(error ** 2))) if error.size else math.nan
    settings = {"log": str(log.path), "log_kind": log.kind,
                "preset": preset_name or params.name, "plant": "mujoco", "tire": tire,
                "plant_mu": float(plant_mu), "dt": float(dt), "duration": end,
                "commands": int(log.command_time.size)}
    return ReplayResult(time, logged, simulated, rmse, settings)


def simulate_session(path, plant, pwm_map, program, duration: float, *,
                     command_period: float = 0.02, mocap_rate: float = 120.0,
                     start_ns: int = 1_000_000_000_000, initial=None) -> dict:
    """Drive a plant with a pulse-width programme and record the session it makes.

    Every ``command_period`` the programme's pulse widths are recorded on ``/commands`` and
    applied (through ``pwm_map``) until the next; each IMU reading of the plant's sensors
    (if it has IMUs) becomes a telemetry packet through the real codec on ``/telemetry``;
    the true pose is recorded on ``/mocap`` (rigid body 1) at ``mocap_rate``.

    Parameters
    ----------
    path : str or pathlib.Path
        The MCAP file to write.
    plant : MujocoPlant or ModelPlant
        The car; its ``dt`` is the step.
    pwm_map : PwmMap
        Pulse widths -> (steer, drive force).
    program : callable
        ``program(t) -> (throttle_us, steering_us)`` at time ``t`` [s].
    duration : float
        [s] Length of the session.
    command_period : float, default 0.02
        [s] Command interval (a multiple of the plant's step).
    mocap_rate : float, default 120.0
        [Hz] Motion-capture rate (poses at the first step at or after each nominal time).
    start_ns : int, default 10**12
        Log time of the first command [ns].
    initial : Observation, optional
        Start state (default at rest at the origin).

    Returns
    -------
    dict
        Messages written per channel.

    Raises
    ------
    OptionError
        When ``command_period`` is not a positive multiple of the plant's step.
    """
    from forceinv.hardware import telemetry as codec
    from forceinv.hardware.natnet import RigidBody
    from forceinv.hardware.recorder import Recorder
    from forceinv.interfaces import Command, Observation

    dt = float(plant.dt)
    every = command_period / dt
    if not (every >= 1 and abs(every - round(every)) < 1e-6):
        raise OptionError(f"command_period={command_period!r} must be a multiple of the "
                          f"plant's step {dt}")
    every = int(round(every))
    sensors = getattr(plant, "sensors", None)
    observation = plant.reset(initial or Observation(time=0.0, x=0.0, y=0.0, yaw=0.0,
                                                     v_x=0.0))
    if sensors is not None:
        sensors.pop()
    counts = {"/commands": 0, "/telemetry": 0, "/mocap": 0}
    next_mocap, frame, seq = 0.0, 0, 0
    command = (1500.0, 1500.0)

    def stamp(t: float) -> int:
        return start_ns + int(round(t * 1e9))

    def pose(obs) -> None:
        nonlocal frame
        frame += 1
        body = RigidBody(id=1, position=np.array([obs.x, obs.y, 0.0]),
                         orientation=np.array(_quaternion(obs.yaw, obs.roll)),
                         mean_error=0.0, tracking_valid=True)
        recorder.mocap(body, frame_number=frame, time_ns=stamp(obs.time - t_start))
        counts["/mocap"] += 1

    t_start = observation.time
    with Recorder(path) as recorder:
        steps = int(round(duration / dt))
        for k in range(steps + 1):
            t = k * dt
            if t + 1e-9 >= next_mocap:
                pose(observation)
                next_mocap += 1.0 / mocap_rate
            if k == steps:
                break
            if k % every == 0:
                command = tuple(float(v) for v in program(t))
                recorder.command(command[0], command[1], time_ns=stamp(t))
                counts["/commands"] += 1
            steer, force = pwm_map.to_command(*command)
            observation = plant.step(Command(float(steer), float(force)), dt)
            if sensors is None:
                continue
            readings = sensors.pop().imu
            for front, rear in zip(readings[0::2], readings[1::2], strict=True):
                seq += 1
                values = [*front.accel, *front.gyro, *rear.accel, *rear.gyro,
                          (command[1] - 1500.0) / 500.0, (command[0] - 1500.0) / 500.0,
                          1.0 / sensors.config.imu.rate, math.nan, math.nan, math.nan,
                          front.truth.yaw, float(seq), front.time - t_start]
                packet = codec.decode(codec.encode(values))
                recorder.telemetry(packet, time_ns=stamp(front.time - t_start))
                counts["/telemetry"] += 1
    return counts
