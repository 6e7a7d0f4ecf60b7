"""Settings of the receding-horizon controllers (MPC, MPPI) as small frozen dataclasses.

:class:`Weights` holds the cost weights of eq. (72)/(74), shared by both controllers;
:class:`MpcSettings` and :class:`MppiSettings` hold each controller's horizon, solver or
sampling options on top of the shared :class:`RecedingHorizonSettings`.  Every field is
documented where it is declared and checked once, on construction, by :func:`validate`
(one message per field, naming the controller option).  :func:`from_options` is the one
place flat keyword options (``make("mpc", horizon=25, q_cte=5.0)``, the CLI) become
settings objects.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

from forceinv.control.base import check_number

SOLVERS = ("sqp", "sqp_qrqp", "fatrop", "ipopt")
"""MPC solvers: Gauss-Newton SQP with hpipm or qrqp, exact-Hessian fatrop or ipopt."""
INPUT_REFERENCES = ("feedforward", "zero")
"""What the input terms of the cost are measured from."""


def _number(minimum: float = 0.0, strict: bool = False, integer: bool = False,
            optional: bool = False, below: float | None = None, option: str | None = None):
    """Field metadata: a finite number >= (> with ``strict``) ``minimum`` (< ``below``);
    None allowed with ``optional``; ``option`` is the flat option name if not the field's."""
    return {"kind": "number", "minimum": minimum, "strict": strict, "integer": integer,
            "optional": optional, "below": below, "option": option}


def _choice(choices: tuple[str, ...]):
    return {"kind": "choice", "choices": choices, "option": None}


def _flag():
    return {"kind": "flag", "option": None}


def option_name(item: dataclasses.Field) -> str:
    """The flat keyword option of a settings field (``q_cte`` for ``Weights.cte``)."""
    return item.metadata.get("option") or item.name


def validate(settings) -> None:
    """Check (and normalise: float, int, bool) every field of a settings object in place.

    Raises
    ------
    ValueError
        Naming the option, for the first field that breaks its rule.
    """
    for item in dataclasses.fields(settings):
        rule = item.metadata
        value = getattr(settings, item.name)
        name = option_name(item)
        if rule.get("kind") == "choice":
            if value not in rule["choices"]:
                raise ValueError(f"invalid {name}={value!r}: choose one of "
                                 f"{', '.join(rule['choices'])}")
            continue
        if rule.get("kind") == "flag":
            object.__setattr__(settings, item.name, bool(value))
            continue
        if rule.get("kind") != "number" or (value is None and rule["optional"]):
            continue
        number = check_number(name, value, rule["minimum"], rule["strict"], rule["integer"])
        if rule["below"] is not None and not number < rule["below"]:
            raise ValueError(f"invalid {name}={value!r}: must lie in [{rule['minimum']}, "
                             f"{rule['below']})")
        object.__setattr__(settings, item.name, number)


@dataclass(frozen=True)
class Weights:
    """Cost weights of eq. (72)/(74); the terms are listed in :mod:`forceinv.control.mpc`.

    Raises
    ------
    ValueError
        On construction, naming the option, when a field breaks its rule.
    """

    cte: float = field(default=20.0, metadata=_number(option="q_cte"))
    """Cross-track error e_k [1/m^2] (option ``q_cte``)."""
    heading: float = field(default=10.0, metadata=_number(option="q_heading"))
    """Course error psi + beta - psi_ref [1/rad^2] (option ``q_heading``)."""
    speed: float = field(default=2.0, metadata=_number(option="q_speed"))
    """Speed error v_x - v_ref [s^2/m^2] (option ``q_speed``)."""
    accel: float = field(default=0.01, metadata=_number(option="r_accel"))
    """Drive acceleration from its reference [s^4/m^2] (option ``r_accel``)."""
    steer: float = field(default=1.0, metadata=_number(option="r_steer"))
    """Steer command from its reference [1/rad^2] (option ``r_steer``)."""
    accel_rate: float = field(default=0.01, metadata=_number(option="r_accel_rate"))
    """Rate of the drive acceleration [s^6/m^2] (option ``r_accel_rate``)."""
    steer_rate: float = field(default=1.0, metadata=_number(option="r_steer_rate"))
    """Steer rate [s^2/rad^2] (option ``r_steer_rate``)."""
    terminal: float = field(default=5.0, metadata=_number(option="terminal_weight"))
    """Factor on the last knot's state and input terms (option ``terminal_weight``)."""

    def __post_init__(self) -> None:
        validate(self)

    def as_tuple(self) -> tuple[float, ...]:
        """The weights in declaration order (the MPPI kernel's weight vector)."""
        return tuple(getattr(self, item.name) for item in dataclasses.fields(self))


