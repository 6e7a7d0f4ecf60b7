"""Simulation windows: the logged manoeuvres cut into short runs of the enhanced model.

The channels compared (v_x, v_y, yaw rate, road-wheel steer), the window
horizons, :class:`Windows` and how they are cut from logs (:func:`make_windows`,
:func:`steady_windows`), the compiled simulation of every window from its
logged start (:func:`simulate_windows`) and the per-channel scales the errors
are divided by (:func:`channel_scales`).  The fit that uses them is
:mod:`forceinv.calibration.fit`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit, prange

from forceinv.calibration.manoeuvres import ManoeuvreLog
from forceinv.params import VehicleParams
from forceinv.vehicle import enhanced
from forceinv.vehicle.integrators import rk4_step
from forceinv.vehicle.parameter_vector import ModelConfig

CHANNELS = ("v_x", "v_y", "yaw_rate", "steer")
CHANNEL_UNITS = {"v_x": "m/s", "v_y": "m/s", "yaw_rate": "rad/s", "steer": "rad"}
_CHANNEL_STATE = np.array([enhanced.V_X, enhanced.V_Y, enhanced.YAW_RATE, enhanced.STEER])
DEFAULT_HORIZON = 0.2
"""Fit windows [s]: short, close to the one-step use of an inverse controller's model."""
EVAL_HORIZON = 1.0
"""Windows of the reported errors [s]: a longer prediction, independent of the fit's choice."""
DEFAULT_STRIDE = None
"""Window spacing [s]; None: the horizon (windows tile the logs, no overlap)."""
DEFAULT_EVERY = 5


@dataclass(frozen=True)
class Windows:
    """Simulation windows cut from a list of logs (all at one dt)."""

    states: np.ndarray  # concatenated log states
    commands: np.ndarray  # concatenated commands, row k drives state k -> k+1
    starts: np.ndarray  # row of each window's initial state
    targets: np.ndarray  # (windows, samples, channels) logged channels
    origins: np.ndarray  # (windows, channels) the channels at each window start
    kinds: tuple  # manoeuvre kind of each window
    n_steps: int
    every: int
    dt: float

    @property
    def count(self) -> int:
        return int(self.starts.shape[0])


