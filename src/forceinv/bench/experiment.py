"""One benchmark run from a :class:`RunSpec`: path -> front end -> controller -> plant -> metrics.

A spec names everything a run depends on (controller and its options,
internal model and assumed mu, reference and speed, default or faithful
mode, plant and its friction, preset, seed), so a sweep is a list of specs
and a row of metrics per spec, and a run can be repeated exactly.  Runs
start at the path origin from rest, as in the thesis protocol (sec. 8.1).
"""

from __future__ import annotations

import json
import math

import numpy as np
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath

from forceinv import control, paths
from forceinv import params as parameters
from forceinv.bench.metrics import compute_metrics
from forceinv.errors import OptionError, PathError
from forceinv.params import VehicleParams
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout, start_observation

MODES = ("default", "faithful")
PLANTS = ("model", "mujoco")
INTERNAL_MODELS = ("kinematic", "kinematic_friction", "dynamic", "enhanced", "enhanced_calibrated")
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

    def __post_init__(self):
        if not (isinstance(self.speed, (int, float)) and math.isfinite(self.speed) and self.speed > 0):
            raise OptionError(f"invalid speed={self.speed!r}: must be a positive number of m/s")
        if self.mode not in MODES:
            raise OptionError(f"invalid mode={self.mode!r}: choose {' or '.join(MODES)}")
        if self.plant not in PLANTS:
            raise OptionError(f"invalid plant={self.plant!r}: choose {' or '.join(PLANTS)}")
        if self.mu_assumed is not None and not (math.isfinite(self.mu_assumed) and self.mu_assumed > 0):
            raise OptionError(f"invalid mu_assumed={self.mu_assumed!r}: must be > 0")
        if self.plant_mu is not None and not (math.isfinite(self.plant_mu) and self.plant_mu > 0):
            raise OptionError(f"invalid plant_mu={self.plant_mu!r}: must be > 0")
        if not (math.isfinite(self.start_speed) and self.start_speed >= 0):
            raise OptionError(f"invalid start_speed={self.start_speed!r}: must be >= 0")
        if self.distance is not None and not (math.isfinite(self.distance) and self.distance > 0):
            raise OptionError(f"invalid distance={self.distance!r}: must be > 0 m")

    def run_id(self) -> str:
        """A stable key identifying the run (used to resume sweeps)."""
        return json.dumps(asdict(self), sort_keys=True, default=list)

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
    raise PathError(f"unknown path {name!r}: use one of {', '.join(paths.names())} or a track CSV file")


def internal_params(spec: RunSpec, vehicle: VehicleParams) -> VehicleParams:
    """The parameters the controller's internal model believes in."""
    believed = vehicle
    if spec.internal_model == "enhanced_calibrated":
        from forceinv.bench.calibration_store import calibrated_params
        believed = calibrated_params(spec.preset, spec.plant)
    if spec.mu_assumed is not None:
        believed = believed.replace(mu=spec.mu_assumed)
    return believed


def make_controller(spec: RunSpec, vehicle: VehicleParams) -> control.Controller:
    options = dict(spec.options)
    controller = control.make(spec.controller, **options)
    if spec.internal_model is not None or spec.mu_assumed is not None:
        if not controller.uses_internal_model:
            raise OptionError(f"controller {spec.controller!r} has no internal model; "
                              "leave internal_model and mu_assumed unset for it")
        model = spec.internal_model or "enhanced"
        if model not in INTERNAL_MODELS and not FilePath(model).is_file():
            raise OptionError(f"unknown internal model {model!r}; choose one of "
                              f"{', '.join(INTERNAL_MODELS)} or a parameter file")
        if FilePath(model).is_file():
            options.update(internal_model="enhanced", internal_params=parameters.load(model))
        else:
            name = "enhanced" if model == "enhanced_calibrated" else model
            options.update(internal_model=name, internal_params=internal_params(spec, vehicle))
        controller = control.make(spec.controller, **options)
    return controller


def make_plant(spec: RunSpec, vehicle: VehicleParams):
    if spec.plant == "mujoco":
        from forceinv.plants.mujoco import MujocoPlant
        return MujocoPlant(vehicle, mu=1.0 if spec.plant_mu is None else spec.plant_mu)
    plant_params = vehicle if spec.plant_mu is None else vehicle.replace(mu=spec.plant_mu)
    return ModelPlant(plant_params, seed=spec.seed)


def execute(spec: RunSpec):
    """Run one spec; returns (metrics row, trajectory, prepared reference)."""
    from forceinv.planning import FrontEnd

    vehicle = parameters.resolve(spec.preset)
    original = build_path(spec.path, spec.speed, spec.distance)
    front_end = FrontEnd(vehicle, enabled=spec.mode == "default")
    prepared = front_end.prepare(original, start_speed=spec.start_speed)
    controller = make_controller(spec, vehicle)
    plant = make_plant(spec, vehicle)
    initial = start_observation(prepared.tracked, speed=spec.start_speed)
    trajectory = rollout(plant, controller, prepared.tracked, vehicle, initial=initial)
    row = compute_metrics(trajectory, original, minimum_time=prepared.original_minimum_time,
                          labels=spec.labels())
    step_us = trajectory.step_times * 1e6
    row.update({"step_time_us_median": float(np.median(step_us)) if step_us.size else math.nan,
                "step_time_us_p95": float(np.percentile(step_us, 95)) if step_us.size else math.nan})
    row.update({"plant": spec.plant, "preset": spec.preset, "seed": spec.seed,
                "completed": trajectory.completed, "stop_reason": trajectory.stop_reason,
                "infeasible": prepared.report.infeasibility_reason()})
    return row, trajectory, prepared
