"""Vehicle physics: tire laws and one module per model family, once per backend.

Each model module (``kinematic``, ``single_track``, ``dynamic``, ``enhanced``)
exposes ``STATE`` and ``COMMAND`` name tuples, ``pack(params)`` and the
compiled ``derivatives_packed(state, command, p)`` next to the convenient
``derivatives(state, command, params)``.  The same equations also exist as

* :mod:`forceinv.vehicle.sampling`: compiled batch rollouts without Jacobians
  (sampling controllers such as MPPI);
* :mod:`forceinv.vehicle.symbolic`: a CasADi twin for optimisation (the MPC).
  It imports CasADi, so it is not imported here: ``import forceinv.vehicle.symbolic``.

:func:`resistance_force` is the driving resistance (aero drag + rolling resistance)
every model and plant uses; :func:`limit_drive_force` the drive limit (CommonRoad's
acceleration constraints) of the single-track model and the plants.
"""

from forceinv.vehicle import dynamic, enhanced, kinematic, single_track
from forceinv.vehicle.drive_limit import limit_drive_force
from forceinv.vehicle.parameter_vector import ModelConfig, pack
from forceinv.vehicle.resistance import resistance_force

MODELS = {"kinematic": kinematic, "single_track": single_track, "dynamic": dynamic,
          "enhanced": enhanced}


def get_model(name: str):
    """A model module by name (``kinematic``, ``single_track``, ``dynamic``, ``enhanced``)."""
    try:
        return MODELS[name]
    except KeyError:
        raise ValueError(f"unknown model {name!r}; choose one of {', '.join(MODELS)}") from None


__all__ = ["MODELS", "ModelConfig", "dynamic", "enhanced", "get_model", "kinematic",
           "limit_drive_force", "pack", "resistance_force", "single_track"]
