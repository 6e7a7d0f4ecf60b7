"""The parameters the calibration can fit: their keys, bounds, scaling and units."""

from __future__ import annotations

from dataclasses import dataclass

from forceinv.params import VehicleParams


@dataclass(frozen=True)
class FitParameter:
    """One fitted quantity: its ``VehicleParams.replace`` key, bounds, scaling and unit."""

    name: str
    key: str
    lower: float
    upper: float
    log: bool
    typical: float
    unit: str

    def value(self, params: VehicleParams) -> float:
        if self.key.startswith("tire_"):
            return float(getattr(params.tire, self.key[5:]))
        return float(getattr(params, self.key))

    def bounds(self, reference: float) -> tuple[float, float]:
        """Absolute bounds; stiffness bounds are relative to the reference (preset) value."""
        if self.name.startswith("cornering_stiffness"):
            return reference * self.lower, reference * self.upper
        return self.lower, self.upper


FIT_PARAMETERS = {p.name: p for p in (
    FitParameter("cornering_stiffness_front", "tire_cornering_stiffness_front", 0.05, 200.0, True,
                 1.0, "N/rad"),
    FitParameter("cornering_stiffness_rear", "tire_cornering_stiffness_rear", 0.05, 200.0, True,
                 1.0, "N/rad"),
    FitParameter("mu", "mu", 0.2, 3.0, False, 1.0, "-"),
    FitParameter("steer_lag", "steer_lag", 1e-3, 1.0, True, 0.05, "s"),
    FitParameter("drag_coefficient", "drag_coefficient", 0.0, 20.0, False, 0.3, "-"),
    FitParameter("rolling_resistance", "rolling_resistance", 0.0, 0.1, False, 0.01, "-"),
)}
DEFAULT_FITTED = tuple(FIT_PARAMETERS)


__all__ = ["DEFAULT_FITTED", "FIT_PARAMETERS", "FitParameter"]
