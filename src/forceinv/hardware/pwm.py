"""Pulse width <-> physical command maps of the car's servo and ESC.

A :class:`PwmMap` holds two calibrated, strictly monotone piecewise-linear tables:
steering pulse width [us] <-> road-wheel angle [rad] (ISO: positive = left) and throttle
pulse width [us] <-> drive force [N].  Both directions interpolate linearly between the
table points and clamp at the ends.  The f1tenth preset ships default tables (estimates) in
its ``[hardware.pwm]`` table::

    [hardware.pwm]
    steering_us = [1000.0, 1500.0, 2000.0]
    steering_angle = [-0.4189, 0.0, 0.4189]
    throttle_us = [...]
    drive_force = [...]
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from forceinv.errors import ParameterError
from forceinv.hardware.commands import PULSE_MAX_US, PULSE_MIN_US

__all__ = ["PwmMap", "PwmTable"]


@dataclass(frozen=True)
class PwmTable:
    """One strictly monotone piecewise-linear table: pulse width [us] <-> a physical value.

    Attributes
    ----------
    pulse_us : tuple of float
        Pulse widths, strictly increasing, within [1000, 2000].
    value : tuple of float
        The physical value at each pulse width, strictly increasing or strictly decreasing.
    name : str
        What the value is (for error messages).
    """

    pulse_us: tuple
    value: tuple
    name: str = "value"

    def __post_init__(self):
        pulse = tuple(float(p) for p in self.pulse_us)
        value = tuple(float(v) for v in self.value)
        object.__setattr__(self, "pulse_us", pulse)
        object.__setattr__(self, "value", value)
        if len(pulse) < 2 or len(pulse) != len(value):
            raise ParameterError(f"PWM table {self.name}: needs two or more points and as "
                                 f"many values as pulse widths ({len(pulse)} pulse widths, "
                                 f"{len(value)} values)")
        if not all(math.isfinite(x) for x in pulse + value):
            raise ParameterError(f"PWM table {self.name}: entries must be finite")
        if any(p < PULSE_MIN_US or p > PULSE_MAX_US for p in pulse):
            raise ParameterError(f"PWM table {self.name}: pulse widths must lie in "
                                 f"[{PULSE_MIN_US}, {PULSE_MAX_US}] us")
        if any(b <= a for a, b in zip(pulse, pulse[1:], strict=False)):
            raise ParameterError(f"PWM table {self.name}: pulse widths must be strictly "
                                 "increasing")
        steps = np.diff(value)
        if not (np.all(steps > 0) or np.all(steps < 0)):
            raise ParameterError(f"PWM table {self.name}: values must be strictly monotone")

    def to_value(self, pulse_us):
        """Physical value at a pulse width (clamped to the table's ends)."""
        return _interp(pulse_us, self.pulse_us, self.value)

    def to_pulse(self, value):
        """Pulse width [us] that gives a physical value (clamped to the table's ends)."""
        if self.value[0] < self.value[-1]:
            return _interp(value, self.value, self.pulse_us)
        return _interp(value, self.value[::-1], self.pulse_us[::-1])


def _interp(x, xs, ys):
    result = np.interp(np.asarray(x, dtype=float), xs, ys)
    return float(result) if np.ndim(result) == 0 else result


@dataclass(frozen=True)
class PwmMap:
    """Steering and throttle pulse-width maps of one car.

    Attributes
    ----------
    steering : PwmTable
        Steering pulse width [us] <-> road-wheel angle [rad].
    throttle : PwmTable
        Throttle pulse width [us] <-> drive force [N].
    """

    steering: PwmTable
    throttle: PwmTable

    def to_pulses(self, steer: float, drive_force: float) -> tuple[float, float]:
        """(throttle_us, steering_us) for a road-wheel angle [rad] and a drive force [N]."""
        return self.throttle.to_pulse(drive_force), self.steering.to_pulse(steer)

    def to_command(self, throttle_us: float, steering_us: float) -> tuple[float, float]:
        """(steer [rad], drive_force [N]) of a pair of pulse widths."""
        return self.steering.to_value(steering_us), self.throttle.to_value(throttle_us)

    @classmethod
    def from_dict(cls, table: dict, source: str = "<dict>") -> PwmMap:
        """Build from a ``[hardware.pwm]`` table (keys ``steering_us``, ``steering_angle``,
        ``throttle_us``, ``drive_force``).

        Raises
        ------
        ParameterError
            For a missing or unknown key, or an invalid table.
        """
        keys = {"steering_us", "steering_angle", "throttle_us", "drive_force"}
        if not isinstance(table, dict):
            raise ParameterError(f"{source}: [hardware.pwm] must be a table")
        missing, unknown = keys - set(table), set(table) - keys
        if missing or unknown:
            raise ParameterError(f"{source}: [hardware.pwm] needs exactly {sorted(keys)} "
                                 f"(missing {sorted(missing)}, unknown {sorted(unknown)})")
        try:
            return cls(steering=PwmTable(table["steering_us"], table["steering_angle"],
                                         "steering"),
                       throttle=PwmTable(table["throttle_us"], table["drive_force"],
                                         "throttle"))
        except (TypeError, ValueError) as exc:
            raise ParameterError(f"{source}: {exc}") from None

    @classmethod
    def from_file(cls, path) -> PwmMap:
        """Load the ``[hardware.pwm]`` table of a TOML parameter file.

        Raises
        ------
        ParameterError
            When the file is missing, not TOML, or has no valid ``[hardware.pwm]`` table.
        """
        path = Path(path)
        if not path.is_file():
            raise ParameterError(f"parameter file not found: {path}")
        try:
            data = tomllib.loads(path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
            raise ParameterError(f"{path}: not a valid TOML file ({exc})") from None
        return cls._from_data(data, str(path))

    @classmethod
    def from_preset(cls, name: str = "f1tenth") -> PwmMap:
        """Load a shipped preset's ``[hardware.pwm]`` table (f1tenth has one).

        Raises
        ------
        ParameterError
            For an unknown preset or one without PWM maps.
        """
        from forceinv.param_files import _preset_data

        return cls._from_data(_preset_data(name), f"preset {name}")

    @classmethod
    def _from_data(cls, data: dict, source: str) -> PwmMap:
        pwm = data.get("hardware", {}).get("pwm") if isinstance(data.get("hardware"),
                                                                dict) else None
        if pwm is None:
            raise ParameterError(f"{source} has no [hardware.pwm] table")
        return cls.from_dict(pwm, source)
