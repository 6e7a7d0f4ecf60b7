"""Friction-budget screen of a demanded motion (thesis sec. 6.6 and 8.4).

Before any controller runs, ask whether the reference path *and its speed*
fit the vehicle: a point-mass that follows the path at the demanded speed
``v(s)`` needs

- lateral acceleration ``a_y = v^2 kappa`` (signed, ISO: positive = left),
- longitudinal acceleration ``a_x = v dv/ds = d(v^2/2)/ds``,

and the tires can supply at most ``mu g`` in any direction (the friction
circle), so the friction utilisation is ``sqrt(a_x^2 + a_y^2) / (mu g)``.
Independently of speed, the steering limit bounds the curvature a kinematic
bicycle can follow: ``|kappa| <= kappa_max = tan(steer_max) / L``, i.e. the
radius must not fall below ``params.min_turn_radius``.

:func:`friction_report` evaluates all of this per path sample and condenses it
into a :class:`FrictionReport` whose :meth:`~FrictionReport.describe` is the
sentence the CLI and the benchmark report print for an infeasible cell.

Two thresholds are kept apart on purpose: ``exceeds_friction`` means the
demand is physically impossible (utilisation above 1, beyond ``mu g``);
``exceeds_margin`` means it uses more than the planning margin (by default
90 % of the budget), which the speed profile of
:mod:`forceinv.planning.speed_profile` never does.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import GRAVITY, VehicleParams
from forceinv.paths import Path

DEFAULT_MARGIN = 0.9
"""Share of the friction budget a planned reference may use (utilisation margin)."""


def check_margin(margin: float, name: str = "margin") -> float:
    """Return ``margin`` as a float in (0, 1], or raise OptionError naming it."""
    try:
        value = float(margin)
    except (TypeError, ValueError):
        raise OptionError(f"{name} must be a number in (0, 1], got {margin!r}") from None
    if not (math.isfinite(value) and 0.0 < value <= 1.0):
        raise OptionError(f"{name} must lie in (0, 1] (share of the friction budget mu*g), "
                          f"got {margin!r}")
    return value


def demanded_speed(path: Path, speed=None) -> np.ndarray:
    """The speed demand on ``path``'s samples: ``path.v_ref`` (None), a constant or a
    per-sample array.
    """
    if speed is None:
        return np.array(path.v_ref, dtype=np.float64)
    values = np.asarray(speed, dtype=np.float64)
    if values.ndim == 0:
        values = np.full(len(path), float(values))
    if values.shape != (len(path),):
        raise ValueError(
            f"speed must be a scalar or one value per path sample ({len(path)}), "
            f"got shape {values.shape}"
        )
    if not np.all(np.isfinite(values)) or np.any(values < 0.0):
        raise ValueError("speed must be finite and non-negative")
    return values


def segment_lengths(path: Path) -> np.ndarray:
    """Arc length of each segment: ``len(path)`` of them when closed (the last closes
    the loop), else ``len - 1``.
    """
    ds = np.diff(path.s)
    if path.closed:
        ds = np.append(ds, path.length - (path.s[-1] - path.s[0]))
    return ds


def longitudinal_demand(path: Path, speed: np.ndarray) -> np.ndarray:
    """Per-sample ``a_x = d(v^2/2)/ds`` by central differences (periodic on a closed
    path, one-sided at open ends).
    """
    half_v2 = 0.5 * np.asarray(speed, dtype=np.float64) ** 2
    if path.closed:
        ds = segment_lengths(path)  # ds[i] joins sample i to i+1 (mod n)
        ahead = np.roll(half_v2, -1) - half_v2
        behind = half_v2 - np.roll(half_v2, 1)
        ds_behind = np.roll(ds, 1)
        # Non-uniform central difference (exact for a quadratic): weights by the opposite spacing.
        return (ahead / ds * ds_behind + behind / ds_behind * ds) / (ds + ds_behind)
    return np.gradient(half_v2, path.s)


def curvature_limit(params: VehicleParams) -> float:
    """Kinematic steering-limit curvature ``kappa_max = tan(steer_max) / L`` [1/m]."""
    return math.tan(params.steer_max) / params.wheelbase


def _read_only(array: np.ndarray) -> np.ndarray:
    array = np.array(array)
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class FrictionReport:
    """Per-sample demand of ``path`` at ``speed`` and its summary (SI units, ``*_g`` in units of g).

    Arrays have one value per path sample. ``utilisation`` is
    ``sqrt(a_x^2 + a_y^2) / (mu g)``; ``exceeds_friction`` flags utilisation
    above 1 (beyond the physical budget), ``exceeds_margin`` above
    ``margin``; ``exceeds_steering`` flags ``|kappa| > kappa_max``;
    ``exceeds_drive`` flags a longitudinal demand outside
    ``[accel_min, accel_max]``.
    """

    path_name: str
    s: np.ndarray
    speed: np.ndarray
    curvature: np.ndarray
    lateral_accel: np.ndarray
    longitudinal_accel: np.ndarray
    utilisation: np.ndarray
    exceeds_friction: np.ndarray
    exceeds_margin: np.ndarray
    exceeds_steering: np.ndarray
    exceeds_drive: np.ndarray
    mu: float
    margin: float
    kappa_max: float
    min_turn_radius: float
    steer_max: float
    accel_min: float
    accel_max: float

    # ------------------------------------------------------------------ summary
    @property
    def friction_budget(self) -> float:
        """``mu g`` [m/s^2]."""
        return self.mu * GRAVITY

    @property
    def max_utilisation(self) -> float:
        return float(np.max(self.utilisation))

    @property
    def max_utilisation_s(self) -> float:
        """Arc length where the utilisation peaks [m]."""
        return float(self.s[int(np.argmax(self.utilisation))])

    @property
    def max_lateral_g(self) -> float:
        """Largest ``|a_y|`` in units of g."""
        return float(np.max(np.abs(self.lateral_accel))) / GRAVITY

    @property
    def max_lateral_s(self) -> float:
        """Arc length of the largest lateral demand [m]."""
        return float(self.s[int(np.argmax(np.abs(self.lateral_accel)))])

    @property
    def max_longitudinal_g(self) -> float:
        """Largest ``|a_x|`` in units of g."""
        return float(np.max(np.abs(self.longitudinal_accel))) / GRAVITY

    @property
    def max_abs_curvature(self) -> float:
        return float(np.max(np.abs(self.curvature)))

    @property
    def min_radius(self) -> float:
        """Tightest radius of the path [m] (inf for a straight line)."""
        kappa = self.max_abs_curvature
        return math.inf if kappa == 0.0 else 1.0 / kappa

    @property
    def infeasible(self) -> np.ndarray:
        """Per-sample flag: beyond the friction budget or the steering limit."""
        return self.exceeds_friction | self.exceeds_steering

    @property
    def infeasible_fraction(self) -> float:
        """Share of samples (= of arc length, samples are even in s) that are infeasible."""
        return float(np.mean(self.infeasible))

    @property
    def friction_infeasible_fraction(self) -> float:
        return float(np.mean(self.exceeds_friction))

    @property
    def margin_exceeded_fraction(self) -> float:
        return float(np.mean(self.exceeds_margin))

    @property
    def steering_infeasible_fraction(self) -> float:
        return float(np.mean(self.exceeds_steering))

    @property
    def feasible(self) -> bool:
        """True when no sample exceeds the friction budget or the steering limit."""
        return not bool(np.any(self.infeasible))

    def infeasibility_reason(self) -> str:
        """ "friction", "steering", "friction+steering" or "" (feasible): for benchmark tables."""
        reasons = [
            name
            for name, fraction in (
                ("friction", self.friction_infeasible_fraction),
                ("steering", self.steering_infeasible_fraction),
            )
            if fraction > 0.0
        ]
        return "+".join(reasons)

    def summary(self) -> dict:
        """The scalar summary as a flat dict (for benchmark tables)."""
        return {
            "path": self.path_name,
            "max_speed": float(np.max(self.speed)),
            "max_lateral_g": self.max_lateral_g,
            "max_lateral_s": self.max_lateral_s,
            "max_longitudinal_g": self.max_longitudinal_g,
            "max_utilisation": self.max_utilisation,
            "max_utilisation_s": self.max_utilisation_s,
            "friction_budget_g": self.mu,
            "margin": self.margin,
            "min_radius": self.min_radius,
            "min_turn_radius": self.min_turn_radius,
            "infeasible_fraction": self.infeasible_fraction,
            "friction_infeasible_fraction": self.friction_infeasible_fraction,
            "margin_exceeded_fraction": self.margin_exceeded_fraction,
            "steering_infeasible_fraction": self.steering_infeasible_fraction,
            "feasible": self.feasible,
        }

    def _speed_words(self) -> str:
        low, high = float(np.min(self.speed)), float(np.max(self.speed))
        if math.isclose(low, high, rel_tol=1e-6, abs_tol=1e-9):
            return f"at {high:.1f} m/s"
        return f"at {low:.1f}-{high:.1f} m/s"

    def describe(self) -> str:
        """One or two human-readable sentences (degrees only here, at the user boundary)."""
        name = self.path_name or "path"
        margin_g = self.margin * self.mu
        parts = [
            f"{name} {self._speed_words()} demands {self.max_lateral_g:.2f} g laterally "
            f"at s = {self.max_lateral_s:.1f} m (friction budget {self.mu:.2f} g, "
            f"planning margin {margin_g:.2f} g); peak utilisation {self.max_utilisation:.0%}"
        ]
        if self.max_longitudinal_g > 1e-9:
            parts[0] += f", longitudinal demand up to {self.max_longitudinal_g:.2f} g"
        if np.any(self.exceeds_friction):
            parts.append(
                f"{self.friction_infeasible_fraction:.0%} of the path exceeds the friction budget"
            )
        elif np.any(self.exceeds_margin):
            parts.append(
                f"within the friction budget but {self.margin_exceeded_fraction:.0%} of the path "
                f"exceeds the {self.margin:.0%} planning margin"
            )
        else:
            parts.append("within the friction budget")
        if np.any(self.exceeds_steering):
            parts.append(
                f"its {self.min_radius:.1f} m tightest radius is below the "
                f"{self.min_turn_radius:.1f} m kinematic "
                f"minimum (steer limit {math.degrees(self.steer_max):.1f} deg) on "
                f"{self.steering_infeasible_fraction:.0%} of the path"
            )
        if np.any(self.exceeds_drive):
            parts.append(
                f"its speed changes need more than the drive/brake limits "
                f"[{self.accel_min:.1f}, {self.accel_max:.1f}] m/s^2"
            )
        return "; ".join(parts) + "."

    def __str__(self) -> str:
        return self.describe()


def friction_report(
    path: Path, params: VehicleParams, speed=None, margin: float = DEFAULT_MARGIN
) -> FrictionReport:
    """Screen the demand of following ``path`` at ``speed`` against the friction budget
    and the steering limit.

    ``speed``: None (use ``path.v_ref``), a constant [m/s] or one value per
    sample. ``margin`` (0, 1]: the planning share of ``mu g`` used for the
    ``exceeds_margin`` flag. Accelerations are those of a point mass on the
    path (thesis sec. 6.6's tire-utilisation check, without load transfer).
    """
    margin = check_margin(margin)
    if not isinstance(params, VehicleParams):
        raise ValueError(f"params must be a VehicleParams, got {type(params).__name__}")
    v = demanded_speed(path, speed)
    curvature = np.array(path.curvature, dtype=np.float64)
    lateral = v**2 * curvature
    longitudinal = longitudinal_demand(path, v)
    budget = params.mu * GRAVITY
    utilisation = np.hypot(lateral, longitudinal) / budget
    kappa_max = curvature_limit(params)
    tolerance = 1e-9
    return FrictionReport(
        path_name=path.name,
        s=_read_only(path.s),
        speed=_read_only(v),
        curvature=_read_only(curvature),
        lateral_accel=_read_only(lateral),
        longitudinal_accel=_read_only(longitudinal),
        utilisation=_read_only(utilisation),
        exceeds_friction=_read_only(utilisation > 1.0 + tolerance),
        exceeds_margin=_read_only(utilisation > margin + tolerance),
        exceeds_steering=_read_only(np.abs(curvature) > kappa_max * (1.0 + tolerance)),
        exceeds_drive=_read_only(
            (longitudinal > params.accel_max + tolerance)
            | (longitudinal < params.accel_min - tolerance)
        ),
        mu=float(params.mu),
        margin=margin,
        kappa_max=kappa_max,
        min_turn_radius=float(params.min_turn_radius),
        steer_max=float(params.steer_max),
        accel_min=float(params.accel_min),
        accel_max=float(params.accel_max),
    )
