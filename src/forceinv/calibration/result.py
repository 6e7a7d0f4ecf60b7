"""The outcome of a calibration: :class:`CalibrationResult` and its before/after table."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from forceinv.calibration.fit_parameters import FIT_PARAMETERS
from forceinv.calibration.prediction import PredictionError
from forceinv.calibration.windows import CHANNEL_UNITS, CHANNELS, DEFAULT_HORIZON, EVAL_HORIZON
from forceinv.params import VehicleParams
from forceinv.vehicle.parameter_vector import ModelConfig


@dataclass
class CalibrationResult:
    """The outcome of :func:`forceinv.calibration.fit.fit`.

    ``preset`` is the starting parameter set (the values 'before'),
    ``params`` the fitted one; ``before``/``after`` map each fitted name to
    its value; ``train_before``/``train_after`` and ``heldout_before``/
    ``heldout_after`` are the :class:`PredictionError` of the preset and of
    the fit on the training and held-out logs (held-out None when none were
    given).  ``initial`` is where the optimiser started; ``notes`` lists
    stages that were skipped.  :func:`forceinv.calibration.pipeline.calibrate`
    also fills ``plant``, ``fingerprint``, ``settings`` and the logs.
    """

    preset: VehicleParams
    params: VehicleParams
    fitted: tuple
    before: dict
    after: dict
    initial: dict
    train_before: PredictionError
    train_after: PredictionError
    heldout_before: PredictionError | None
    heldout_after: PredictionError | None
    scales: dict
    success: bool
    message: str
    evaluations: int
    config: ModelConfig = field(default_factory=ModelConfig)
    plant: str = ""
    eval_horizon: float = EVAL_HORIZON
    fit_horizon: float = DEFAULT_HORIZON
    notes: list = field(default_factory=list)
    fingerprint: str = ""
    settings: dict = field(default_factory=dict)
    train_logs: list = field(default_factory=list, repr=False)
    heldout_logs: list = field(default_factory=list, repr=False)

    @property
    def train_rmse(self) -> float:
        return self.train_after.normalized

    @property
    def heldout_rmse(self) -> float:
        return math.nan if self.heldout_after is None else self.heldout_after.normalized

    def parameter_rows(self) -> list[tuple[str, float, float, str]]:
        return [
            (name, self.before[name], self.after[name], FIT_PARAMETERS[name].unit)
            for name in self.fitted
        ]

    def table(self) -> str:
        """A plain-text before/after table of the parameters and the errors."""
        lines = [f"{'parameter':<28}{'preset':>14}{'calibrated':>14}{'ratio':>9}  unit"]
        for name, before, after, unit in self.parameter_rows():
            ratio = f"{after / before:9.3f}" if before else f"{'-':>9}"
            lines.append(f"{name:<28}{before:>14.6g}{after:>14.6g}{ratio}  {unit}")
        lines.append("")
        lines.append(
            f"{'prediction error (' + format(self.eval_horizon, '.2f') + ' s windows)':<42}"
            f"{'preset':>12}{'calibrated':>12}"
        )
        rows = [("training", self.train_before, self.train_after)]
        if self.heldout_after is not None:
            rows.append(("held-out", self.heldout_before, self.heldout_after))
        for label, before, after in rows:
            lines.append(
                f"{label + ' normalised RMSE':<42}"
                f"{before.normalized:>12.4f}{after.normalized:>12.4f}"
            )
            for name in CHANNELS:
                lines.append(
                    f"{'  ' + label + ' ' + name + ' [' + CHANNEL_UNITS[name] + ']':<42}"
                    f"{before.channels[name]:>12.4g}{after.channels[name]:>12.4g}"
                )
            for kind in after.by_kind:
                lines.append(
                    f"{'  ' + label + ' ' + kind + ' (normalised)':<42}"
                    f"{before.by_kind[kind]:>12.4f}{after.by_kind[kind]:>12.4f}"
                )
            if before.diverged or after.diverged:
                lines.append(
                    f"{'  ' + label + ' diverged windows':<42}"
                    f"{before.diverged:>12d}{after.diverged:>12d}"
                )
        return "\n".join(lines)


__all__ = ["CalibrationResult"]
