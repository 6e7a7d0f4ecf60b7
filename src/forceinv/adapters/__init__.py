"""Adapters to the ecosystem: the F1TENTH gym, MuJoCo's viewer (MJCF export).

* :mod:`.f1tenth`: the gym's parameter dict <-> :class:`~forceinv.params.VehicleParams`
  (also ``VehicleParams.from_f1tenth`` / ``.to_f1tenth``), its observation
  dict -> :class:`~forceinv.interfaces.Observation`, a
  :class:`~forceinv.interfaces.Command` -> its ``[steering_angle, acceleration]`` action;
* :mod:`.mjcf`: the standalone MJCF file of a preset's MuJoCo car (``forceinv mjcf``).

The CommonRoad presets (``cr_*``) are checked against the ``commonroad-vehicle-models``
package in the tests; ``docs/ecosystem.md`` shows each adapter in use.  Importing
this package imports neither MuJoCo nor the gym.
"""

from __future__ import annotations

from forceinv.adapters.f1tenth import (
    F1TENTH_DEFAULTS,
    F1TENTH_KEYS,
    OBSERVATION_KEYS,
    f1tenth_action,
    observation_from_f1tenth,
    params_from_f1tenth,
    params_to_f1tenth,
)

__all__ = ["F1TENTH_DEFAULTS", "F1TENTH_KEYS", "OBSERVATION_KEYS", "export_mjcf",
           "f1tenth_action", "observation_from_f1tenth", "params_from_f1tenth",
           "params_to_f1tenth"]


def __getattr__(name: str):
    if name == "export_mjcf":  # forceinv.plants.mujoco.mjcf needs no MuJoCo; keep it lazy anyway
        from forceinv.adapters.mjcf import export_mjcf

        return export_mjcf
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | {"export_mjcf"})
