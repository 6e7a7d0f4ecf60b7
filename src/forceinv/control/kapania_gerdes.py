"""Kapania & Gerdes feedback-feedforward steering: N. R. Kapania and J. C. Gerdes, "Design of a
feedback-feedforward steering controller for accurate path tracking and stability at the
limits of handling", Vehicle System Dynamics 53(12), 1687-1704, 2015.

**Feedforward** (the paper's steady-state, nonlinear-handling-diagram
feedforward): on the reference curvature kappa at speed V the steady axle
lateral forces are::

    F_yf = m b / L * V^2 kappa,      F_yr = m a / L * V^2 kappa

each inverted through the Fiala brush tire of the INTERNAL model (its
cornering stiffness C and friction mu, the static axle load F_z) on the
stick branch, which is monotone up to the peak ``mu F_z`` at
``tan(alpha_sl) = 3 mu F_z / C``: ``tan(alpha) = 3 mu F_z / C * (1 - (1 -
|F| / (mu F_z))^(1/3)) sgn(F)``; a demand at or beyond the peak gives
alpha_sl (``info["front_saturated"]`` / ``["rear_saturated"]``).  The
kinematic internal models have no tire: there ``alpha = F / C`` (linear,
|alpha| <= 0.5 rad; ``kinematic_friction`` first caps |F| at mu F_z), as for
an enhanced model with linear tires.

The paper writes the steer ``delta_FFW = L kappa - alpha_f + alpha_r`` with
its slip-angle sign (F_y = -C alpha).  In ISO signs (F_y = +C alpha, both
slips positive in a left turn) the same steady-state geometry,
``alpha_f = delta - atan((v_y + a r)/v_x)``, ``alpha_r = -atan((v_y - b r)/v_x)``
with ``r = V kappa``, reads::

    delta_FFW = alpha_f + atan(L kappa - tan(alpha_r))  ~=  L kappa + alpha_f - alpha_r

(the left form, used here, keeps the kinematic term exact on tight turns;
to first order it is the paper's equation).  Sign test: a left curve gives
a positive (left) steer, more of it for an understeering car.

**Feedback** (the paper's lookahead feedback with its steady-state sideslip
correction)::

    e_LA = e + x_LA (delta_psi + beta_ss),     delta_FB = -k_p e_LA

with ``e`` the CG's lateral error (positive = car LEFT of the path),
``delta_psi`` the heading error (car - path, positive = car points left) and
``beta_ss = atan(b kappa - tan(alpha_r))`` the steady-state body slip angle
of the feedforward operating point (paper: beta_ss = b kappa - alpha_r in its
signs).  When the car runs on the path, its velocity is tangent, so
``delta_psi = -beta``: without the beta term the lookahead error of a car
exactly on the path is -x_LA beta and the feedback pushes it off (the
paper's steady-state error); with beta_ss it vanishes when the model is
right.  Option ``sideslip``: ``"steady_state"`` (default, the paper),
``"measured"`` (beta = atan2(v_y, v_x) from the observation: a course-angle
error, e_LA = e + x_LA (course - path heading)), or ``"none"`` (the paper's
baseline, e_LA = e + x_LA delta_psi).

**Gains**: the paper's test car (Audi TTS, wheelbase about 2.46 m) uses
k_p = 0.053 rad/m and x_LA = 14.2 m.  The defaults keep the kinematic
closed loop of that car for any wheelbase: ``k_p = 0.053 * 2.46 / L`` and
``x_LA = 14.2 * L / 2.46`` (thesis sedan: 0.052 rad/m, 14.4 m; F1TENTH:
0.395 rad/m, 1.91 m).  Linearised on a kinematic bicycle,
``e'' + (V k_p x_LA / L) e' + (V^2 k_p / L) e = 0``: damping ratio
``x_LA / 2 sqrt(k_p / L)`` = 1.04 for every car, natural frequency
``V sqrt(k_p / L)`` (0.72 rad/s at 5 m/s for the sedan).

Speed: PI loop on v_x plus drag feedforward (the paper's longitudinal
controller is a separate feedforward-feedback on the speed profile).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from forceinv.control.base import register
from forceinv.control.model_based import ModelBasedController, SpeedPISettings
from forceinv.control.settings import Settings, choice, flag, number

PAPER_WHEELBASE = 2.46
"""Wheelbase [m] of the paper's test car, the reference for the default gains."""
PAPER_GAIN = 0.053
"""Lookahead feedback gain k_p [rad/m] of the paper."""
PAPER_LOOKAHEAD = 14.2
"""Lookahead distance x_LA [m] of the paper."""
MAX_LINEAR_SLIP = 0.5
"""|alpha| cap [rad] of the linear (tire-less) axle inverse."""
SIDESLIP_MODES = ("steady_state", "measured", "none")