@dataclass(frozen=True)
class RecedingHorizonSettings:
    """Options MPC and MPPI share (plan timing, input reference, rate limits, fallback).

    Raises
    ------
    ValueError
        On construction, naming the option, when a field breaks its rule.
    """

    solve_period: float | None = field(default=None, metadata=_number(optional=True))
    """Seconds between re-plans; None: one knot interval. The plan is interpolated between."""
    input_reference: str = field(default="feedforward", metadata=_choice(INPUT_REFERENCES))
    """Input terms measured from the steady-state feedforward, or from zero (as eq. 72)."""
    accel_rate_max: float | None = field(default=None,
                                         metadata=_number(strict=True, optional=True))
    """Bound on |da/dt| [m/s^3]; None: unbounded jerk."""
    actuator_lag: float | None = field(default=None, metadata=_number(optional=True))
    """Steering lag tau [s] for models without a lag layer; None: the believed steer_lag."""
    substeps: int | None = field(default=None,
                                 metadata=_number(minimum=1, integer=True, optional=True))
    """Integration substeps per knot interval; None: from the model's fastest time constant."""
    min_speed: float = field(default=0.7, metadata=_number())
    """Below this speed [m/s] the Stanley fallback drives (the tire model is ill-posed)."""

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class MpcSettings(RecedingHorizonSettings):
    """Options of :class:`forceinv.control.mpc.MPC` (thesis sec. 4.7, eq. 72-73).

    Raises
    ------
    ValueError
        On construction, naming the option, when a field breaks its rule.
    """

    horizon: int = field(default=10, metadata=_number(minimum=1, integer=True))
    """Knots H of the plan."""
    dt_mpc: float = field(default=0.05, metadata=_number(strict=True))
    """Seconds between knots."""
    solver: str = field(default="sqp", metadata=_choice(SOLVERS))
    """NLP solver (see :data:`SOLVERS`)."""
    max_iter: int = field(default=5, metadata=_number(minimum=1, integer=True))
    """Iteration budget of one solve."""
    tol: float = field(default=1e-4, metadata=_number(strict=True))
    """Solver tolerance (primal and dual)."""
    friction_constraint: bool = field(default=False, metadata=_flag())
    """Keep each axle inside its friction ellipse at every knot."""
    friction_margin: float = field(default=1.0, metadata=_number(strict=True))
    """Share of mu the friction ellipse allows."""
    fallback_horizon: float = field(default=0.15, metadata=_number())
    """After a failed solve, the old plan is used while this much [s] of it is left."""


@dataclass(frozen=True)
class MppiSettings(RecedingHorizonSettings):
    """Options of :class:`forceinv.control.mppi.MPPI` (thesis sec. 4.8, eq. 74-76).

    Raises
    ------
    ValueError
        On construction, naming the option, when a field breaks its rule.
    """

    samples: int = field(default=500, metadata=_number(minimum=1, integer=True))
    """Sampled input sequences K per update."""
    horizon: int = field(default=25, metadata=_number(minimum=1, integer=True))
    """Knots H of the plan."""
    dt_mppi: float = field(default=0.04, metadata=_number(strict=True))
    """Seconds between knots."""
    iterations: int = field(default=1, metadata=_number(minimum=1, integer=True))
    """MPPI updates per plan."""
    temperature: float = field(default=5.0, metadata=_number(strict=True))
    """lambda of eq. (75), in percent of the batch's cost range."""
    sigma_steer: float = field(default=0.02, metadata=_number())
    """Stationary standard deviation of the steer noise [rad]."""
    sigma_force: float | None = field(default=None, metadata=_number(optional=True))
    """Stationary standard deviation of the drive-force noise [N]; None: 0.2 m/s^2 x mass."""
    noise_correlation: float = field(default=0.9, metadata=_number(below=1.0))
    """AR(1) coefficient rho of the noise between consecutive knots, in [0, 1)."""
    seed: int = field(default=0, metadata=_number(integer=True))
    """Seed of the controller's own generator (re-seeded at every reset)."""
    threads: int | None = field(default=1,
                                metadata=_number(minimum=1, integer=True, optional=True))
    """numba threads for the rollouts; None: all of numba's threads."""


def flat_option_names(settings_class) -> tuple[str, ...]:
    """Every flat option a controller with ``Weights`` and ``settings_class`` takes."""
    return tuple(option_name(item) for item in dataclasses.fields(Weights)
                 + dataclasses.fields(settings_class))


def from_options(options: dict, settings_class, weights: Weights | None = None,
                 settings=None):
    """(Weights, settings) from flat keyword options, on top of the given objects.

    ``options`` maps option names (``q_cte``, ``horizon``, ...) to values; each
    replaces the field of the given (or default) object it names.

    Raises
    ------
    TypeError
        For an option no field of ``Weights`` or ``settings_class`` takes.
    """
    weights = Weights() if weights is None else weights
    settings = settings_class() if settings is None else settings
    if not isinstance(weights, Weights):
        raise TypeError(f"weights must be a Weights, got {type(weights).__name__}")
    if not isinstance(settings, settings_class):
        raise TypeError(f"settings must be a {settings_class.__name__}, "
                        f"got {type(settings).__name__}")
    weight_fields = {option_name(item): item.name for item in dataclasses.fields(Weights)}
    setting_fields = {option_name(item): item.name for item in dataclasses.fields(settings_class)}
    unknown = sorted(set(options) - set(weight_fields) - set(setting_fields))
    if unknown:
        raise TypeError(f"unexpected option(s) {', '.join(unknown)}")
    weight_changes = {weight_fields[k]: v for k, v in options.items() if k in weight_fields}
    setting_changes = {setting_fields[k]: v for k, v in options.items() if k in setting_fields}
    if weight_changes:
        weights = dataclasses.replace(weights, **weight_changes)
    if setting_changes:
        settings = dataclasses.replace(settings, **setting_changes)
    return weights, settings
