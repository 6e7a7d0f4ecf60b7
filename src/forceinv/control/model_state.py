"""Observation -> state vector of a controller's internal model.

The planar internal models (dynamic, kinematic body) take the observed pose
and body velocities directly; the enhanced model also needs roll, roll rate
(a finite difference of the observed roll, as no plant measures it) and the
road-wheel steer.
"""

from __future__ import annotations

import numpy as np

from forceinv.interfaces import Observation
from forceinv.vehicle import enhanced


class ModelStateBuilder:
    """Builds ``model``'s state vector from successive observations."""

    def __init__(self, model):
        self.model = model
        self._roll_previous: tuple[float, float] | None = None

    def __call__(self, observation: Observation) -> np.ndarray:
        base = [observation.x, observation.y, observation.yaw, observation.v_x, observation.v_y,
                observation.yaw_rate]
        if self.model is enhanced:
            roll_rate = 0.0
            if self._roll_previous is not None:
                t0, roll0 = self._roll_previous
                if observation.time > t0:
                    roll_rate = (observation.roll - roll0) / (observation.time - t0)
            self._roll_previous = (observation.time, observation.roll)
            base += [observation.roll, roll_rate, observation.steer]
        return np.array(base, dtype=float)
