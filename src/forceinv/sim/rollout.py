"""Closed-loop rollout: plant + controller + path -> :class:`Trajectory`.

Stopping rule: a closed path ends after one lap (arc-length progress of the
centre of gravity >= path length); an open path (the slalom) ends when the
car passes the last point.  A run also stops when |CTE| exceeds the
divergence threshold (2 m, sec. 8.1) after the first ``ignore_time`` (0.5 s),
when a plant with an arena reports a boundary contact (sec. 8.1: "or the
simulation contacts a boundary"; ``plant.boundary_contact``), when the plant
state becomes non-finite, or at ``max_time`` (default: three times the time
the path takes at its reference speed, plus 10 s).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from forceinv.interfaces import Controller, Observation
from forceinv.paths import FrenetProjector, Path
from forceinv.sim.trajectory import COLUMNS, Trajectory

DIVERGENCE_THRESHOLD = 2.0
IGNORE_TIME = 0.5


def start_observation(path: Path, speed: float | None = None, lateral_offset: float = 0.0,
                      heading_offset: float = 0.0) -> Observation:
    """The car on the path start, aligned with it, at the path's reference speed."""
    point = path.at(0.0)
    heading = float(point.heading) + heading_offset
    normal = float(point.heading) + math.pi / 2
    speed = float(point.v_ref) if speed is None else speed
    return Observation(time=0.0, x=float(point.x) + lateral_offset * math.cos(normal),
                       y=float(point.y) + lateral_offset * math.sin(normal), yaw=heading,
                       v_x=speed)


def reference_time(path: Path) -> float:
    """Time to traverse the path at its reference speed."""
    v = np.maximum(np.asarray(path.v_ref, float), 0.1)
    ds = np.diff(path.s)
    return float(np.sum(ds / (0.5 * (v[1:] + v[:-1]))))


def rollout(
    plant,
    controller: Controller,
    path: Path,
    params,
    *,
    initial: Observation | None = None,
    dt: float | None = None,
    max_time: float | None = None,
    divergence_threshold: float = DIVERGENCE_THRESHOLD,
    ignore_time: float = IGNORE_TIME,
    stop_on_divergence: bool = True,
    keep_info: bool = True,
    progress: Callable[[float], None] | None = None,
) -> Trajectory:
    """Run ``controller`` on ``plant`` along ``path`` and log every step.

    The plant is reset to ``initial``, the controller to ``(path, params)``;
    then each step observes, asks the controller for a command and applies it
    for ``dt``, until the lap (or the open path) is done, the run diverges,
    the plant state becomes non-finite or ``max_time`` passes (see the
    module docstring).

    Parameters
    ----------
    plant : Plant
        The simulated car (:class:`~forceinv.interfaces.Plant` contract).
    controller : Controller
        The controller under test.
    path : Path
        The reference it tracks; the cross-track error is measured from it.
    params : VehicleParams
        The parameters the controller is reset with (its belief of the car).
    initial : Observation or None, default None
        Where the car starts; None: on the path start at its reference speed.
    dt : float or None, default None
        [s] Control interval; None uses the plant's ``dt``.
    max_time : float or None, default None
        [s] Longest run; None: three times the path's reference time plus 10 s.
    divergence_threshold : float, default DIVERGENCE_THRESHOLD
        [m] A run whose |CTE| exceeds it (after ``ignore_time``) has diverged.
    ignore_time : float, default IGNORE_TIME
        [s] Start-up time during which the divergence test is off.
    stop_on_divergence : bool, default True
        Stop at the first divergence, a boundary contact included (else keep
        running and only flag it).
    keep_info : bool, default True
        Keep each step's controller diagnostics in ``Trajectory.info``.
    progress : callable or None, default None
        Called after every step with the simulated time [s] reached (e.g.
        :meth:`forceinv.progress.Progress.set`); it is not part of the
        measured step time.

    Returns
    -------
    Trajectory
        The logged columns, the diagnostics, the per-step compute time and
        why the run stopped (``completed``, ``diverged``, ``stop_reason``).

    Raises
    ------
    ContractError
        When the controller or plant is used out of order.
    ObservationError
        When the plant returns a non-finite observation to the controller.
    """
    dt = plant.dt if dt is None else dt
    max_time = 3.0 * reference_time(path) + 10.0 if max_time is None else max_time
    observation = plant.reset(initial or start_observation(path))
    controller.reset(path, params)
    projector = FrenetProjector(path)
    projection = projector.reset_from_start(observation.x, observation.y, observation.yaw)
    start_progress = projection.progress
    rows: dict[str, list] = {c: [] for c in COLUMNS}
    infos: list[dict] = []
    diverged = completed = False
    reason = "max_time"
    n_steps = int(math.ceil(max_time / dt))
    step_times: list[float] = []
    for _ in range(n_steps):
        started = time.perf_counter()
        command, info = controller.step(observation)
        step_times.append(time.perf_counter() - started)
        values = (observation.time, observation.x, observation.y, observation.yaw, observation.v_x,
                  observation.v_y, observation.yaw_rate, observation.steer, observation.roll,
                  command.steer, command.drive_force, projection.index,
                  projection.progress - start_progress, projection.cross_track_error,
                  projection.heading_error, projection.v_ref)
        for column, value in zip(COLUMNS, values, strict=True):
            rows[column].append(float(value))
        if keep_info:
            infos.append(info)
        try:
            observation = plant.step(command, dt)
        except FloatingPointError:
            diverged, reason = True, "nonfinite_state"
            break
        if progress is not None:
            progress(observation.time)
        projection = projector.project(observation.x, observation.y, observation.yaw)
        travelled = projection.progress - start_progress
        if getattr(plant, "boundary_contact", False):
            diverged = True
            if stop_on_divergence:
                reason = "boundary_contact"
                break
        if (abs(projection.cross_track_error) > divergence_threshold
                and observation.time > ignore_time):
            diverged = True
            if stop_on_divergence:
                reason = "diverged"
                break
        if travelled >= path.length - (0.0 if path.closed else 0.5 * path.spacing):
            completed, reason = True, "completed"
            break
    columns = {c: np.asarray(v, float) for c, v in rows.items()}
    return Trajectory(
        columns=columns,
        info=infos,
        step_times=np.asarray(step_times),
        path_name=path.name,
        controller=getattr(controller, "name", type(controller).__name__),
        completed=completed,
        diverged=diverged,
        stop_reason=reason,
    )
