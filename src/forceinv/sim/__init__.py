"""Open- and closed-loop simulation.

- :func:`rollout`: a controller driving a plant along a path, logged as a :class:`Trajectory`;
- :func:`start_observation`: the car on a path's start, aligned with it;
- :func:`run_steer_step`: the open-loop steer step of ``forceinv simulate``.
"""

from forceinv.sim.rollout import (
    DIVERGENCE_THRESHOLD,
    IGNORE_TIME,
    reference_time,
    rollout,
    start_observation,
)
from forceinv.sim.steer_step import SteerStepResult, run_steer_step
from forceinv.sim.trajectory import COLUMNS, Trajectory

__all__ = ["COLUMNS", "DIVERGENCE_THRESHOLD", "IGNORE_TIME", "SteerStepResult", "Trajectory",
           "reference_time", "rollout", "run_steer_step", "start_observation"]
