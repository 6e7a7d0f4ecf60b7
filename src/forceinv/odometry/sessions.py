"""Synthetic odometry sessions: the MuJoCo car's LiDAR with ground truth (issue 16).

Each :class:`SessionSpec` drives the MuJoCo car (the ``f1tenth`` preset), from
rest, with the pure-pursuit controller along a path inside an arena
(:mod:`forceinv.plants.mujoco.arena`) and records one LD08-like revolution
every ``1 / rate`` seconds together with the true pose of the LiDAR.

The revolution's rotation.  :mod:`forceinv.plants.mujoco.lidar` casts a whole
revolution at one instant; a real LD08 turns once per scan, so its beams
leave from different poses.  Here the LiDAR site's pose is recorded after
every plant step, and each beam is cast on its own, from the pose
interpolated at its own time (beam ``k`` of a revolution in emission order,
clockwise as the LD08 turns, at ``k / (beams rate)`` after the revolution's
start), with ``mujoco.mj_ray`` in the horizontal plane at the sensor's
height (the chassis' small roll and pitch are left out).  The
:class:`~forceinv.odometry.Scan` carries each beam's delay as ``offsets``;
its pose (the ground truth) is the sensor's pose at the revolution's start.

Ranges get Gaussian noise (``range_noise``) and independent dropouts
(``dropout``); returns outside [``range_min``, ``range_max``] read NaN.

Arenas: ``room`` (12 m x 9 m with boxes and pillars as clutter), ``hall``
(18 m x 16 m with clutter), ``track:<circuit>`` (the walls of a bundled
circuit scaled to a 1/10 car, the corridor of the track file's boundaries,
starting at the section that turns the most over the recording)
and ``corridor`` (a 60 m x 2 m featureless corridor: along it, only the far
end walls tell distance, and they are out of range in the middle: the
degenerate case).

Sessions are cached as ``.npz`` files (:func:`save_session` /
:func:`load_session`) so a rerun of the benchmark does not drive again.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, replace
from pathlib import Path as FilePath

import numpy as np

from forceinv.errors import OptionError
from forceinv.odometry.scan import Scan, ScanError
from forceinv.odometry.trajectory import PoseTrajectory

__all__ = ["FORMAT_VERSION", "QUICK_SESSIONS", "SESSIONS", "Session", "SessionSpec",
           "generate", "load_csv_session", "load_session", "load_sessions", "save_session",
           "session_specs"]

FORMAT_VERSION = 1
"""Version of the ``.npz`` session layout (a cached file of another version is rebuilt)."""
TRACK_SCALE = 0.12
"""Scale of a bundled circuit's coordinates and widths for the 1/10 car's corridor."""


@dataclass(frozen=True)
class SessionSpec:
    """One synthetic session (module docstring).

    Parameters
    ----------
    name : str
        Unique name (also the cache file's name).
    arena : str
        ``room``, ``hall``, ``corridor`` or ``track:<circuit>``.
    path : str
        ``circle``, ``figure8``, ``ellipse``, ``track`` or ``straight``.
    speed : float
        [m/s] Reference speed.
    duration : float
        [s] Length of the recording.
    size : float, default 2.5
        [m] Radius of the circle or figure-8 loops, semi-major axis of the ellipse.
    degenerate : bool, default False
        True for geometry that cannot fix the motion along it (reported apart).
    seed : int, default 0
        Noise seed.
    rate : float, default 10.0
        [Hz] Revolutions per second.
    beams : int, default 360
        Beams per revolution.
    range_noise : float, default 0.015
        [m] Standard deviation of the range noise.
    dropout : float, default 0.03
        Probability of a lost beam.
    range_min, range_max : float, default 0.12, 8.0
        [m] Valid range.
    """

    name: str
    arena: str
    path: str
    speed: float
    duration: float
    size: float = 2.5
    degenerate: bool = False
    seed: int = 0
    rate: float = 10.0
    beams: int = 360
    range_noise: float = 0.015
    dropout: float = 0.03
    range_min: float = 0.12
    range_max: float = 8.0

    def __post_init__(self) -> None:
        if not (self.arena in ("room", "hall", "corridor") or self.arena.startswith("track:")):
            raise OptionError(f"unknown session arena {self.arena!r}")
        if self.path not in ("circle", "figure8", "ellipse", "track", "straight"):
            raise OptionError(f"unknown session path {self.path!r}")
        for name in ("speed", "duration", "size", "rate"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise OptionError(f"invalid session {name}={value!r}: must be > 0")


SESSIONS = (
    SessionSpec("room_circle_walk", "room", "circle", 1.4, 20.0, 2.5, seed=1),
    SessionSpec("room_circle_3ms", "room", "circle", 3.0, 15.0, 2.5, seed=2),
    SessionSpec("room_figure8_walk", "room", "figure8", 1.4, 25.0, 2.0, seed=3),
    SessionSpec("room_figure8_2ms", "room", "figure8", 2.5, 18.0, 2.0, seed=4),
    SessionSpec("room_figure8_3ms", "room", "figure8", 3.5, 15.0, 2.0, seed=5),
    SessionSpec("hall_circle_5ms", "hall", "circle", 5.0, 15.0, 5.0, seed=6),
    SessionSpec("hall_ellipse_4ms", "hall", "ellipse", 4.0, 15.0, 6.5, seed=7),
    SessionSpec("track_monza_3ms", "track:Monza", "track", 3.0, 20.0, seed=8),
    SessionSpec("track_spielberg_4ms", "track:Spielberg", "track", 4.0, 20.0, seed=9),
    SessionSpec("track_silverstone_5ms", "track:Silverstone", "track", 5.0, 16.0, seed=10),
    SessionSpec("corridor_walk", "corridor", "straight", 1.4, 25.0, degenerate=True, seed=11),
    SessionSpec("corridor_2ms", "corridor", "straight", 2.0, 20.0, degenerate=True, seed=12),
)
"""The benchmark's sessions: three arenas of structure, a featureless corridor, 1.4-5 m/s."""

QUICK_SESSIONS = ("room_figure8_2ms", "track_spielberg_4ms", "hall_circle_5ms", "corridor_2ms")
"""The sessions of ``--quick`` (shortened to :data:`QUICK_DURATION`)."""
QUICK_DURATION = 6.0


def session_specs(quick: bool = False, names=None) -> list[SessionSpec]:
    """The specs of the benchmark (``quick``: fewer and shorter), optionally only ``names``.

    Raises
    ------
    OptionError
        For a name that is not a session.
    """
    by_name = {spec.name: spec for spec in SESSIONS}
    chosen = list(QUICK_SESSIONS) if quick and names is None else names
    if chosen is None:
        specs = list(SESSIONS)
    else:
        unknown = [n for n in chosen if n not in by_name]
        if unknown:
            raise OptionError(f"unknown session {unknown[0]!r}; choose from "
                              f"{', '.join(by_name)}")
        specs = [by_name[n] for n in chosen]
    if quick:
        specs = [replace(s, duration=min(s.duration, QUICK_DURATION)) for s in specs]
    return specs


@dataclass(frozen=True, eq=False)
class Session:
    """Recorded scans with the sensor's ground truth.

    Attributes
    ----------
    name : str
        Session name.
    scans : list of Scan
        The revolutions, in time order.
    truth : PoseTrajectory
        The LiDAR's true pose, densely sampled (interpolated onto scan times by the metrics).
    degenerate : bool
        True for a session whose geometry cannot fix the motion.
    meta : dict
        The spec (for synthetic sessions) and anything else worth keeping.
    boundaries : list of ndarray
        Wall polylines (for the figures); empty when unknown.
    """

    name: str
    scans: list
    truth: PoseTrajectory
    degenerate: bool = False
    meta: dict | None = None
    boundaries: tuple = ()

    @property
    def distance(self) -> float:
        """[m] Ground-truth distance over the scans' time span."""
        t = np.array([s.time for s in self.scans])
        inside = (t >= self.truth.times[0]) & (t <= self.truth.times[-1])
        if np.count_nonzero(inside) < 2:
            return 0.0
        return self.truth.interpolate(t[inside]).distance


# ------------------------------------------------------------------ arenas and paths
def _box(cx: float, cy: float, half: float, yaw: float = 0.0) -> list:
    c, s = math.cos(yaw), math.sin(yaw)
    return [(cx + c * dx - s * dy, cy + s * dx + c * dy)
            for dx, dy in ((-half, -half), (half, -half), (half, half), (-half, half))]


def _rectangle(length: float, width: float) -> list:
    hx, hy = 0.5 * length, 0.5 * width
    return [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]


def _arena_and_path(spec: SessionSpec):
    from forceinv.paths import Path, generators, load_circuit
    from forceinv.plants.mujoco import Arena

    if spec.arena.startswith("track:"):
        circuit = load_circuit(spec.arena.split(":", 1)[1])
        k = TRACK_SCALE
        # start where the recording's length of track turns the most (a twisty section)
        ds = np.gradient(circuit.s)
        turn = np.abs(circuit.curvature) * ds
        span = max(int(round(spec.speed * spec.duration / (k * float(np.mean(ds))))), 1)
        window = np.convolve(np.concatenate((turn, turn[:span])), np.ones(span), "valid")
        first = int(np.argmax(window[: len(turn)]))
        stride = max(len(circuit.x) // 400, 1)  # a waypoint every few metres of the circuit
        index = np.roll(np.arange(len(circuit.x)), -first)[::stride]
        path = Path.from_waypoints(circuit.x[index] * k, circuit.y[index] * k,
                                   closed=circuit.closed, v_ref=spec.speed, smoothing=0.3,
                                   spacing=0.05, name=spec.arena,
                                   width_left=circuit.width_left[index] * k,
                                   width_right=circuit.width_right[index] * k)
        return Arena.from_track(path, thickness=0.1, tolerance=0.01), path
    if spec.arena == "corridor":
        arena = Arena.room(60.0, 2.0)
        x = np.linspace(-28.0, 28.0, 57)
        path = Path.from_waypoints(x, np.zeros_like(x), closed=False, v_ref=spec.speed,
                                   spacing=0.05, name="straight")
        return arena, path
    if spec.path == "circle":
        path = generators.circle(spec.size, speed=spec.speed, spacing=0.05)
    elif spec.path == "figure8":
        path = generators.figure8(spec.size, speed=spec.speed, spacing=0.05)
    elif spec.path == "ellipse":
        path = generators.ellipse(spec.size, 0.7 * spec.size, speed=spec.speed, spacing=0.05)
    else:
        raise OptionError(f"path {spec.path!r} does not fit arena {spec.arena!r}")
    if spec.arena == "room":
        outer = _rectangle(12.0, 9.0)
        clutter = [_box(0.0, 3.4, 0.3), _box(-5.0, -3.5, 0.4, 0.4), _box(4.8, 3.3, 0.35, 0.2),
                   _box(5.2, -3.0, 0.25), _box(-5.3, 2.8, 0.3, 0.7)]
        if spec.path == "figure8":
            clutter += [_box(-spec.size, 0.0, 0.3, 0.3), _box(spec.size, 0.0, 0.25)]
        else:
            clutter += [_box(0.0, 0.0, 0.35, 0.5)]
    else:  # hall
        outer = _rectangle(18.0, 16.0)
        clutter = [_box(0.0, 0.0, 0.5, 0.3), _box(-8.0, -7.0, 0.5), _box(7.5, 6.8, 0.4, 0.5),
                   _box(-7.6, 6.5, 0.3), _box(7.9, -6.9, 0.35, 0.2), _box(0.0, 7.2, 0.3),
                   _box(0.0, -7.3, 0.4, 0.6), _box(-8.2, 0.0, 0.3), _box(8.2, 0.5, 0.3, 0.4)]
    return Arena.from_polygons([outer, *clutter], thickness=0.1), path


# ------------------------------------------------------------------ generation
def generate(spec: SessionSpec) -> Session:
    """Drive the MuJoCo car for ``spec`` and record its skewed scans and ground truth.

    Parameters
    ----------
    spec : SessionSpec
        The session to make.

    Returns
    -------
    Session
        The scans (with per-beam ``offsets``) and the LiDAR's true pose.

    Raises
    ------
    ScanError
        When the car leaves the path (touches a wall or diverges) before the
        end of the recording: the session would not be the one specified.
    """
    import mujoco

    from forceinv import control
    from forceinv.params import load_preset
    from forceinv.plants.mujoco import LidarConfig, MujocoPlant, SensorConfig
    from forceinv.sim.rollout import start_observation

    params = load_preset("f1tenth")
    arena, path = _arena_and_path(spec)
    sensors = SensorConfig(imu=None, wheel_speeds=None,
                           lidar=LidarConfig(rate=spec.rate, beams=1, range_max=spec.range_max))
    plant = MujocoPlant(params, dt=0.004, sensors=sensors, arena=arena)
    controller = control.make("pure_pursuit")
    observation = plant.reset(start_observation(path, speed=0.0))  # from rest, as a real run
    controller.reset(path, params)
    model, data = plant.model, plant.data
    site = plant.sensors.lidar.site
    steps = int(math.ceil((spec.duration + 1.5 / spec.rate) / plant.dt))
    times = np.empty(steps + 1)
    poses = np.empty((steps + 1, 4))  # x, y, z, yaw of the LiDAR site

    def record(i: int) -> None:
        rot = data.site_xmat[site]
        times[i] = plant.time
        poses[i, :3] = data.site_xpos[site]
        poses[i, 3] = math.atan2(rot[3], rot[0])

    record(0)
    for i in range(1, steps + 1):
        command, _ = controller.step(observation)
        observation = plant.step(command)
        plant.sensors.pop()
        record(i)
        if plant.boundary_contact:
            raise ScanError(f"session {spec.name}: the car touched a wall at "
                            f"t={plant.time:.2f} s (path, speed and arena do not fit)")
    yaw = np.unwrap(poses[:, 3])
    rng = np.random.default_rng(spec.seed)
    n_scans = int(math.floor(spec.duration * spec.rate)) + 1
    period = 1.0 / spec.rate
    emission = np.arange(spec.beams) / (spec.beams * spec.rate)  # beam k's delay
    iso = -2.0 * np.pi * np.arange(spec.beams) / spec.beams  # the LD08 turns clockwise
    angles = (iso + np.pi) % (2.0 * np.pi) - np.pi
    order = np.argsort(angles, kind="stable")
    group = np.ones(6, np.uint8)
    from forceinv.plants.mujoco.lidar import CAR_GEOM_GROUP

    group[CAR_GEOM_GROUP] = 0
    geomid = np.zeros(1, np.int32)
    ray = mujoco.mj_ray
    scans = []
    for k in range(n_scans):
        start = times[0] + k * period
        beam_times = start + emission
        bx = np.interp(beam_times, times, poses[:, 0])
        by = np.interp(beam_times, times, poses[:, 1])
        bz = np.interp(beam_times, times, poses[:, 2])
        heading = np.interp(beam_times, times, yaw) + iso
        ranges = np.empty(spec.beams)
        direction = np.zeros(3)
        origin = np.zeros(3)
        for j in range(spec.beams):
            origin[0], origin[1], origin[2] = bx[j], by[j], bz[j]
            direction[0], direction[1] = math.cos(heading[j]), math.sin(heading[j])
            ranges[j] = ray(model, data, origin, direction, group, 1, -1, geomid)
        ranges[ranges < 0] = np.nan
        ranges += spec.range_noise * rng.standard_normal(spec.beams)
        ranges[rng.random(spec.beams) < spec.dropout] = np.nan
        with np.errstate(invalid="ignore"):
            ranges[(ranges < spec.range_min) | (ranges > spec.range_max)] = np.nan
        scans.append(Scan(start, angles[order], ranges[order], offsets=emission[order]))
    truth = PoseTrajectory(times, poses[:, 0], poses[:, 1], yaw)
    boundaries = tuple(np.asarray(line) for line, _ in arena.boundaries)
    return Session(spec.name, scans, truth, spec.degenerate, {"spec": asdict(spec)}, boundaries)


# ------------------------------------------------------------------ files
def save_session(session: Session, file) -> None:
    """Write ``session`` as a ``.npz`` file (the scans' beams padded with NaN to one width)."""
    from forceinv.files import atomic_write

    scans = session.scans
    width = max(len(s) for s in scans)
    n = len(scans)
    angles, ranges, offsets = (np.full((n, width), np.nan) for _ in range(3))
    counts = np.array([len(s) for s in scans])
    for k, scan in enumerate(scans):
        m = len(scan)
        angles[k, :m], ranges[k, :m] = scan.angles, scan.ranges
        if scan.offsets is not None:
            offsets[k, :m] = scan.offsets
    with atomic_write(file, "wb") as handle:
        np.savez_compressed(
            handle, version=FORMAT_VERSION, name=session.name, times=[s.time for s in scans],
            counts=counts, angles=angles, ranges=ranges, offsets=offsets,
            truth=np.column_stack((session.truth.times, session.truth.poses)),
            degenerate=session.degenerate, meta=json.dumps(session.meta or {}),
            boundary_sizes=np.array([len(b) for b in session.boundaries], int),
            boundaries=(np.vstack(session.boundaries) if session.boundaries
                        else np.zeros((0, 2))))


def load_session(file) -> Session:
    """Read a session written by :func:`save_session`.

    Raises
    ------
    ScanError
        When the file is not a session file of this version, or its scans or
        ground truth are malformed (the message names the file).
    """
    file = FilePath(file)
    try:
        with np.load(file) as data:  # numbers only: object arrays are refused by default
            if int(data["version"]) != FORMAT_VERSION:
                raise ScanError(f"{file}: session format {int(data['version'])}, expected "
                                f"{FORMAT_VERSION}")
            arrays = {key: data[key] for key in data.files}
    except (OSError, KeyError, ValueError) as error:
        if isinstance(error, ScanError):
            raise
        raise ScanError(f"{file}: not a forceinv odometry session ({error})") from None
    scans = []
    try:
        for k, (time, count) in enumerate(zip(arrays["times"], arrays["counts"], strict=True)):
            m = int(count)
            offsets = arrays["offsets"][k, :m]
            scans.append(Scan(float(time), arrays["angles"][k, :m], arrays["ranges"][k, :m],
                              offsets=None if np.isnan(offsets).all() else offsets))
        truth = PoseTrajectory.from_poses(arrays["truth"][:, 0], arrays["truth"][:, 1:])
    except ScanError as error:
        raise ScanError(f"{file}: {error}") from None
    sizes = np.cumsum(arrays["boundary_sizes"])[:-1]
    boundaries = tuple(np.split(arrays["boundaries"], sizes)) if len(
        arrays["boundary_sizes"]) else ()
    return Session(str(arrays["name"]), scans, truth, bool(arrays["degenerate"]),
                   json.loads(str(arrays["meta"])), boundaries)


def load_csv_session(scans_file, truth_file, name: str | None = None) -> Session:
    """A recorded session from two CSV files.

    ``scans_file`` has a header and one row per beam: ``time, angle, range``
    and optionally ``offset`` (the scan's start time [s], the beam angle
    [rad, ISO counter-clockwise], the range [m], empty or ``nan`` for no
    return, the beam's delay [s]); consecutive rows with the same ``time``
    form one scan.  ``truth_file`` has ``time, x, y, yaw`` rows (the LiDAR's
    pose [s, m, m, rad]).

    Raises
    ------
    ScanError
        When a file lacks a column, holds a non-number, or its scans or poses
        are malformed (the message names the file and the row where it can).
    """
    def read(file, required):
        file = FilePath(file)
        try:
            header = file.read_text().splitlines()[0]
        except (OSError, IndexError):
            raise ScanError(f"{file}: cannot read a header line") from None
        columns = [c.strip().lower() for c in header.split(",")]
        missing = [c for c in required if c not in columns]
        if missing:
            raise ScanError(f"{file}: missing column {missing[0]!r} (has {', '.join(columns)})")
        try:
            values = np.genfromtxt(file, delimiter=",", skip_header=1, dtype=float,
                                   invalid_raise=True, filling_values=np.nan)
        except ValueError as error:
            raise ScanError(f"{file}: {error}") from None
        values = np.atleast_2d(values)
        return {c: values[:, i] for i, c in enumerate(columns)}

    beams = read(scans_file, ("time", "angle", "range"))
    poses = read(truth_file, ("time", "x", "y", "yaw"))
    times = beams["time"]
    if not np.all(np.isfinite(times)):
        raise ScanError(f"{scans_file}: row {int(np.argmax(~np.isfinite(times))) + 2} has no "
                        "scan time")
    cuts = np.flatnonzero(np.diff(times) != 0) + 1
    scans = []
    for part in np.split(np.arange(times.size), cuts):
        offsets = beams["offset"][part] if "offset" in beams else None
        try:
            scans.append(Scan(times[part[0]], beams["angle"][part], beams["range"][part],
                              offsets=offsets))
        except ScanError as error:
            raise ScanError(f"{scans_file}: rows {part[0] + 2}-{part[-1] + 2}: {error}") from None
    try:
        truth = PoseTrajectory(poses["time"], poses["x"], poses["y"], poses["yaw"])
    except ScanError as error:
        raise ScanError(f"{truth_file}: {error}") from None
    return Session(name or FilePath(scans_file).stem.removesuffix("_scans"), scans, truth,
                   False, {"source": str(scans_file)})


def load_sessions(folder, *, body_id: int | None = None, mount=None,
                  beam_offsets: bool = True) -> list[Session]:
    """Every session in ``folder``: ``*.npz`` files, ``<name>_scans.csv`` + ``<name>_truth.csv``,
    recorder sessions ``*.mcap`` and the thesis' ``lidar_stream_log<TS>.csv`` with its
    ``Telemetry_<TS>.csv`` (:mod:`forceinv.odometry.recorded`).

    ``body_id`` and ``mount`` (the LiDAR's (x [m], y [m], yaw [rad]) on the rigid body) apply
    to the recorded sessions (MCAP and thesis CSV), whose truth is a motion capture body;
    ``beam_offsets=False`` drops the MCAP scans' beam offsets
    (:func:`~forceinv.odometry.recorded.load_mcap_session`).

    Raises
    ------
    ScanError
        When the folder does not exist or holds no session (or a file is malformed).
    """
    from forceinv.odometry import recorded

    folder = FilePath(folder)
    if not folder.is_dir():
        raise ScanError(f"session folder {folder} does not exist")
    sessions = [load_session(f) for f in sorted(folder.glob("*.npz"))]
    for scans_file in sorted(folder.glob("*_scans.csv")):
        truth_file = scans_file.with_name(scans_file.name.replace("_scans.csv", "_truth.csv"))
        if not truth_file.exists():
            raise ScanError(f"{scans_file} has no ground truth {truth_file.name} beside it")
        sessions.append(load_csv_session(scans_file, truth_file))
    for file in sorted(folder.glob("*.mcap")):
        sessions.append(recorded.load_mcap_session(file, body_id=body_id, mount=mount,
                                                   beam_offsets=beam_offsets))
    for lidar_log in sorted(folder.glob("lidar_stream_log*.csv")):
        sessions.append(recorded.load_thesis_session(
            lidar_log, recorded.thesis_mocap_file(lidar_log), body_id=body_id, mount=mount))
    if not sessions:
        raise ScanError(f"no sessions in {folder}: expected *.npz files, "
                        "<name>_scans.csv with <name>_truth.csv, *.mcap recordings or "
                        "lidar_stream_log<TS>.csv with Telemetry_<TS>.csv")
    return sessions
