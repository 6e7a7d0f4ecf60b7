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
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange
from scipy.optimize import least_squares

from forceinv.calibration.manoeuvres import ManoeuvreLog
from forceinv.params import GRAVITY, VehicleParams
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


# ------------------------------------------------------------- windows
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


# ------------------------------------------------------------- errors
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


# ------------------------------------------------------------- initial guess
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


# ------------------------------------------------------------- result
@dataclass
class CalibrationResult:
    """The outcome of :func:`fit`.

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


# ------------------------------------------------------------- the fit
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


STEADY_HORIZON = 2.0
STEADY_CHANNELS = ("yaw_rate",)
"""Channels compared in the steady windows: the steer -> yaw rate map (understeer
characteristic).  The plant's steady body slip is left to the short windows:
MuJoCo's contact adds a slip r/B to every tire (plant docstring) that a
single-track model cannot reproduce together with the yaw response."""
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


__all__ = [
    "CHANNELS",
    "FIT_PARAMETERS",
    "DEFAULT_FITTED",
    "STAGES",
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