def fiala_slip_for_force(
    force: float, stiffness: float, load: float, mu: float
) -> tuple[float, bool]:
    """Slip angle of the Fiala tire (stick branch) giving lateral ``force``: (alpha, saturated).

    Closed-form inverse of F = P (1 - (1 - C tan(alpha) / (3 P))^3), P = mu F_z
    (eq. 17 in ISO signs, see :func:`forceinv.vehicle.tires.fiala_lateral`);
    forces at or beyond the peak give the slip of the peak, atan(3 P / C).
    """
    peak = mu * max(load, 0.0)
    if peak <= 0.0 or stiffness <= 0.0:
        return 0.0, True
    share = abs(force) / peak
    saturated = share >= 1.0
    share = min(share, 1.0)
    tan_slip = 3.0 * peak / stiffness * (1.0 - (1.0 - share) ** (1.0 / 3.0))
    return math.copysign(math.atan(tan_slip), force), saturated


def linear_slip_for_force(force: float, stiffness: float, load: float, mu: float,
                          friction_limited: bool) -> tuple[float, bool]:
    """alpha = F / C (|alpha| <= MAX_LINEAR_SLIP); with ``friction_limited`` |F| is capped at
    mu F_z first."""
    saturated = False
    if friction_limited:
        peak = mu * max(load, 0.0)
        if abs(force) > peak:
            force, saturated = math.copysign(peak, force), True
    slip = force / stiffness
    if abs(slip) > MAX_LINEAR_SLIP:
        slip, saturated = math.copysign(MAX_LINEAR_SLIP, slip), True
    return slip, saturated


@dataclass(frozen=True)
class KapaniaGerdesSettings(Settings):
    """The feedforward and lookahead feedback of Kapania & Gerdes (``None``: the paper's
    gains scaled by the wheelbase, see the module docstring)."""

    k_p: float | None = number(None, optional=True)
    """Lookahead feedback gain k_p [rad/m]."""
    lookahead: float | None = number(None, optional=True)
    """Lookahead distance x_LA [m]."""
    sideslip: str = choice("steady_state", SIDESLIP_MODES)
    """The sideslip in the lookahead error: beta_ss (the paper), measured, or none."""
    feedforward: bool = flag(True)
    """Add the steady-state feedforward (False: the pure lookahead feedback)."""


