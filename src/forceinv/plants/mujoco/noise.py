"""The error model of the synthetic inertial sensors (see :mod:`.sensors`).

Per axis, in this order: a bias that starts at ``N(0, initial_bias^2)`` and
walks by ``N(0, bias_walk^2 dt)`` between samples (a random walk,
``bias_walk`` in units/sqrt(s)); white noise ``N(0, noise^2)`` per sample;
saturation at +-``full_scale``; quantisation to the nearest multiple of
``resolution``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import GRAVITY
from forceinv.plants.mujoco.options import check_options
from forceinv.plants.mujoco.options import finite_option as _finite

DEG = math.pi / 180.0


@dataclass(frozen=True)
class ChannelNoise:
    """Error model of one three-axis channel (module docstring; units of the channel).

    Parameters
    ----------
    noise : float, default 0.0
        Standard deviation of the white noise per sample.
    bias_walk : float, default 0.0
        Bias random-walk intensity [unit/sqrt(s)].
    initial_bias : float, default 0.0
        Standard deviation of the bias at reset.
    full_scale : float, default inf
        Saturation: readings are clipped to +-full_scale.
    resolution : float, default 0.0
        Quantisation step (0: none).
    """

    noise: float = 0.0
    bias_walk: float = 0.0
    initial_bias: float = 0.0
    full_scale: float = math.inf
    resolution: float = 0.0

    def __post_init__(self) -> None:
        for name in ("noise", "bias_walk", "initial_bias", "resolution"):
            object.__setattr__(self, name, _finite("noise", name, getattr(self, name), 0.0))
        scale = self.full_scale
        try:
            scale = float(scale)
        except (TypeError, ValueError):
            raise OptionError(f"invalid noise.full_scale={scale!r}: must be a number") from None
        if math.isnan(scale) or scale <= 0.0:
            raise OptionError(f"invalid noise.full_scale={scale!r}: must be > 0 (inf: none)")
        object.__setattr__(self, "full_scale", scale)

    @classmethod
    def from_options(cls, options, owner: str = "noise") -> ChannelNoise:
        """Build from a mapping (an existing ChannelNoise passes through)."""
        if isinstance(options, cls):
            return options
        return cls(**check_options(cls, options, owner))



class NoiseStack:
    """Several three-axis channels' error models applied as one vector (one draw per step).

    ``channels`` is a sequence of :class:`ChannelNoise`; the state is one bias
    vector of ``3 * len(channels)`` entries (channel k on entries 3k..3k+2).
    """

    def __init__(self, channels):
        channels = list(channels)

        def per_axis(name):
            return np.repeat([float(getattr(c, name)) for c in channels], 3)

        self.size = 3 * len(channels)
        self.noise, self.walk_intensity = per_axis("noise"), per_axis("bias_walk")
        self.initial_bias = per_axis("initial_bias")
        self.full_scale, self.resolution = per_axis("full_scale"), per_axis("resolution")
        self._noisy = bool(self.noise.any())
        self._walks = bool(self.walk_intensity.any())
        self._clips = bool(np.isfinite(self.full_scale).any())
        self._quantised = self.resolution > 0.0
        self._quantises = bool(self._quantised.any())
        self._all_quantised = bool(self._quantised.all())
        self._step = np.where(self._quantised, self.resolution, 1.0)
        self._inverse_step = 1.0 / self._step
        self.bias = np.zeros(self.size)

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the biases at reset, N(0, initial_bias^2) per axis."""
        self.bias = (self.initial_bias * rng.standard_normal(self.size)
                     if self.initial_bias.any() else np.zeros(self.size))

    def walk(self, dt: float, rng: np.random.Generator) -> None:
        """Advance the bias random walk by ``dt`` seconds."""
        if self._walks and dt > 0.0:
            self.bias += self.walk_intensity * math.sqrt(dt) * rng.standard_normal(self.size)

    def apply(self, value: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """The reading of the true ``value``: bias, white noise, saturation, quantisation."""
        out = value + self.bias
        if self._noisy:
            out += self.noise * rng.standard_normal(self.size)
        if self._clips:
            np.minimum(out, self.full_scale, out=out)
            np.maximum(out, -self.full_scale, out=out)
        if self._all_quantised:
            out *= self._inverse_step
            np.rint(out, out=out)  # round half to even, as np.round
            out *= self._step
        elif self._quantises:
            q = self._quantised
            out[q] = np.rint(out[q] * self._inverse_step[q]) * self._step[q]
        return out


ACCEL_16G = ChannelNoise(noise=0.01, bias_walk=1e-3, initial_bias=0.02,
                         full_scale=16 * GRAVITY, resolution=32 * GRAVITY / 65536)
"""Accelerometer default: +-16 g, 16-bit; noise and bias of a consumer MEMS part (our estimate)."""
GYRO_2000DPS = ChannelNoise(noise=5e-4, bias_walk=1e-5, initial_bias=1e-3,
                            full_scale=2000 * DEG, resolution=4000 * DEG / 65536)
"""Gyroscope default: +-2000 deg/s, 16-bit; noise and bias of a consumer MEMS part (estimate)."""
IDEAL = ChannelNoise()
"""No error at all (the MuJoCo value)."""