def make_windows(logs: list[ManoeuvreLog], horizon: float = DEFAULT_HORIZON,
                 stride: float | None = DEFAULT_STRIDE, every: int = DEFAULT_EVERY) -> Windows:
    """Cut ``logs`` into windows of ``horizon`` s every ``stride`` s (default: the
    horizon), compared with the model every ``every`` steps."""
    if not logs:
        raise ValueError("no manoeuvre logs to fit: give at least one")
    dts = {round(log.dt, 12) for log in logs}
    if len(dts) != 1:
        raise ValueError(f"all logs must share one dt, got {sorted(dts)}")
    dt = logs[0].dt
    stride = horizon if stride is None else stride
    if not (horizon > 0 and stride > 0 and every >= 1):
        raise ValueError(f"invalid windows horizon={horizon!r}, stride={stride!r}, every={every!r}")
    every = int(every)
    n_steps = max(every, int(round(horizon / dt / every)) * every)
    stride_steps = max(1, int(round(stride / dt)))
    states, commands, starts, kinds = [], [], [], []
    offset = 0
    for log in logs:
        n = log.commands.shape[0]
        if log.states.shape[0] != n + 1:
            raise ValueError(f"log {log.name}: {log.states.shape[0]} states for {n} commands")
        if not (np.all(np.isfinite(log.states)) and np.all(np.isfinite(log.commands))):
            raise ValueError(f"log {log.name} has non-finite values")
        states.append(log.states)
        commands.append(np.vstack([log.commands, np.zeros((1, 2))]))
        for s in range(0, n - n_steps + 1, stride_steps):
            starts.append(offset + s)
            kinds.append(log.spec.kind)
        offset += n + 1
    if not starts:
        raise ValueError(f"every log is shorter than the {horizon} s window")
    states = np.vstack(states)
    commands = np.vstack(commands)
    starts = np.array(starts, dtype=np.int64)
    samples = starts[:, None] + every * np.arange(1, n_steps // every + 1)[None, :]
    targets = states[samples][:, :, _CHANNEL_STATE]
    origins = states[starts][:, _CHANNEL_STATE]
    return Windows(states, commands, starts, targets, origins, tuple(kinds), n_steps, every, dt)


@njit(parallel=True)
def _simulate_windows(kernel, states, commands, starts, n_steps, every, channels, p, dt):
    n_out = n_steps // every
    out = np.empty((starts.shape[0], n_out, channels.shape[0]))
    for w in prange(starts.shape[0]):
        start = starts[w]
        state = states[start].copy()
        j = 0
        for k in range(n_steps):
            state = rk4_step(kernel, state, commands[start + k], p, dt)
            if (k + 1) % every == 0:
                for c in range(channels.shape[0]):
                    out[w, j, c] = state[channels[c]]
                j += 1
    return out


def simulate_windows(
    params: VehicleParams, windows: Windows, config: ModelConfig | None = None
) -> np.ndarray:
    """The enhanced model's channels over every window, shape of ``windows.targets``."""
    p = enhanced.pack(params, config)
    with np.errstate(all="ignore"):
        out = _simulate_windows(
            enhanced.derivatives_packed,
            windows.states,
            windows.commands,
            windows.starts,
            windows.n_steps,
            windows.every,
            _CHANNEL_STATE,
            p,
            windows.dt,
        )
    return out


def channel_scales(windows: Windows) -> np.ndarray:
    """RMS change of each channel over a window (the 'predict no change' error)."""
    change = windows.targets - windows.origins[:, None, :]
    rms = np.sqrt(np.mean(change**2, axis=(0, 1)))
    return np.maximum(rms, 1e-6)


STEADY_HORIZON = 2.0
"""Steady-state windows: the last this many seconds of every complete circle [s]."""


def steady_windows(
    logs: list[ManoeuvreLog], horizon: float = STEADY_HORIZON, every: int = DEFAULT_EVERY
) -> Windows | None:
    """One long window over the end of each complete (not truncated) circle.

    Started from the logged state ``horizon`` before the end, the model
    settles to its own steady state; comparing it with the plant's is the
    classic steady-state cornering fit (steer vs yaw rate and body slip),
    which short windows alone weigh too little.  None when no circle is long
    enough.
    """
    circles = [
        log
        for log in logs
        if log.spec.kind == "circle" and not log.truncated and log.duration >= horizon + 0.5
    ]
    if not circles:
        return None
    dt = circles[0].dt
    n_steps = max(every, int(round(horizon / dt / every)) * every)
    states, commands, starts, kinds = [], [], [], []
    offset = 0
    for log in circles:
        n = log.commands.shape[0]
        states.append(log.states)
        commands.append(np.vstack([log.commands, np.zeros((1, 2))]))
        starts.append(offset + n - n_steps)
        kinds.append("circle_steady")
        offset += n + 1
    states, commands = np.vstack(states), np.vstack(commands)
    starts = np.array(starts, dtype=np.int64)
    samples = starts[:, None] + every * np.arange(1, n_steps // every + 1)[None, :]
    return Windows(
        states,
        commands,
        starts,
        states[samples][:, :, _CHANNEL_STATE],
        states[starts][:, _CHANNEL_STATE],
        tuple(kinds),
        n_steps,
        every,
        dt,
    )


__all__ = ["CHANNELS", "CHANNEL_UNITS", "DEFAULT_EVERY", "DEFAULT_HORIZON", "DEFAULT_STRIDE",
           "EVAL_HORIZON", "STEADY_HORIZON", "Windows", "channel_scales", "make_windows",
           "simulate_windows", "steady_windows"]
