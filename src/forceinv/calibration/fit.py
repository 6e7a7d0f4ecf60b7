"""Fit the enhanced model's effective parameters to logged manoeuvres.

Residual: the **short-horizon simulation error**.  Every log is cut into
windows (``horizon`` s, default 0.2 s, tiling the log); each window starts
the enhanced model (RK4 at the log's dt, the logged commands held over each
step) from the logged state, and the model's v_x, v_y, yaw rate and
road-wheel steer are compared with the log every ``every`` steps (v_y at
ground level: :mod:`forceinv.calibration.manoeuvres`).  Each
channel is divided by a fixed scale, the RMS change of that channel over a
window in the training data, so a normalised RMSE of 1 is what "predict no
change" scores and the channels weigh alike whatever the vehicle's size.
Reported errors use 1 s windows (:data:`EVAL_HORIZON`) on the training and
on separate held-out manoeuvres.

Why windows rather than one-step accelerations from finite differences:
differentiated states are noisy on a physics engine (suspension and contact
chatter), and the steering lag only shows over several steps.  Why short
windows: they start at the plant's own state, as an inverse controller's
one-step use of the model does, so errors do not compound through an
operating-point drift.  Long windows are added where they are the point:
the steady-state circles (:func:`steady_windows`, 2 s settling to the
model's own steady yaw rate: the understeer characteristic).

Staged identification (:data:`STAGES`, default), each stage on the
manoeuvres and channels that isolate its parameters, as in vehicle testing:

1. ``steering``: steer lag tau from the steer channel (command -> measured
   road-wheel angle) of every manoeuvre;
2. ``resistance``: drag coefficient (frontal area and air density fixed)
   and rolling resistance from the coast-downs' v_x;
3. ``lateral``: the axle cornering stiffnesses and mu from v_y and yaw rate
   of the circles, steps, sine and ramp steers (the ramps reach the friction
   limit, which is what pins mu), plus the circles' steady yaw rate.

A joint fit of everything on every channel (``staged=False``) scores ~10 %
lower on the normalised error (MuJoCo held-out: thesis_sedan 0.193 vs 0.217,
F1TENTH 0.218 vs 0.238) by letting tau and the resistances absorb tire and
chassis effects: the F1TENTH lag grows to 0.038 s (steer-channel error x1.7)
and the sedan's drag drops 9 % for a rolling resistance the coast-downs do
not show.  The staged fit keeps every parameter's physical meaning.
Stiffnesses and tau are fitted in log scale.
The optimiser is ``scipy.optimize.least_squares`` (trust region reflective,
bounded, finite-difference Jacobian), started from a steady-state estimate of
the stiffnesses (:func:`steady_state_guess`) unless an initial guess is given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from forceinv.calibration.fit_parameters import DEFAULT_FITTED, FIT_PARAMETERS, FitParameter
from forceinv.calibration.manoeuvres import ManoeuvreLog
from forceinv.calibration.prediction import PredictionError, evaluate, prediction_error
from forceinv.calibration.result import CalibrationResult
from forceinv.calibration.windows import (
    CHANNEL_UNITS,
    CHANNELS,
    DEFAULT_EVERY,
    DEFAULT_HORIZON,
    DEFAULT_STRIDE,
    EVAL_HORIZON,
    STEADY_HORIZON,
    Windows,
    channel_scales,
    make_windows,
    simulate_windows,
    steady_windows,
)
from forceinv.params import GRAVITY, VehicleParams
from forceinv.vehicle import enhanced
from forceinv.vehicle.parameter_vector import ModelConfig


def steady_state_guess(
    logs: list[ManoeuvreLog], params: VehicleParams, max_accel_share: float = 0.6
) -> dict:
    """Axle cornering stiffnesses from the steady circles (linear single-track statics).

    At steady state F_yr = m a_y a / L and F_yf cos(delta) = m a_y b / L with
    a_y = v_x r; the slips are alpha_f = delta - atan((v_y + a r)/v_x) and
    alpha_r = -atan((v_y - b r)/v_x).  Uses circles below ``max_accel_share``
    of mu g; the median of F/alpha per axle.  Returns ``{}`` where no circle
    gives a usable (positive, finite) estimate.
    """
    p = params
    front, rear = [], []
    for log in logs:
        s = log.summary
        if log.spec.kind != "circle" or log.truncated or "lateral_accel" not in s:
            continue
        if abs(s["lateral_accel"]) > max_accel_share * p.mu * GRAVITY or s["speed"] <= 0:
            continue
        v_x, v_y, r, steer, a_y = (
            s["speed"],
            s["v_y"],
            s["yaw_rate"],
            s["steer"],
            s["lateral_accel"],
        )
        alpha_f = steer - math.atan2(v_y + p.cg_to_front * r, v_x)
        alpha_r = -math.atan2(v_y - p.cg_to_rear * r, v_x)
        force_f = p.mass * a_y * p.cg_to_rear / p.wheelbase / math.cos(steer)
        force_r = p.mass * a_y * p.cg_to_front / p.wheelbase
        for force, alpha, out in ((force_f, alpha_f, front), (force_r, alpha_r, rear)):
            if abs(alpha) > 1e-5:
                value = force / alpha
                if math.isfinite(value) and value > 0:
                    out.append(value)
    guess = {}
    if front:
        guess["cornering_stiffness_front"] = float(np.median(front))
    if rear:
        guess["cornering_stiffness_rear"] = float(np.median(rear))
    return guess


@dataclass(frozen=True)
class Stage:
    """One least-squares problem: ``parameters`` fitted on the windows of logs of
    ``kinds`` (None: all), comparing ``channels``; with ``steady`` the
    steady-state windows of the circles (:func:`steady_windows`, comparing
    :data:`STEADY_CHANNELS`) are added as a second, equally weighted group."""

    name: str
    parameters: tuple
    kinds: tuple | None
    channels: tuple
    steady: bool = False


STAGES = (
    Stage("steering", ("steer_lag",), None, ("steer",)),
    Stage("resistance", ("drag_coefficient", "rolling_resistance"), ("coast_down",), ("v_x",)),
    Stage(
        "lateral",
        ("cornering_stiffness_front", "cornering_stiffness_rear", "mu"),
        ("circle", "steer_step", "sine_steer", "ramp_steer"),
        ("v_y", "yaw_rate"),
        steady=True,
    ),
)
"""The staged identification (default): actuator first, then the coast-down
resistances, then the tire parameters with the first two held."""


def _to_x(spec: FitParameter, value: float, reference: float) -> float:
    if spec.log:
        return math.log(value / reference)
    return value / (reference if reference > 0 else spec.typical)


def _from_x(spec: FitParameter, x: float, reference: float) -> float:
    if spec.log:
        return reference * math.exp(x)
    return x * (reference if reference > 0 else spec.typical)


def _solve(
    params: VehicleParams,
    start: dict,
    names: tuple,
    references: dict,
    groups,
    config: ModelConfig,
    max_evaluations: int,
):
    """Bounded least squares of ``names`` (others held at ``params``).

    ``groups`` is a list of (windows, channel weights); each group's mean
    squared weighted error counts once in the cost.
    """
    specs = [FIT_PARAMETERS[name] for name in names]
    lower, upper, x0 = [], [], []
    for spec in specs:
        reference = references[spec.name]
        lo, hi = spec.bounds(reference)
        value = min(max(start[spec.name], lo), hi)
        x_lo, x_hi = _to_x(spec, lo, reference), _to_x(spec, hi, reference)
        lower.append(x_lo)
        upper.append(x_hi)
        x0.append(min(max(_to_x(spec, value, reference), x_lo), x_hi))
    if np.allclose(lower, upper):
        raise ValueError("fit bounds are empty")
    weighted = [
        (windows, channel_weight / math.sqrt(max(1, windows.targets.size)))
        for windows, channel_weight in groups
    ]

    def params_at(x, snap: bool = False) -> VehicleParams:
        changes = {}
        for spec, xi, lo, hi in zip(specs, x, lower, upper, strict=True):
            if snap:  # the optimiser stays strictly inside the bounds: put a value at its bound
                width = 1e-9 * max(1.0, hi - lo)
                xi = lo if xi - lo < width else hi if hi - xi < width else xi
            changes[spec.key] = _from_x(spec, float(xi), references[spec.name])
        return params.replace(**changes)

    def residuals(x) -> np.ndarray:
        candidate = params_at(x)
        parts = []
        for windows, weight in weighted:
            error = (simulate_windows(candidate, windows, config) - windows.targets) * weight
            parts.append(np.where(np.isfinite(error), error, 1e3).ravel())
        return np.concatenate(parts)

    solution = least_squares(
        residuals,
        np.array(x0),
        bounds=(np.array(lower), np.array(upper)),
        method="trf",
        diff_step=1e-5,
        max_nfev=max_evaluations,
    )
    return params_at(solution.x, snap=True), solution


def _subset(logs, kinds):
    return [log for log in logs if kinds is None or log.spec.kind in kinds]


STEADY_CHANNELS = ("yaw_rate",)
"""Channels compared in the steady windows: the steer -> yaw rate map (understeer
characteristic).  The plant's steady body slip is left to the short windows:
MuJoCo's contact adds a slip r/B to every tire (plant docstring) that a
single-track model cannot reproduce together with the yaw response."""


def fit(
    train_logs: list[ManoeuvreLog],
    params: VehicleParams,
    heldout_logs: list[ManoeuvreLog] | None = None,
    *,
    fitted=DEFAULT_FITTED,
    initial: VehicleParams | dict | None = None,
    config: ModelConfig | None = None,
    staged: bool = True,
    horizon: float = DEFAULT_HORIZON,
    stride: float | None = DEFAULT_STRIDE,
    every: int = DEFAULT_EVERY,
    eval_horizon: float = EVAL_HORIZON,
    max_evaluations: int = 200,
) -> CalibrationResult:
    """Least-squares fit of ``fitted`` parameters of the enhanced model to ``train_logs``.

    ``params`` is the preset: the parameters not fitted keep its values and
    the 'before' errors are its errors.  ``initial`` is the optimiser's start
    (parameters or a dict of fitted names); by default the preset with the
    steady-state stiffness estimate of :func:`steady_state_guess`.

    ``staged`` (default) runs :data:`STAGES` in order, each on the
    manoeuvres and channels that isolate its parameters (a stage with no
    such manoeuvres leaves its parameters at the start values and says so in
    ``notes``); ``staged=False`` fits everything at once on every channel.
    The fit uses windows of ``horizon`` s; the errors reported are over all
    channels of all windows of ``eval_horizon`` s, scaled by the training
    set's change over such a window.
    """
    fitted = tuple(dict.fromkeys(fitted))
    unknown = [name for name in fitted if name not in FIT_PARAMETERS]
    if unknown or not fitted:
        raise ValueError(
            f"unknown fitted parameter(s) {unknown}; choose from {', '.join(FIT_PARAMETERS)}"
        )
    config = config or enhanced.DEFAULT_CONFIG
    if not config.steering_lag:
        raise ValueError(
            "calibration compares the road-wheel steer, so the model config needs "
            "its steering_lag layer on"
        )
    train = make_windows(train_logs, horizon, stride, every)
    scales = channel_scales(train)
    train_eval = make_windows(train_logs, eval_horizon, None, every)
    heldout_eval = make_windows(heldout_logs, eval_horizon, None, every) if heldout_logs else None
    eval_scales = channel_scales(train_eval)

    specs = [FIT_PARAMETERS[name] for name in fitted]
    references = {spec.name: spec.value(params) for spec in specs}
    for spec in specs:
        if spec.log and references[spec.name] <= 0:
            references[spec.name] = spec.typical
    start = {spec.name: spec.value(params) for spec in specs}
    if initial is None:
        start.update(
            {k: v for k, v in steady_state_guess(train_logs, params).items() if k in start}
        )
    elif isinstance(initial, VehicleParams):
        start = {spec.name: spec.value(initial) for spec in specs}
    else:
        extra = set(initial) - set(start)
        if extra:
            raise ValueError(f"initial guess names unfitted parameter(s) {sorted(extra)}")
        start.update({k: float(v) for k, v in initial.items()})
    for spec in specs:
        lo, hi = spec.bounds(references[spec.name])
        start[spec.name] = min(max(start[spec.name], lo), hi)

    current = params.replace(**{spec.key: start[spec.name] for spec in specs})
    notes, evaluations, success, messages = [], 0, True, []
    if staged:
        stages = STAGES
    else:
        stages = (Stage("joint", fitted, None, CHANNELS),)
    for stage in stages:
        names = tuple(name for name in stage.parameters if name in fitted)
        if not names:
            continue
        logs = _subset(train_logs, stage.kinds)
        try:
            windows = make_windows(logs, horizon, stride, every) if logs else None
        except ValueError:
            windows = None
        if windows is None:
            notes.append(
                f"stage {stage.name}: no {'/'.join(stage.kinds or ())} manoeuvres long enough; "
                f"{', '.join(names)} left at the start value"
            )
            continue
        mask = np.array([1.0 if c in stage.channels else 0.0 for c in CHANNELS]) / scales
        groups = [(windows, mask)]
        steady = steady_windows(logs, every=every) if stage.steady else None
        if steady is not None:
            steady_mask = (
                np.array([1.0 if c in STEADY_CHANNELS else 0.0 for c in CHANNELS]) / scales
            )
            groups.append((steady, steady_mask))
        stage_start = {spec.name: spec.value(current) for spec in specs}
        current, solution = _solve(
            current, stage_start, names, references, groups, config, max_evaluations
        )
        evaluations += int(solution.nfev)
        success = success and bool(solution.success)
        messages.append(f"{stage.name}: {solution.message}")

    return CalibrationResult(
        preset=params,
        params=current,
        fitted=fitted,
        before={spec.name: spec.value(params) for spec in specs},
        after={spec.name: spec.value(current) for spec in specs},
        initial=dict(start),
        train_before=prediction_error(params, train_eval, eval_scales, config),
        train_after=prediction_error(current, train_eval, eval_scales, config),
        heldout_before=prediction_error(params, heldout_eval, eval_scales, config)
        if heldout_eval
        else None,
        heldout_after=prediction_error(current, heldout_eval, eval_scales, config)
        if heldout_eval
        else None,
        scales=dict(zip(CHANNELS, map(float, eval_scales), strict=True)),
        success=success,
        message="; ".join(messages),
        evaluations=evaluations,
        config=config,
        eval_horizon=train_eval.n_steps * train_eval.dt,
        fit_horizon=train.n_steps * train.dt,
        notes=notes,
    )


__all__ = [
    "CHANNELS",
    "CHANNEL_UNITS",
    "DEFAULT_EVERY",
    "DEFAULT_HORIZON",
    "DEFAULT_STRIDE",
    "EVAL_HORIZON",
    "FIT_PARAMETERS",
    "DEFAULT_FITTED",
    "STAGES",
    "STEADY_CHANNELS",
    "STEADY_HORIZON",
    "Stage",
    "FitParameter",
    "Windows",
    "make_windows",
    "steady_windows",
    "simulate_windows",
    "channel_scales",
    "PredictionError",
    "prediction_error",
    "steady_state_guess",
    "CalibrationResult",
    "fit",
    "evaluate",
]