@register("kapania_gerdes")
class KapaniaGerdes(ModelBasedController):
    """Kapania & Gerdes (VSD 2015): Fiala steady-state feedforward + lookahead feedback.

    ``steer = alpha_f + atan(L kappa - tan(alpha_r)) - k_p (e + x_LA (delta_psi + beta_ss))``;
    see the module docstring for the equations, signs and defaults.

    Parameters
    ----------
    steering : KapaniaGerdesSettings, optional
        ``k_p``, ``lookahead`` x_LA, ``sideslip`` and ``feedforward``.
    speed : SpeedPISettings, optional
        The speed loop's gains ``speed_kp``, ``speed_ki``.
    **options
        ``internal_model`` (default ``"enhanced"``), ``internal_params``,
        ``internal_config`` (see
        :class:`~forceinv.control.model_based.ModelBasedController`) and flat
        options: any field of the two groups.

    Raises
    ------
    OptionError
        An unknown option or internal model, or an invalid value.
    """

    settings_groups = {"steering": KapaniaGerdesSettings(), "speed": SpeedPISettings()}

    def __init__(self, *, steering: KapaniaGerdesSettings | None = None,
                 speed: SpeedPISettings | None = None, **options):
        super().__init__(steering=steering, speed=speed, **options)

    def reset_internal(self) -> None:
        L = self.params.wheelbase
        settings = self.steering
        self.gain = PAPER_GAIN * PAPER_WHEELBASE / L if settings.k_p is None else settings.k_p
        self.lookahead_distance = (PAPER_LOOKAHEAD * L / PAPER_WHEELBASE
                                   if settings.lookahead is None else settings.lookahead)
        internal = self.internal.params
        self._tire = self.internal.tire  # None, "linear", "fiala", "pacejka", "dugoff"
        self._load_front = internal.static_load_front
        self._load_rear = internal.static_load_rear

    def axle_slip(self, force: float, stiffness: float, load: float) -> tuple[float, bool]:
        """The internal model's slip angle for an axle force: Fiala inverse, or linear without
        tires."""
        mu = self.internal.params.mu
        if self._tire is None:
            return linear_slip_for_force(force, stiffness, load, mu, self.internal.friction_limited)
        if self._tire == "linear":
            return linear_slip_for_force(force, stiffness, load, mu, False)
        return fiala_slip_for_force(force, stiffness, load, mu)

    def feedforward_terms(self, curvature: float, speed: float) -> dict:
        """delta_FFW, the axle forces and slips and beta_ss for curvature ``curvature`` at
        ``speed``."""
        internal = self.internal.params
        m, a, b, L = internal.mass, internal.cg_to_front, internal.cg_to_rear, internal.wheelbase
        lateral = speed * speed * curvature
        force_front = m * b / L * lateral
        force_rear = m * a / L * lateral
        slip_front, front_saturated = self.axle_slip(
            force_front, internal.tire.cornering_stiffness_front, self._load_front
        )
        slip_rear, rear_saturated = self.axle_slip(
            force_rear, internal.tire.cornering_stiffness_rear, self._load_rear
        )
        tan_rear = math.tan(slip_rear)
        steer = slip_front + math.atan(L * curvature - tan_rear)
        beta_ss = math.atan(b * curvature - tan_rear)
        return {
            "steer_ff": steer,
            "beta_ss": beta_ss,
            "force_front": force_front,
            "force_rear": force_rear,
            "slip_front": slip_front,
            "slip_rear": slip_rear,
            "front_saturated": front_saturated,
            "rear_saturated": rear_saturated,
        }

    def steer_command(self, observation, state):
        speed = observation.speed
        terms = self.feedforward_terms(state.curvature, speed)
        steer_ff = terms["steer_ff"] if self.steering.feedforward else 0.0
        sideslip = self.steering.sideslip
        if sideslip == "steady_state":
            beta = terms["beta_ss"]
        elif sideslip == "measured":
            beta = observation.slip_angle
        else:
            beta = 0.0
        lookahead_error = state.cross_track_error + self.lookahead_distance * (
            state.heading_error + beta
        )
        steer_fb = -self.gain * lookahead_error
        terms.update(
            steer_ff=steer_ff,
            steer_fb=steer_fb,
            lookahead_error=lookahead_error,
            beta_feedback=beta,
            kappa_ref=state.curvature,
            k_p=self.gain,
            lookahead_distance=self.lookahead_distance,
            steer_unclipped=steer_ff + steer_fb,
        )
        return steer_ff + steer_fb, terms
