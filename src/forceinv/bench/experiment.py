"""One benchmark run from a :class:`RunSpec`: path -> front end -> controller -> plant -> metrics.

A spec names everything a run depends on (controller and its options,
internal model and assumed mu, reference and speed, default or faithful
mode, plant and its friction, preset, seed), so a sweep is a list of specs
and a row of metrics per spec, and a run can be repeated exactly.  Runs
start at the path origin from rest, as in the thesis protocol (sec. 8.1).

:func:`resolve` looks every name of a spec up once (the preset, the path or
track file, the internal model with its calibration, the controller, the
plant) and returns a :class:`ResolvedRun` of concrete objects;
:func:`execute` resolves a spec and runs it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath

import numpy as np

from forceinv import control, paths
from forceinv import params as parameters
from forceinv.bench.metrics import compute_metrics
from forceinv.control.inverse_base import InverseController
from forceinv.control.model_based import ModelBasedController
from forceinv.errors import ForceinvError, OptionError, ParameterError, PathError
from forceinv.interfaces import Plant
from forceinv.internal_model import InternalModel, internal_model_names, resolve_internal_model
from forceinv.params import VehicleParams
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import reference_time, rollout, start_observation

MODES = ("default", "faithful")
ESTIMATORS = ("none", "ekf")
"""What drives the controller: the true state or the EKF estimate (:mod:`forceinv.estimation`)."""
PLANTS = ("model", "mujoco")
INTERNAL_MODELS = internal_model_names()
"""The internal-model names a spec may give (or a TOML parameter file for the enhanced model)."""
FIDELITY_LEVELS = ("kinematic", "kinematic_friction", "enhanced", "enhanced_calibrated")
"""The internal-model levels of thesis Table 12 (the fidelity suite's default)."""


@dataclass(frozen=True)
class RunSpec:
    controller: str
    path: str
    speed: float
    internal_model: str | None = None
    mu_assumed: float | None = None
    mode: str = "default"
    plant: str = "model"
    preset: str = "thesis_sedan"
    plant_mu: float | None = None
    seed: int = 0
    start_speed: float = 0.0
    distance: float | None = None
    options: tuple = field(default_factory=tuple)
    estimator: str = "none"
    odometry: str | None = None
    mocap_rate: float | None = None
    arena_width: float | None = None

    def __post_init__(self):
        if not (
            isinstance(self.speed, (int, float)) and math.isfinite(self.speed)
            and 0 < self.speed <= parameters.MAX_SPEED
        ):
            raise OptionError(f"invalid speed={self.speed!r}: must be a positive speed of at "
                              f"most {parameters.MAX_SPEED:g} m/s")
        if self.mode not in MODES:
            raise OptionError(f"invalid mode={self.mode!r}: choose {' or '.join(MODES)}")
        if self.plant not in PLANTS:
            raise OptionError(f"invalid plant={self.plant!r}: choose {' or '.join(PLANTS)}")
        if self.mu_assumed is not None and not (
            math.isfinite(self.mu_assumed) and self.mu_assumed > 0
        ):
            raise OptionError(f"invalid mu_assumed={self.mu_assumed!r}: must be > 0")
        if self.estimator not in ESTIMATORS:
            raise OptionError(f"invalid estimator={self.estimator!r}: choose "
                              f"{' or '.join(ESTIMATORS)}")
        if self.estimator != "none" and self.plant != "mujoco":
            raise OptionError(f"estimator={self.estimator!r} needs the MuJoCo plant's sensors "
                              "(plant='mujoco')")
        if self.odometry is not None:
            if self.estimator == "none":
                raise OptionError(f"odometry={self.odometry!r} feeds the EKF: it needs "
                                  "estimator='ekf'")
            odometry_method(self.odometry)
            if self.arena_width is None:
                raise OptionError(f"odometry={self.odometry!r} needs walls for the LiDAR to see: "
                                  "give arena_width (forceinv run --arena-width M)")
        if self.mocap_rate is not None:
            rate = self.mocap_rate
            if not (isinstance(rate, (int, float)) and math.isfinite(rate) and rate >= 0):
                raise OptionError(f"invalid mocap_rate={rate!r}: must be >= 0 Hz (0: none)")
            if self.estimator == "none":
                raise OptionError("mocap_rate feeds the EKF: it needs estimator='ekf'")
        if self.arena_width is not None:
            width = self.arena_width
            if not (isinstance(width, (int, float)) and math.isfinite(width) and width > 0):
                raise OptionError(f"invalid arena_width={width!r}: must be > 0 m")
            if self.plant != "mujoco":
                raise OptionError("arena_width puts walls in the MuJoCo scene: it needs "
                                  "plant='mujoco'")
        if self.plant_mu is not None and not (math.isfinite(self.plant_mu) and self.plant_mu > 0):
            raise OptionError(f"invalid plant_mu={self.plant_mu!r}: must be > 0")
        if not (math.isfinite(self.start_speed)
                and 0 <= self.start_speed <= parameters.MAX_SPEED):
            raise OptionError(f"invalid start_speed={self.start_speed!r}: must lie in "
                              f"[0, {parameters.MAX_SPEED:g}] m/s")
        if self.distance is not None and not (math.isfinite(self.distance) and self.distance > 0):
            raise OptionError(f"invalid distance={self.distance!r}: must be > 0 m")
        # the controller's keyword options as sorted (key, value) pairs: part of the run's
        # identity (run_id), so a resumed sweep never mixes runs with different options
        items = self.options.items() if isinstance(self.options, Mapping) else self.options
        try:
            options = {str(key): value for key, value in items}
        except (TypeError, ValueError):
            raise OptionError(f"invalid options={self.options!r}: expected a mapping or "
                              "(key, value) pairs") from None
        object.__setattr__(self, "options", tuple(sorted(options.items(), key=lambda kv: kv[0])))

    def run_id(self) -> str:
        """A stable key identifying the run (used to resume sweeps)."""
        fields = asdict(self)
        if fields["estimator"] == "none":  # the key of runs without one, as before it existed
            del fields["estimator"]
        for name in ("odometry", "mocap_rate", "arena_width"):  # likewise, when unset
            if fields[name] is None:
                del fields[name]
        return json.dumps(fields, sort_keys=True, default=list)

    def labels(self) -> dict:
        return {"controller": self.controller, "internal_model": self.internal_model or "",
                "path": self.path, "speed": self.speed,
                "mu_assumed": self.mu_assumed if self.mu_assumed is not None else math.nan,
                "mode": self.mode}


def _generator_call(text: str):
    """``"circle(radius=100)"`` -> ("circle", {"radius": 100.0}); plain names pass through."""
    if "(" not in text:
        return text, {}
    name, _, rest = text.partition("(")
    if not rest.endswith(")"):
        raise PathError(f"malformed path {text!r}: expected name(key=value, ...)")
    options = {}
    for item in filter(None, (part.strip() for part in rest[:-1].split(","))):
        key, sep, value = item.partition("=")
        try:
            options[key.strip()] = float(value)
        except ValueError:
            sep = ""
        if not sep:
            raise PathError(f"malformed path option {item!r} in {text!r}: expected key=number")
    return name.strip(), options


def build_path(name: str, speed: float, distance: float | None = None) -> paths.Path:
    """A generator (``ellipse``, ``circle(radius=100)``, ...) or a track file, at ``speed``.

    ``distance`` keeps only the first ``distance`` metres (an open stretch).
    """
    path = _build_full_path(name, speed)
    return path if distance is None else path.opening(distance)


def _build_full_path(name: str, speed: float) -> paths.Path:
    if paths.is_circuit(name) and not FilePath(name).exists():
        return paths.load_circuit(name, speed)
    generator, options = _generator_call(name)
    if generator in paths.names() or generator.lower() in ("figure-8",):
        try:
            return paths.make(generator, speed=speed, **options)
        except TypeError as exc:
            raise PathError(f"bad option for path {generator!r}: {exc}") from None
    if FilePath(name).suffix.lower() == ".csv" or FilePath(name).exists():
        track = paths.load_path(name)
        if np.ptp(track.v_ref) > 0:  # a race line with its own speed profile: cap it
            return track.with_speed(np.minimum(track.v_ref, speed))
        return track.with_speed(speed)
    raise PathError(
        f"unknown path {name!r}: use one of {', '.join(paths.names())}, a circuit "
        f"({', '.join(paths.circuit_names())}) or a track CSV file"
    )


def resolve_vehicle(preset) -> VehicleParams:
    """The car's parameters from a preset name or a TOML file (ParameterError otherwise)."""
    try:
        return parameters.resolve(preset)
    except ForceinvError:
        raise
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


CALIBRATED_DEFAULT_PLANTS = ("mujoco",)
"""Plants on which a controller whose own default internal model is ``enhanced`` gets
``enhanced_calibrated`` instead (the plant's car is not the preset's enhanced model)."""


def default_internal_model(controller: str, plant: str) -> str | None:
    """The internal model a run names when the user names none.

    The controller's own default (``enhanced`` for the inverse family, MAP
    and Kapania-Gerdes; ``dynamic`` for MPC and MPPI, whose plans would be
    several times slower with the enhanced model), except that on the
    MuJoCo plant ``enhanced`` becomes ``enhanced_calibrated``: the MuJoCo car's
    contact tires are far stiffer than the preset's, and the calibration
    shipped for it describes the car the controller actually drives.  None
    for controllers without an internal model.
    """
    made = control.make(controller)
    own = getattr(made, "internal_model_name", None) if made.uses_internal_model else None
    if own == "enhanced" and plant in CALIBRATED_DEFAULT_PLANTS:
        return "enhanced_calibrated"
    return own


def resolve_internal(spec: RunSpec, vehicle: VehicleParams,
                     config=None) -> InternalModel | None:
    """The internal model a spec asks for (``None``: the controller's own default).

    ``spec.internal_model`` is a name of :data:`INTERNAL_MODELS` (with the
    car's parameters; ``enhanced_calibrated`` calibrated for ``spec.plant``)
    or a TOML parameter file for the enhanced model; ``spec.mu_assumed``
    replaces its mu.  ``config``: the enhanced model's configuration from the
    spec's options.  Raises OptionError for an unknown name, ParameterError
    for a missing calibration (naming ``forceinv calibrate``).
    """
    if spec.internal_model is None and spec.mu_assumed is None:
        return None
    model = spec.internal_model or "enhanced"
    if model in INTERNAL_MODELS:
        return resolve_internal_model(model, vehicle, config, plant=spec.plant,
                                      mu=spec.mu_assumed)
    if FilePath(model).is_file():
        return resolve_internal_model("enhanced", parameters.load(model), config,
                                      mu=spec.mu_assumed)
    raise OptionError(f"unknown internal model {model!r}; choose one of "
                      f"{', '.join(INTERNAL_MODELS)} or a parameter file")


def build_controller(spec: RunSpec, vehicle: VehicleParams
                     ) -> tuple[control.Controller, InternalModel | None]:
    """The spec's controller with its options and internal model, and that internal model.

    Raises OptionError for an unknown controller or option, or an internal
    model (or assumed mu) for a controller without one; see
    :func:`resolve_internal` for the internal model's errors.
    """
    options = dict(spec.options)
    controller = control.make(spec.controller, **options)
    if spec.internal_model is None and spec.mu_assumed is None:
        return controller, None
    if not controller.uses_internal_model:
        raise OptionError(f"controller {spec.controller!r} has no internal model; "
                          "leave internal_model and mu_assumed unset for it")
    internal = resolve_internal(spec, vehicle, options.pop("internal_config", None))
    options.pop("internal_params", None)
    if isinstance(controller, (InverseController, ModelBasedController)):
        options["internal_model"] = internal
    else:  # MPC and MPPI take names until they resolve through forceinv.internal_model
        options.update(internal.controller_options())
    return control.make(spec.controller, **options), internal


def make_controller(spec: RunSpec, vehicle: VehicleParams) -> control.Controller:
    """The spec's controller with its options and internal model (see :func:`build_controller`)."""
    return build_controller(spec, vehicle)[0]


def odometry_method(text: str) -> tuple[str, dict]:
    """``"svd_icp[metric=line]"`` -> ("svd_icp", {"metric": "line"}), the name checked.

    Raises
    ------
    OptionError
        For a list, malformed brackets or a name not in :data:`forceinv.odometry.METHODS`.
    """
    from forceinv.bench.odometry import parse_methods
    from forceinv.odometry import METHODS

    methods = parse_methods(str(text))
    if len(methods) != 1 or methods[0][1] not in METHODS:
        raise OptionError(f"invalid odometry={text!r}: give one of {', '.join(METHODS)}, "
                          "optionally with settings in brackets (svd_icp[metric=line])")
    return methods[0][1], methods[0][2]


def corridor_arena(path: paths.Path, half_width: float):
    """Walls along both sides of ``path``, ``half_width`` [m] from its centre line.

    Where a boundary runs inside the corridor of another part of the path (a
    figure-8's crossing), it is cut open, so the walls never block the path.
    """
    from scipy.spatial import cKDTree

    from forceinv.plants.mujoco.arena import Arena, _chain, simplify

    thickness = 0.2
    centre = np.column_stack((path.x, path.y))
    step = max(float(np.median(np.hypot(*np.diff(centre, axis=0).T))), 1e-3)
    if step > 0.1 * half_width:  # resample so the cut follows the corridor closely
        s = np.concatenate(([0.0], np.cumsum(np.hypot(*np.diff(centre, axis=0).T))))
        fine = np.linspace(0.0, s[-1], int(s[-1] / (0.1 * half_width)) + 2)
        centre = np.column_stack((np.interp(fine, s, centre[:, 0]),
                                  np.interp(fine, s, centre[:, 1])))
    heading = np.unwrap(np.arctan2(*np.gradient(centre, axis=0)[:, ::-1].T))
    normal = np.column_stack((-np.sin(heading), np.cos(heading)))
    tree = cKDTree(centre)
    walls, lines = [], []
    for side in (1.0, -1.0):
        line = centre + side * half_width * normal
        keep = tree.query(line)[0] >= 0.97 * half_width
        if keep.all() and path.closed:
            pieces, closed = [line], True
        else:
            cuts = np.flatnonzero(np.diff(keep.astype(int))) + 1
            pieces = [p for p, k in zip(np.split(line, cuts), np.split(keep, cuts), strict=True)
                      if k[0] and len(p) >= 2]
            closed = False
        for piece in pieces:
            piece = simplify(piece, 0.02, closed)
            lines.append((piece, closed))
            walls += _chain(piece, closed, side * 0.5 * thickness, thickness)
    return Arena(tuple(walls), (), thickness, None, f"corridor {2 * half_width:g} m",
                 tuple(lines))


def make_plant(spec: RunSpec, vehicle: VehicleParams, path: paths.Path | None = None) -> Plant:
    """The spec's plant (the model plant with its seed, or MuJoCo) with its friction.

    On MuJoCo, ``spec.estimator`` adds the sensors (with ``spec.odometry`` the
    LiDAR) and ``spec.arena_width`` walls along ``path`` (default: the spec's
    reference path), see :func:`corridor_arena`.
    """
    if spec.plant == "mujoco":
        from forceinv.plants.mujoco import LidarConfig, MujocoPlant, SensorConfig
        sensors = None if spec.estimator == "none" else SensorConfig(
            lidar=LidarConfig() if spec.odometry else None, seed=spec.seed)
        arena = None
        if spec.arena_width is not None:
            path = path if path is not None else build_path(spec.path, spec.speed,
                                                            spec.distance)
            arena = corridor_arena(path, spec.arena_width)
        return MujocoPlant(vehicle, mu=1.0 if spec.plant_mu is None else spec.plant_mu,
                           sensors=sensors, arena=arena)
    plant_params = vehicle if spec.plant_mu is None else vehicle.replace(mu=spec.plant_mu)
    return ModelPlant(plant_params, seed=spec.seed)


class _SimulatedTime:
    """A run's simulated time on a :class:`~forceinv.progress.Progress` line, started at the
    first step: the set-up before it (the controller's reset, compiling) is not part of the
    rate, so the first ETA is not skewed by it."""

    def __init__(self, total: float, label: str):
        self.total, self.label = total, label
        self.bar = None

    def __call__(self, simulated_time: float) -> None:
        if self.bar is None:
            from forceinv.progress import Progress

            self.bar = Progress(self.total, self.label, unit="s", initial=simulated_time)
        else:
            self.bar.set(simulated_time)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


@dataclass(frozen=True, eq=False)
class ResolvedRun:
    """A :class:`RunSpec` resolved into the concrete objects its run needs."""

    spec: RunSpec
    """The spec (its labels and identity)."""
    vehicle: VehicleParams
    """The car's parameters (the preset)."""
    original: paths.Path
    """The reference as named by the spec (before the front end)."""
    prepared: object
    """The front end's :class:`~forceinv.planning.frontend.PreparedReference`."""
    internal_model: InternalModel | None
    """The controller's internal model (``None``: the controller's own default)."""
    controller: control.Controller
    """The controller, built with its options and internal model."""
    plant: Plant
    """The plant, with its friction and seed."""

    def execute(self, progress: bool = False):
        """Run it; returns (metrics row, trajectory, prepared reference) as :func:`execute`.

        ``progress``: report the simulated time against the time the tracked
        profile takes (:func:`expected_duration`) on stderr, through
        :class:`forceinv.progress.Progress`.
        """
        spec, prepared = self.spec, self.prepared
        initial = start_observation(prepared.tracked, speed=spec.start_speed)
        bar = _SimulatedTime(expected_duration(prepared.tracked), run_label(spec)) \
            if progress else None
        try:
            trajectory = rollout(self.plant, self.controller, prepared.tracked, self.vehicle,
                                 initial=initial, progress=bar)
        finally:
            if bar is not None:
                bar.close()
        row = compute_metrics(trajectory, self.original,
                              minimum_time=prepared.original_minimum_time, labels=spec.labels())
        step_us = trajectory.step_times * 1e6
        row.update(
            {
                "step_time_us_median": float(np.median(step_us)) if step_us.size else math.nan,
                "step_time_us_p95": float(np.percentile(step_us, 95)) if step_us.size else math.nan,
            }
        )
        row.update({"plant": spec.plant, "preset": spec.preset, "seed": spec.seed,
                    "completed": trajectory.completed, "stop_reason": trajectory.stop_reason,
                    "infeasible": prepared.report.infeasibility_reason()})
        return row, trajectory, prepared


def resolve(spec: RunSpec) -> ResolvedRun:
    """Look every name of ``spec`` up once and build the objects of its run.

    Parameters
    ----------
    spec : RunSpec

    Returns
    -------
    ResolvedRun

    Raises
    ------
    OptionError
        An unknown controller, controller option or internal model, or an
        internal model for a controller without one.
    ParameterError
        An unknown preset or bad parameter file, or a missing calibration.
    PathError
        An unknown path or a malformed path or track file.
    """
    from forceinv.planning import FrontEnd

    vehicle = resolve_vehicle(spec.preset)
    original = build_path(spec.path, spec.speed, spec.distance)
    prepared = FrontEnd(vehicle, enabled=spec.mode == "default").prepare(
        original, start_speed=spec.start_speed)
    controller, internal = build_controller(spec, vehicle)
    plant = make_plant(spec, vehicle, original)
    if spec.estimator == "ekf":
        from forceinv.estimation import EstimatingController, EstimatorSettings
        options = {}
        if spec.mocap_rate is not None:
            options["mocap_rate"] = spec.mocap_rate or None
        if spec.odometry is not None:
            options["odometry"], options["odometry_settings"] = odometry_method(spec.odometry)
        controller = EstimatingController(controller, plant,
                                          EstimatorSettings(seed=spec.seed, **options))
    return ResolvedRun(spec=spec, vehicle=vehicle, original=original, prepared=prepared,
                       internal_model=internal, controller=controller, plant=plant)


def execute(spec: RunSpec, progress: bool = False):
    """Run one spec; returns (metrics row, trajectory, prepared reference).

    ``progress``: report the simulated time on stderr while it runs (see
    :meth:`ResolvedRun.execute`).
    """
    return resolve(spec).execute(progress=progress)


def expected_duration(path: paths.Path) -> float:
    """[s] The time a run along ``path`` should take: its reference speed profile's traverse
    time (what a run's progress is measured against; the run itself may stop earlier or later).
    """
    return max(reference_time(path), 1e-3)


def run_label(spec: RunSpec) -> str:
    """A short name of a run for progress lines: controller, path (a file by its name), speed."""
    where = FilePath(spec.path).name if ("/" in spec.path or "\\" in spec.path) else spec.path
    return f"{spec.controller} on {where} at {spec.speed:g} m/s"
