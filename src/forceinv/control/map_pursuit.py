"""Model- and Acceleration-based Pursuit (MAP): J. Becker et al. (ForzaETH / ETH Zurich PBL),
"Model- and Acceleration-based Pursuit Controller for High-Performance Autonomous Racing",
ICRA 2023 (arXiv:2209.04346).

MAP keeps the geometry of pure pursuit but asks it for a lateral
*acceleration* instead of a curvature, and turns that acceleration into a
steer with a steady-state lookup table of a tire model, so the tire slip
that breaks pure pursuit at speed is in the inverse:

1. **Lookahead** (L1 guidance, Park, Deyst & How 2004, as MAP uses it): a
   speed-dependent distance ``L_d = clip(m |v_x| + q, L_d_min, L_d_max)``;
   the lookahead point is the path point ``L_d`` of arc length ahead of the
   centre of gravity's projection (an open path is continued along its end
   tangent).
2. **Acceleration** (L1 law): with ``eta`` the angle from the car's direction
   of travel (see below) to the line to that point and ``c`` the point's
   distance, ``a_lat = 2 V^2 sin(eta) / c`` (the paper's
   ``2 v^2 sin(eta) / L1`` with the point's actual distance: for a point on a
   circle through the car, tangent to its direction of travel, this is
   exactly V^2 / R, whatever the point).  Its body-lateral component, the
   quantity the table holds, is ``a_y = a_lat cos(beta) = kappa_L1 v_x^2 /
   cos(beta)`` with ``kappa_L1 = 2 sin(eta) / c``.
3. **Steer**: invert the steady-state table a_y(v_x, delta) of the INTERNAL
   MODEL (:func:`forceinv.planning.steady_state.lateral_accel_table`, built at
   ``reset`` over ``[max(1 m/s, 2 v_switch), table_speed_max]`` in 0.5 m/s
   steps (1 m/s above 10 m/s) x 41 steers in ``[0, steer_max]``, and cached), interpolated
   bilinearly in speed and a_y; a demand above the table's peak a_y at that
   speed is clipped to the peak steer (``info["lateral_accel_clipped"]``).
   Below the table's lowest speed the lookup uses that speed with the same
   L1 curvature (the kinematic regime).

**Direction of travel** (option ``direction``), the one thing the paper
leaves to the implementation.  At the CG the heading and the velocity
differ by the body slip angle beta (a few degrees, its sign changing with
speed):

* ``"heading"``: eta from the heading.  In steady cornering the car then
  sees a lookahead point rotated by -beta, asks for the wrong a_y and
  settles off the path by about L_d beta;
* ``"velocity"``: eta from the measured CG velocity (L1 guidance as
  published).  Exact in steady state, but the velocity direction lags the
  heading (it turns only as the tires build lateral force), and the extra
  phase lag makes the loop ring, up to divergence at speed;
* ``"steady_state"`` (default, ours): eta from the heading rotated by the
  internal model's steady body slip on the reference curvature, beta_ss =
  atan(v_y / v_x) from the same table at (v_x, a_y = kappa_ref v_x^2) --
  Kapania and Gerdes' beta_ss correction carried over to MAP.  Exact on a
  circle when the model is right, and the loop sees the (fast) heading.

Speed: PI loop on v_x plus drag feedforward (as every controller here).

Defaults (ours; the paper tunes m, q and the clip for its 1/10 car): the
lookahead scales with the car by Froude similarity from a full-size
reference (L = 2.5 m: m = 0.5 s), ``m = 0.5 s * sqrt(L / 2.5 m)``, ``q = 0``,
``L_d_min = L``, ``L_d_max = 40 L`` (F1TENTH: m = 0.18 s, L_d in [0.33,
13.2] m).  Linearised on a straight path the L1 law is
``e'' + 2 (V / L_d) e' + 2 (V / L_d)^2 e = 0`` (damping 1/sqrt(2), natural
frequency sqrt(2) V / L_d, i.e. sqrt(2) / m once L_d = m V): a longer
lookahead time cuts corners more, a shorter one rings at speed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.control.base import register
from forceinv.control.model_based import ModelBasedController, SpeedPISettings, point_ahead
from forceinv.control.settings import Settings, choice, number
from forceinv.control.tracking import to_vehicle_frame
from forceinv.errors import OptionError
from forceinv.planning.steady_state import cached_lateral_accel_table, table_grid

DIRECTION_MIN_SPEED = 0.5
"""Below this speed [m/s] eta is measured from the heading (the velocity direction is
ill-defined)."""
MIN_CHORD = 1e-6
"""A lookahead point closer than this [m] gives zero curvature."""
MIN_COS_SLIP = 0.5
"""cos(beta) in the body-lateral conversion is floored here (|beta| <= 60 deg)."""
FROUDE_REFERENCE_WHEELBASE = 2.5
DIRECTIONS = ("steady_state", "heading", "velocity")


@dataclass(frozen=True)
class MAPSettings(Settings):
    """MAP's lookahead, direction of travel and lookup-table range (``None``: the defaults of
    the module docstring, scaled with the wheelbase)."""

    lookahead_time: float | None = number(None, optional=True)
    """m [s]: the lookahead distance grows by m |v_x| ..."""
    lookahead_offset: float | None = number(None, minimum=-math.inf, optional=True)
    """... from q [m] ..."""
    lookahead_min: float | None = number(None, strict=True, optional=True)
    """... clipped to at least L_d_min [m] ..."""
    lookahead_max: float | None = number(None, strict=True, optional=True)
    """... and at most L_d_max [m]."""
    direction: str = choice("steady_state", DIRECTIONS)
    """What eta is measured from: the steady-state course (ours), the heading or the velocity."""
    table_speed_max: float | None = number(None, strict=True, optional=True)
    """Top speed [m/s] of the lookup table (``None``: from the path's reference speed)."""

    def check(self) -> None:
        if (self.lookahead_min is not None and self.lookahead_max is not None
                and self.lookahead_max < self.lookahead_min):
            raise OptionError(f"invalid lookahead_max={self.lookahead_max!r}: must be >= "
                              f"lookahead_min={self.lookahead_min!r}")


@register("map")
class ModelAccelerationPursuit(ModelBasedController):
    """MAP (Becker et al., ICRA 2023): L1 lookahead acceleration -> steady-state table inverse.

    a_y = 2 V^2 sin(eta) / L_d from the L1 lookahead point, inverted through
    the internal model's steady-state table a_y(v_x, delta).

    Parameters
    ----------
    pursuit : MAPSettings, optional
        Lookahead (``L_d = clip(m |v_x| + q, min, max)``), direction of
        travel and table range; see the module docstring.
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

    settings_groups = {"pursuit": MAPSettings(), "speed": SpeedPISettings()}

    def __init__(self, *, pursuit: MAPSettings | None = None,
                 speed: SpeedPISettings | None = None, **options):
        super().__init__(pursuit=pursuit, speed=speed, **options)

    # -- set-up --------------------------------------------------------------
    def reset_internal(self) -> None:
        L = self.params.wheelbase
        settings = self.pursuit
        scale = math.sqrt(L / FROUDE_REFERENCE_WHEELBASE)
        self.gain = 0.5 * scale if settings.lookahead_time is None else settings.lookahead_time
        self.offset = 0.0 if settings.lookahead_offset is None else settings.lookahead_offset
        self.distance_min = L if settings.lookahead_min is None else settings.lookahead_min
        self.distance_max = 40.0 * L if settings.lookahead_max is None else settings.lookahead_max
        if self.distance_max < self.distance_min:
            raise OptionError(f"lookahead_max={self.distance_max!r} is below "
                              f"lookahead_min={self.distance_min!r}")
        self.table = cached_lateral_accel_table(self.internal, *self.table_grid())

    def table_grid(self) -> tuple[np.ndarray, np.ndarray]:
        """(speeds, steers) of the lookup table for this path and internal model
        (:func:`~forceinv.planning.steady_state.table_grid`)."""
        top = float(np.max(self.path.v_ref)) if len(self.path.v_ref) else 0.0
        return table_grid(self.internal.params, self.params, top, self.pursuit.table_speed_max)

    def lookahead_distance(self, v_x: float) -> float:
        """L_d = clip(m |v_x| + q, L_d_min, L_d_max)."""
        return min(max(self.gain * abs(v_x) + self.offset, self.distance_min), self.distance_max)

    # -- the law -------------------------------------------------------------
    def steer_command(self, observation, state):
        v_x, speed = observation.v_x, observation.speed
        distance = self.lookahead_distance(v_x)
        target_x, target_y = point_ahead(self.path, state.s + distance)
        speeds = self.table.speeds
        lookup_speed = min(max(abs(v_x), float(speeds[0])), float(speeds[-1]))
        measured_slip = observation.slip_angle if speed > DIRECTION_MIN_SPEED else 0.0
        direction = self.pursuit.direction
        if direction == "velocity":
            slip = measured_slip
        elif direction == "steady_state":
            # The model's steady body slip on the reference curvature (Kapania-Gerdes' beta_ss).
            steer_ref, _ = self.table.steer_for(
                lookup_speed, state.curvature * lookup_speed * lookup_speed
            )
            slip = self.table.side_slip_at(lookup_speed, steer_ref)
        else:
            slip = 0.0
        local_x, local_y = to_vehicle_frame(
            target_x, target_y, state.x, state.y, observation.yaw + slip
        )
        chord = math.hypot(local_x, local_y)
        eta = math.atan2(local_y, local_x)
        kappa = 2.0 * math.sin(eta) / chord if chord > MIN_CHORD else 0.0
        cos_slip = max(math.cos(measured_slip), MIN_COS_SLIP)
        lateral_accel = kappa * v_x * v_x / cos_slip  # = 2 V^2 sin(eta) / c * cos(beta)
        lookup_accel = kappa * lookup_speed * lookup_speed / cos_slip
        steer, clipped = self.table.steer_for(lookup_speed, lookup_accel)
        return steer, {
            "lookahead_distance": distance,
            "lookahead_x": local_x,
            "lookahead_y": local_y,
            "eta": eta,
            "direction_slip": slip,
            "kappa_l1": kappa,
            "lateral_accel_demand": lateral_accel,
            "lookup_speed": lookup_speed,
            "lookup_lateral_accel": lookup_accel,
            "lateral_accel_clipped": bool(clipped),
            "lateral_accel_peak": self.table.peak_at(lookup_speed),
            "kappa_ref": state.curvature,
            "steer_unclipped": steer,
        }
