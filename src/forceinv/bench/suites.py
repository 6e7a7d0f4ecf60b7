"""The benchmark suites of thesis sec. 8 as lists of run specs.

* ``fidelity`` (Table 12): internal models x controllers x the 4x4 grid;
* ``mu`` (Table 14): assumed mu in {1.0, 0.8, 0.6, 0.5} of the enhanced
  internal model, plant mu 1.0;
* ``single`` (Table 11): the ellipse at 7 m/s, every controller;
* ``circuits``: every bundled real circuit (and any folder of TUMFTM-format
  centre lines) at the friction-limited speed, one lap from a standing start,
  for Stanley, pure pursuit, the curvature-feedback inverse and MPC;
* ``speed`` (Table 13): matched speed tracking at 1 / 4 / 7 / 10 m/s on a
  circle of radius 100 m and an ellipse of semi-axes 100 m x 50 m (the
  thesis labels its regimes at R = 100 m: a_y = v^2 / R = 0.01, 0.16, 0.49,
  1.0 m/s^2), each run over the first ``SPEED_RUN_TIME`` seconds of the
  reference (a whole 628 m lap at 1 m/s would take ten minutes) from the
  reference speed.

Geometric controllers have no internal model: they run once per cell and
their row is the same at every model level (as in the thesis table).
"""

from __future__ import annotations

from pathlib import Path as FilePath

from forceinv import control, paths
from forceinv.bench.experiment import FIDELITY_LEVELS, RunSpec, default_internal_model
from forceinv.errors import OptionError

PATHS = ("ellipse", "circle", "figure8", "slalom")
SPEEDS = (4.0, 5.5, 7.0, 8.5)
MUS = (1.0, 0.8, 0.6, 0.5)
QUICK_PATHS = ("ellipse", "slalom")
QUICK_SPEEDS = (7.0, 8.5)
OPTIMISATION = ("mpc", "mppi")
SPEED_CONTROLLERS = (
    "stanley",
    "body_accel_inverse",
    "curvature_feedback_inverse",
    "mpc",
    "mppi",
    "map",
)
SPEED_SPEEDS = (1.0, 4.0, 7.0, 10.0)
SPEED_PATHS = ("circle(radius=100)", "ellipse(semi_major=100,semi_minor=50)")
SPEED_RUN_TIME = 30.0
CIRCUIT_CONTROLLERS = ("stanley", "pure_pursuit", "curvature_feedback_inverse", "mpc")
CIRCUIT_SPEED = 60.0
"""Speed cap of the circuit laps [m/s]: above what the sedan reaches on any straight, so
the front end's achievable profile (the friction-limited speed) sets the pace."""


def default_controllers() -> list[str]:
    """Every registered controller except the optimisation baselines (MPC, MPPI)."""
    return [name for name in control.names() if name not in OPTIMISATION]


def _split(controllers):
    model_based, geometric = [], []
    for name in controllers:
        (model_based if control.controller_class(name).uses_internal_model
         else geometric).append(name)
    return model_based, geometric


def grid(paths=PATHS, speeds=SPEEDS, quick=False):
    if quick:
        paths = [p for p in paths if p in QUICK_PATHS] or list(paths)[:2]
        speeds = [v for v in speeds if v in QUICK_SPEEDS] or list(speeds)[:2]
    return [(path, speed) for path in paths for speed in speeds]


def fidelity(
    controllers=None,
    internal_models=FIDELITY_LEVELS,
    paths=PATHS,
    speeds=SPEEDS,
    modes=("default",),
    plant="model",
    preset="thesis_sedan",
    quick=False,
) -> list[RunSpec]:
    model_based, geometric = _split(controllers or default_controllers())
    specs = []
    for mode in modes:
        for path, speed in grid(paths, speeds, quick):
            for name in geometric:
                specs.append(RunSpec(name, path, speed, mode=mode, plant=plant, preset=preset))
            for model in internal_models:
                for name in model_based:
                    specs.append(RunSpec(name, path, speed, internal_model=model, mode=mode,
                                         plant=plant, preset=preset))
    return specs


