"""Prediction errors: how well one parameter set simulates the logged windows.

:class:`PredictionError` (RMSE per channel, normalised RMSE overall and per
manoeuvre kind, diverged windows), :func:`prediction_error` on prepared
windows and :func:`evaluate` on logs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from forceinv.calibration.manoeuvres import ManoeuvreLog
from forceinv.calibration.windows import (
    CHANNEL_UNITS,
    CHANNELS,
    DEFAULT_EVERY,
    EVAL_HORIZON,
    Windows,
    make_windows,
    simulate_windows,
)
from forceinv.params import VehicleParams
from forceinv.vehicle.parameter_vector import ModelConfig


@dataclass(frozen=True)
class PredictionError:
    """Simulation-window errors of one parameter set on one set of logs.

    ``channels``: RMSE per channel in SI units; ``normalized``: the RMSE of
    all channels divided by their scales (1 = 'predict no change');
    ``by_kind``: the normalised RMSE per manoeuvre kind.
    """

    channels: dict
    normalized: float
    by_kind: dict
    windows: int
    diverged: int = 0

    def describe(self) -> str:
        parts = [f"normalised {self.normalized:.4f}"]
        parts += [
            f"{name} {value:.4g} {CHANNEL_UNITS[name]}" for name, value in self.channels.items()
        ]
        return ", ".join(parts)


def prediction_error(
    params: VehicleParams, windows: Windows, scales: np.ndarray, config: ModelConfig | None = None
) -> PredictionError:
    predicted = simulate_windows(params, windows, config)
    return _error_summary(predicted, windows, scales)


def _error_summary(predicted, windows, scales) -> PredictionError:
    error = predicted - windows.targets
    bad = ~np.all(np.isfinite(error), axis=(1, 2))
    error = np.where(np.isfinite(error), error, 0.0)
    # A diverged window counts with the worst finite error seen (never as zero).
    if np.any(bad):
        worst = np.max(np.abs(error[~bad]), axis=(0, 1)) if np.any(~bad) else scales * 10
        error[bad] = np.maximum(worst, scales * 10)
    channels = {
        name: float(np.sqrt(np.mean(error[:, :, c] ** 2))) for c, name in enumerate(CHANNELS)
    }
    normalized_error = error / scales
    kinds = np.array(windows.kinds)
    by_kind = {
        kind: float(np.sqrt(np.mean(normalized_error[kinds == kind] ** 2)))
        for kind in dict.fromkeys(windows.kinds)
    }
    return PredictionError(
        channels=channels,
        normalized=float(np.sqrt(np.mean(normalized_error**2))),
        by_kind=by_kind,
        windows=windows.count,
        diverged=int(np.sum(bad)),
    )


def evaluate(
    params: VehicleParams,
    logs: list[ManoeuvreLog],
    scales: dict,
    config: ModelConfig | None = None,
    horizon: float = EVAL_HORIZON,
    stride: float | None = None,
    every: int = DEFAULT_EVERY,
) -> PredictionError:
    """Prediction error of ``params`` on ``logs`` with given channel ``scales``.

    With a result's ``scales`` and the default horizon the numbers compare with
    the result's reported errors.
    """
    windows = make_windows(logs, horizon, stride, every)
    return prediction_error(params, windows, np.array([scales[name] for name in CHANNELS]), config)


__all__ = ["PredictionError", "evaluate", "prediction_error"]
