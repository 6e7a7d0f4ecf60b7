"""Settings of the receding-horizon controllers (MPC, MPPI) as small frozen dataclasses.

:class:`Weights` holds the cost weights of eq. (72)/(74), shared by both controllers;
:class:`MpcSettings` and :class:`MppiSettings` hold each controller's horizon, solver or
sampling options on top of the shared :class:`RecedingHorizonSettings`.  All are
:class:`~forceinv.control.settings.Settings`: every field is documented where it is
declared and checked once, on construction (one message per field, naming the flat
option, e.g. ``q_cte`` for ``Weights.cte``).  Flat keyword options
(``make("mpc", horizon=25, q_cte=5.0)``, the CLI) become settings objects in the one
conversion, :func:`~forceinv.control.settings.settings_from_options`.

This module imports neither CasADi nor numba.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from forceinv.control.settings import Settings, choice, flag, number

__all__ = ["INPUT_REFERENCES", "SOLVERS", "MppiSettings", "MpcSettings",
           "RecedingHorizonSettings", "Weights"]

SOLVERS = ("sqp", "sqp_qrqp", "fatrop", "ipopt")
"""MPC solvers: Gauss-Newton SQP with hpipm or qrqp, exact-Hessian fatrop or ipopt."""
INPUT_REFERENCES = ("feedforward", "zero")
"""What the input terms of the cost are measured from."""


@dataclass(frozen=True)
class Weights(Settings):
    """Cost weights of eq. (72)/(74); the terms are listed in :mod:`forceinv.control.mpc`.

    Raises
    ------
    OptionError
        On construction, naming the flat option, when a field breaks its rule.
    """

    cte: float = number(20.0, option="q_cte")
    """Cross-track error e_k [1/m^2] (option ``q_cte``)."""
    heading: float = number(10.0, option="q_heading")
    """Course error psi + beta - psi_ref [1/rad^2] (option ``q_heading``)."""
    speed: float = number(2.0, option="q_speed")
    """Speed error v_x - v_ref [s^2/m^2] (option ``q_speed``)."""
    accel: float = number(0.01, option="r_accel")
    """Drive acceleration from its reference [s^4/m^2] (option ``r_accel``)."""
    steer: float = number(1.0, option="r_steer")
    """Steer command from its reference [1/rad^2] (option ``r_steer``)."""
    accel_rate: float = number(0.01, option="r_accel_rate")
    """Rate of the drive acceleration [s^6/m^2] (option ``r_accel_rate``)."""
    steer_rate: float = number(1.0, option="r_steer_rate")
    """Steer rate [s^2/rad^2] (option ``r_steer_rate``)."""
    terminal: float = number(5.0, option="terminal_weight")
    """Factor on the last knot's state and input terms (option ``terminal_weight``)."""

    def as_tuple(self) -> tuple[float, ...]:
        """The weights in declaration order (the MPPI kernel's weight vector)."""
        return tuple(getattr(self, item.name) for item in dataclasses.fields(self))


@dataclass(frozen=True)
class RecedingHorizonSettings(Settings):
    """Options MPC and MPPI share (plan timing, input reference, rate limits, fallback).

    Raises
    ------
    OptionError
        On construction, naming the flat option, when a field breaks its rule.
    """

    solve_period: float | None = number(None, optional=True)
    """Seconds between re-plans; None: one knot interval. The plan is interpolated between."""
    input_reference: str = choice("feedforward", INPUT_REFERENCES)
    """Input terms measured from the steady-state feedforward, or from zero (as eq. 72)."""
    accel_rate_max: float | None = number(None, strict=True, optional=True)
    """Bound on |da/dt| [m/s^3]; None: unbounded jerk."""
    actuator_lag: float | None = number(None, optional=True)
    """Steering lag tau [s] for models without a lag layer; None: the believed steer_lag."""
    substeps: int | None = number(None, minimum=1, integer=True, optional=True)
    """Integration substeps per knot interval; None: from the model's fastest time constant."""
    min_speed: float = number(0.7)
    """Below this speed [m/s] the Stanley fallback drives (the tire model is ill-posed)."""


@dataclass(frozen=True)
class MpcSettings(RecedingHorizonSettings):
    """Options of :class:`forceinv.control.mpc.MPC` (thesis sec. 4.7, eq. 72-73).

    Raises
    ------
    OptionError
        On construction, naming the flat option, when a field breaks its rule.
    """

    horizon: int = number(10, minimum=1, integer=True)
    """Knots H of the plan."""
    dt_mpc: float = number(0.05, strict=True)
    """Seconds between knots."""
    solver: str = choice("sqp", SOLVERS)
    """NLP solver (see :data:`SOLVERS`)."""
    max_iter: int = number(5, minimum=1, integer=True)
    """Iteration budget of one solve."""
    tol: float = number(1e-4, strict=True)
    """Solver tolerance (primal and dual)."""
    friction_constraint: bool = flag(False)
    """Keep each axle inside its friction ellipse at every knot."""
    friction_margin: float = number(1.0, strict=True)
    """Share of mu the friction ellipse allows."""
    fallback_horizon: float = number(0.15)
    """After a failed solve, the old plan is used while this much [s] of it is left."""


@dataclass(frozen=True)
class MppiSettings(RecedingHorizonSettings):
    """Options of :class:`forceinv.control.mppi.MPPI` (thesis sec. 4.8, eq. 74-76).

    Raises
    ------
    OptionError
        On construction, naming the flat option, when a field breaks its rule.
    """

    samples: int = number(500, minimum=1, integer=True)
    """Sampled input sequences K per update."""
    horizon: int = number(25, minimum=1, integer=True)
    """Knots H of the plan."""
    dt_mppi: float = number(0.04, strict=True)
    """Seconds between knots."""
    iterations: int = number(1, minimum=1, integer=True)
    """MPPI updates per plan."""
    temperature: float = number(5.0, strict=True)
    """lambda of eq. (75), in percent of the batch's cost range."""
    sigma_steer: float = number(0.02)
    """Stationary standard deviation of the steer noise [rad]."""
    sigma_force: float | None = number(None, optional=True)
    """Stationary standard deviation of the drive-force noise [N]; None: 0.2 m/s^2 x mass."""
    noise_correlation: float = number(0.9, below=1.0)
    """AR(1) coefficient rho of the noise between consecutive knots, in [0, 1)."""
    seed: int = number(0, integer=True)
    """Seed of the controller's own generator (re-seeded at every reset)."""
    threads: int | None = number(1, minimum=1, integer=True, optional=True)
    """numba threads for the rollouts; None: all of numba's threads."""