def mu_sensitivity(controllers=None, mus=MUS, paths=PATHS, speeds=SPEEDS, modes=("default",),
                   plant="model", preset="thesis_sedan", quick=False) -> list[RunSpec]:
    model_based, _ = _split(controllers or default_controllers())
    return [
        RunSpec(
            name,
            path,
            speed,
            internal_model="enhanced",
            mu_assumed=mu,
            mode=mode,
            plant=plant,
            preset=preset,
            plant_mu=1.0,
        )
        for mode in modes
        for path, speed in grid(paths, speeds, quick)
        for mu in mus
        for name in model_based
    ]


def single(controllers=None, modes=("default",), plant="model", preset="thesis_sedan",
           internal_model="enhanced") -> list[RunSpec]:
    model_based, geometric = _split(controllers or default_controllers())
    specs = []
    for mode in modes:
        specs += [
            RunSpec(name, "ellipse", 7.0, mode=mode, plant=plant, preset=preset)
            for name in geometric
        ]
        specs += [
            RunSpec(
                name,
                "ellipse",
                7.0,
                internal_model=internal_model,
                mode=mode,
                plant=plant,
                preset=preset,
            )
            for name in model_based
        ]
    return specs


def speed_tracking(
    controllers=SPEED_CONTROLLERS,
    speeds=SPEED_SPEEDS,
    paths=SPEED_PATHS,
    modes=("default",),
    plant="model",
    preset="thesis_sedan",
    quick=False,
) -> list[RunSpec]:
    """Table 13: each controller at each speed on the R = 100 m references, 30 s each."""
    if quick:
        speeds = list(speeds)[1:3] or list(speeds)
    model_based, geometric = _split(controllers)
    specs = []
    for mode in modes:
        for path in paths:
            for speed in speeds:
                distance = max(speed * SPEED_RUN_TIME, 20.0)
                common = dict(
                    mode=mode, plant=plant, preset=preset, start_speed=speed, distance=distance
                )
                specs += [RunSpec(name, path, speed, **common) for name in geometric]
                # MPC and MPPI keep their own default internal model (the dynamic single
                # track: the enhanced one makes an MPPI plan ~3x slower)
                specs += [
                    RunSpec(
                        name,
                        path,
                        speed,
                        internal_model=None if name in OPTIMISATION else "enhanced",
                        **common,
                    )
                    for name in model_based
                ]
    return specs


def circuit_files(folder) -> list[str]:
    """The TUMFTM-format centre lines (``*.csv``) in ``folder``, sorted (OptionError if none)."""
    folder = FilePath(folder)
    if not folder.is_dir():
        raise OptionError(f"--tracks {folder}: not a folder")
    files = sorted(str(file) for file in folder.glob("*.csv"))
    if not files:
        raise OptionError(f"--tracks {folder}: no .csv track files in it")
    return files


def circuits(controllers=CIRCUIT_CONTROLLERS, tracks=None, speed=CIRCUIT_SPEED,
             modes=("default",), plant="model", preset="thesis_sedan") -> list[RunSpec]:
    """Each controller on each circuit: one lap at the friction-limited speed.

    ``tracks``: circuit names or track files (default: the bundled circuits).
    Model-based controllers use their default internal model on ``plant``
    (:func:`~forceinv.bench.experiment.default_internal_model`:
    ``enhanced_calibrated`` for the inverse family on MuJoCo).
    """
    tracks = list(tracks) if tracks else paths.bundled_circuits()
    specs = []
    for mode in modes:
        for track in tracks:
            for name in controllers:
                specs.append(RunSpec(name, track, speed,
                                     internal_model=default_internal_model(name, plant),
                                     mode=mode, plant=plant, preset=preset))
    return specs
