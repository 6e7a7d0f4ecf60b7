"""The inverse-controller family of thesis sec. 5.2 and 6.

* ``body_accel_inverse``: pure feedforward: a_y = v_x^2 kappa_ref at the
  nearest point, yaw acceleration 0 (sec. 5.2).  No path feedback: it drifts
  under model error, the thesis' central architectural finding.
* ``lookahead_inverse``: the body-acceleration inverse plus the lookahead
  steer correction of eq. (87)-(90) (T_look 1.0 s, K_la 1.0, L_d,min 0.5 m);
  ``accel_lookahead_gain`` > 0 adds the acceleration-level correction of
  eq. (82) to the lateral demand.
* ``predictive_lookahead_inverse``: the same correction evaluated from the
  state predicted one step ahead under the feedforward command (sec. 6.2);
  ``lookahead_index="step"`` takes the thesis' sample index k + T_look/dt
  instead of walking L_d along the arc.
* ``curvature_feedback_inverse``: the inverse's steer as curvature
  feedforward plus the gated, low-pass filtered curvature PD correction of
  eq. (91)-(94) (K_p,phi 0.8, K_d,phi 0.10, K_p,e 0.6, K_d,e 0.15,
  v_mid 0.7 m/s, k_sigma 0.25 m/s, alpha 0.85).
* ``full_state_lm_inverse``: targets the next-step body velocities of the
  reference with yaw-rate anticipation, eq. (84)/(96) (``anticipation=False``
  drops the eq. (96) term).

Every one takes ``retry_start="zero"`` for the thesis' restart from u = 0 after
a failed solve (default ``"guess"``: our same-step retry from the tire-law guess).

All compute the drive force jointly with the steer in the same solve.  Their
options are settings objects (:mod:`forceinv.control.inverse_settings`):
every controller takes ``inverse=InverseSettings(...)`` and
``speed=SpeedLoopSettings(...)``, and its own group (``lookahead=``,
``prediction=``, ``feedback=``); flat keywords (``kp_heading=0.9``) keep working.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from forceinv.control.base import Command, register
from forceinv.control.inverse_base import InverseController
from forceinv.control.inverse_settings import (
    CurvatureFeedbackSettings,
    FullStateSettings,
    InverseSettings,
    LookaheadSettings,
    PredictionSettings,
    SpeedLoopSettings,
)
from forceinv.control.tracking import PathTracker, lateral_offset, wrap_angle
from forceinv.planning.steady_state import cached_lateral_accel_table, table_grid
from forceinv.vehicle import integrators


@register("body_accel_inverse")
class BodyAccelInverse(InverseController):
    """Pure feedforward inversion of the reference curvature (sec. 5.2)."""

    def inverse_step(self, observation):
        state = self.cg.update(observation)
        a_x, a_y = self.path_demand(observation, state.curvature, state.v_ref)
        result = self.solve(observation, a_x, a_y)
        info = self.solver_info(result)
        info.update(cte=state.cross_track_error, demand_a_y=a_y, demand_a_x=a_x)
        return Command(result.steer, result.drive_force), info


@register("lookahead_inverse")
class LookaheadInverse(InverseController):
    """Body-acceleration inverse + lookahead steer correction, eq. (87)-(90)."""

    settings_groups = {**InverseController.settings_groups, "lookahead": LookaheadSettings()}

    def __init__(self, *, inverse: InverseSettings | None = None,
                 speed: SpeedLoopSettings | None = None,
                 lookahead: LookaheadSettings | None = None, **options):
        """See :class:`~forceinv.control.inverse_base.InverseController`; ``lookahead``:
        :class:`LookaheadSettings` (T_look, K_la, L_d,min, debias, reference)."""
        super().__init__(inverse=inverse, speed=speed, lookahead=lookahead, **options)

    def _raw_correction(self, point, x, y, heading, distance):
        if self.lookahead.reference == "front_axle":  # thesis eq. (89): the front axle and the yaw
            x = x + self.params.cg_to_front * math.cos(heading)
            y = y + self.params.cg_to_front * math.sin(heading)
        heading_term = wrap_angle(point.heading - heading)
        offset = lateral_offset(point, x, y)  # + = left of the tangent at the lookahead point
        return heading_term + math.atan(-self.lookahead.k_la * offset / distance)

    def correction(self, x, y, yaw, v_x, v_y=0.0):
        """psi_corr = theta_e^(j) + atan(K_la e^(j) / L_d) at the lookahead point, eq. (88)-(90).

        As written the correction is not zero for a car exactly on a curved
        path (the path turns by L_d kappa before the lookahead point), so it
        adds steer on top of the inverse's curvature feedforward and
        oversteers.  With ``debias`` (default) the value the same formula
        gives for a car on the path at the current foot point, heading along
        it, is subtracted: the correction then reacts only to tracking error.
        ``reference="course"`` (default) measures the error of the centre of
        gravity and its direction of travel yaw + beta, which are on the path
        in steady cornering; ``"front_axle"`` is the thesis' front axle and yaw.
        """
        settings = self.lookahead
        point, distance = self.lookahead_point(v_x)
        heading = yaw
        if settings.reference == "course" and math.hypot(v_x, v_y) > 1e-6:
            heading = yaw + math.atan2(v_y, v_x)  # direction of travel of the CG
        correction = self._raw_correction(point, x, y, heading, distance)
        if settings.debias:
            foot = self.cg.ahead(0.0)
            correction -= self._raw_correction(point, float(foot.x), float(foot.y),
                                               float(foot.heading), distance)
        return correction, distance

    def lookahead_point(self, v_x):
        """The lookahead point and distance L_d = max(L_d,min, v_x T_look) ahead, eq. (87)."""
        distance = max(self.lookahead.lookahead_min, v_x * self.lookahead.t_look)
        return self.cg.ahead(distance), distance

    def lookahead_error(self, x, y, yaw, v_x, v_y=0.0):
        """e_la of eq. (82): the cross-track error [m] of the CG projected T_look ahead.

        The CG is moved v_x T_look along its direction of travel (``reference="course"``)
        or its yaw (``"front_axle"``) and its offset from the tangent at the lookahead
        point is taken, positive right of the path (where the correction steers left,
        +a_y in ISO axes).  With ``debias`` the error of a car on the path at the foot
        point, heading along it, is subtracted, as in :meth:`correction`.
        """
        settings = self.lookahead
        point, _ = self.lookahead_point(v_x)
        projection = v_x * settings.t_look
        heading = yaw
        if settings.reference == "course" and math.hypot(v_x, v_y) > 1e-6:
            heading = yaw + math.atan2(v_y, v_x)
        error = -lateral_offset(point, x + projection * math.cos(heading),
                                y + projection * math.sin(heading))
        if settings.debias:
            foot = self.cg.ahead(0.0)
            error += lateral_offset(point, float(foot.x) + projection * math.cos(foot.heading),
                                    float(foot.y) + projection * math.sin(foot.heading))
        return error

    def accel_correction(self, observation) -> tuple[float, float]:
        """(delta a_y, e_la): the acceleration-level lookahead correction of eq. (82),
        delta a_y = K_la e_la / T_look^2 with K_la = ``accel_lookahead_gain``."""
        settings = self.lookahead
        error = self.lookahead_error(observation.x, observation.y, observation.yaw,
                                     observation.v_x, observation.v_y)
        return settings.accel_lookahead_gain * error / settings.t_look ** 2, error

    def feedforward(self, observation):
        state = self.cg.update(observation)
        a_x, a_y = self.path_demand(observation, state.curvature, state.v_ref)
        if self.lookahead.accel_lookahead_gain != 0.0:  # eq. (82), off by default
            delta_a_y, error = self.accel_correction(observation)
            a_y += delta_a_y
            self._accel_info = {"lookahead_error": error, "accel_correction": delta_a_y,
                                "demand_a_y": a_y}
        return state, a_x, a_y, self.solve(observation, a_x, a_y)

    def reset(self, path, params):
        super().reset(path, params)
        self._accel_info: dict = {}

    def inverse_step(self, observation):
        state, a_x, a_y, result = self.feedforward(observation)
        correction, distance = self.correction(observation.x, observation.y, observation.yaw,
                                               observation.v_x, observation.v_y)
        info = self.solver_info(result)
        info.update(cte=state.cross_track_error, steer_correction=correction, lookahead=distance,
                    **self._accel_info)
        return Command(result.steer + correction, result.drive_force), info


@register("predictive_lookahead_inverse")
class PredictiveLookaheadInverse(LookaheadInverse):
    """Lookahead correction from the state predicted one step ahead (sec. 6.2)."""

    settings_groups = {**LookaheadInverse.settings_groups, "prediction": PredictionSettings()}

    def __init__(self, *, inverse: InverseSettings | None = None,
                 speed: SpeedLoopSettings | None = None,
                 lookahead: LookaheadSettings | None = None,
                 prediction: PredictionSettings | None = None, **options):
        """As :class:`LookaheadInverse`; ``prediction``: :class:`PredictionSettings` (dt,
        lookahead_index)."""
        super().__init__(inverse=inverse, speed=speed, lookahead=lookahead,
                         prediction=prediction, **options)

    def lookahead_point(self, v_x):
        """The lookahead point: L_d ahead along the arc (eq. 87, default) or, with
        ``lookahead_index="step"``, reference sample j = min(k + round(T_look / dt), N - 2)
        (sec. 6.2; k the sample nearest the foot point, a closed path wraps), at distance
        max(L_d,min, s_j - s)."""
        if self.prediction.lookahead_index == "arc_length":
            return super().lookahead_point(v_x)
        path, state = self.path, self.cg.state
        count = len(path.s)
        lap = path.length if path.closed else 0.0
        local = state.s % lap if path.closed and lap > 0.0 else state.s
        nearest = int(np.clip(np.searchsorted(path.s, local), 1, count - 1))
        if local - path.s[nearest - 1] < path.s[nearest] - local:
            nearest -= 1
        index = nearest + round(self.lookahead.t_look / self.prediction.dt)
        if path.closed:
            laps, index = divmod(index, count)
            s_ahead = path.s[index] + laps * lap
        else:
            s_ahead = path.s[min(index, count - 2)]
        distance = max(self.lookahead.lookahead_min, float(s_ahead - local))
        return path.at(float(s_ahead)), distance

    def inverse_step(self, observation):
        state, a_x, a_y, result = self.feedforward(observation)
        model_state = self.model_state(observation)
        command = np.array([result.drive_force, result.steer])
        predicted = integrators.rk4_step(self.model.derivatives_packed, model_state, command,
                                         self.model_params, self.prediction.dt)
        correction, distance = self.correction(predicted[0], predicted[1], predicted[2],
                                               max(predicted[3], 0.0), predicted[4])
        info = self.solver_info(result)
        info.update(cte=state.cross_track_error, steer_correction=correction, lookahead=distance,
                    **self._accel_info)
        return Command(result.steer + correction, result.drive_force), info


PREVIEW_LAGS = 2.0
"""Default curvature preview of curvature_feedback_inverse, in steering lags (0.1 s on
thesis_sedan): covers the steering lag and the yaw response."""


@register("curvature_feedback_inverse")
class CurvatureFeedbackInverse(InverseController):
    """Inverse feedforward + curvature-space PD feedback, eq. (91)-(94).

    The curvature feedforward is read ``preview_time`` ahead along the path
    (default ``PREVIEW_LAGS`` steering lags): the steering lag and the yaw
    build-up make the car's lateral acceleration trail the steer command, so
    the thesis' feedforward at the current point (``preview_time=0``) turns
    in late at every curvature change (the figure-8 junction, the ellipse
    ends).

    Above ``schedule_speed`` (10 m/s) the curvature correction is scaled by
    (schedule_speed / v_x)^2.  A curvature correction asks for v^2 kappa of
    lateral acceleration, so fixed curvature gains make the loop's natural
    frequency grow with v (about v sqrt(K_p,e)): fine at the thesis' 4-8.5 m/s,
    beyond the car's yaw bandwidth on a fast straight, where the car
    fishtails.  The scaling keeps the lateral-acceleration authority of
    the correction at its 10 m/s value; below that the thesis gains act as
    written.

    At high speed the lateral-acceleration inverse alone (yaw channel free)
    excites the yaw mode: near the front tire's flat peak small changes of
    v_y swing the solved steer, and on fast curves the car fishtails.  Above
    ``schedule_speed`` the solve therefore also asks for the yaw acceleration
    (v kappa - r) / ``yaw_time`` that pulls the yaw rate towards the path's,
    with a weight rising from 0 to ``yaw_damping`` at twice that speed (the
    solve becomes the thesis' weighted three-channel form, so its steps count
    as infeasible when the three cannot all be met).

    The feedforward solve sees the measured (v_y, r) at low speed and, above
    ``schedule_speed``, a blend towards the steady cornering state of the
    previewed curvature (``feedforward_state="scheduled"``, see
    :meth:`steady_share_at`).  The inverse at the measured state holds the
    front slip at what the model needs: its steer follows the front axle's
    direction of travel atan((v_y + a r) / v_x) one for one.  Through the
    steering lag tau that feedthrough turns every fluctuation of v_y and r
    into a front-force error of about C_f tau times its rate; with tires as
    soft as the preset's it is small and the measured state damps the yaw
    mode, but with stiff tires (the MuJoCo car's contact tires, and their
    calibration) it drives a roll-yaw oscillation at the grip limit on fast
    direction changes.  The share of the steady state
    grows with the ratio of the steering lag to the front axle's slip time
    constant m_f v_x / C_f of the internal model, so the same controller
    keeps the measured state on a soft-tired car and drops it on a stiff one.

    The thesis measures the errors at the front axle against the car's yaw
    (``error_point="front", heading_reference="yaw"``).  On any curve that
    fights the car's own steady sideslip (the CG velocity, not the nose, is
    tangent to the path) and leaves a steady offset of about b/R * K_p,phi /
    K_p,e.  The default measures both errors at the centre of gravity against
    the direction of travel (yaw + beta), which is zero in steady tracking.
    """

    settings_groups = {**InverseController.settings_groups, "feedback": CurvatureFeedbackSettings()}

    def __init__(self, *, inverse: InverseSettings | None = None,
                 speed: SpeedLoopSettings | None = None,
                 feedback: CurvatureFeedbackSettings | None = None, **options):
        """Curvature-feedback inverse.

        Parameters
        ----------
        inverse : InverseSettings, optional
            The solve.
        speed : SpeedLoopSettings, optional
            The PI speed loop.
        feedback : CurvatureFeedbackSettings, optional
            The PD gains, gate, filter, error point, preview and speed schedule.
        **options
            ``internal_model``, ``internal_params``, ``internal_config`` (see
            :class:`~forceinv.control.inverse_base.InverseController`) and flat
            options: any field of the three groups.

        Raises
        ------
        OptionError
            An unknown option or an invalid value.
        """
        super().__init__(inverse=inverse, speed=speed, feedback=feedback, **options)
        self.preview_time = (
            0.0 if self.feedback.preview_time is None else self.feedback.preview_time
        )

    def yaw_weight_at(self, v_x: float) -> float:
        """Weight of the yaw-damping channel: 0 up to ``schedule_speed``, rising linearly to
        ``yaw_damping`` at twice that speed."""
        schedule_speed, yaw_damping = self.feedback.schedule_speed, self.feedback.yaw_damping
        if v_x <= schedule_speed or yaw_damping <= 0.0:
            return 0.0
        share = (v_x - schedule_speed) / schedule_speed
        return min(share, 1.0) * yaw_damping

    def reset(self, path, params):
        super().reset(path, params)
        if self.feedback.preview_time is None:
            self.preview_time = PREVIEW_LAGS * params.steer_lag
        error_point = self.feedback.error_point
        self.front = self.cg if error_point == "cg" else PathTracker(path, params, error_point)
        self._filtered = 0.0
        self._previous: tuple[float, float, float] | None = None
        internal = self.internal.params
        front_mass = internal.mass * internal.cg_to_rear / internal.wheelbase
        # tau C_f / m_f [m/s]: divided by v_x, the steering lag over the front slip time constant
        self._lag_speed = internal.steer_lag * internal.tire.cornering_stiffness_front / front_mass
        self._table = None
        top = float(np.max(path.v_ref)) if len(path.v_ref) else 0.0
        mode = self.feedback.feedforward_state
        # the steady-state table is needed only where the steady share can be above zero
        if mode == "steady" or (mode == "scheduled" and top > self.feedback.schedule_speed):
            self._table = cached_lateral_accel_table(
                self.internal, *table_grid(self.internal.params, params, top))

    def steady_share_at(self, v_x: float) -> float:
        """Share of the steady cornering state in the feedforward solve's (v_y, r).

        ``measured``: 0; ``steady``: 1; ``scheduled`` (default): a speed ramp
        (0 up to ``schedule_speed``, 1 from twice that speed, the shape of
        :meth:`yaw_weight_at`) times x^2 / (1 + x^2), x = tau C_f / (m_f v_x)
        the internal model's steering lag over its front axle's slip time
        constant (``C_f`` the front cornering stiffness, ``m_f`` the static
        front axle mass): small for the preset sedan's soft tires at any
        speed, close to 1 for stiff (MuJoCo contact) tires at circuit speeds.
        """
        mode = self.feedback.feedforward_state
        if mode == "measured":
            return 0.0
        if mode == "steady":
            return 1.0
        schedule_speed = self.feedback.schedule_speed
        if v_x <= schedule_speed:
            return 0.0
        ratio = self._lag_speed / v_x
        return min((v_x - schedule_speed) / schedule_speed, 1.0) * ratio**2 / (1.0 + ratio**2)

    def feedforward_observation(self, observation, curvature: float):
        """The observation the feedforward solve sees: the measured (v_y, r) blended
        towards the steady cornering state of ``curvature`` at the measured speed.

        The steady state comes from the internal model's steady-state table
        (:func:`~forceinv.planning.steady_state.lateral_accel_table`): the steer
        that holds a_y = |v|^2 kappa, the body slip beta it holds it with, so
        v_y = v_x tan(beta) and r = |v| kappa.
        """
        share = self.steady_share_at(observation.v_x)
        if share <= 0.0 or self._table is None:
            return observation
        speed = observation.speed
        steer, _ = self._table.steer_for(observation.v_x, speed * speed * curvature)
        v_y = observation.v_x * math.tan(self._table.side_slip_at(observation.v_x, steer))
        yaw_rate = speed * curvature
        return dataclasses.replace(
            observation, v_y=observation.v_y + share * (v_y - observation.v_y),
            yaw_rate=observation.yaw_rate + share * (yaw_rate - observation.yaw_rate))

    def inverse_step(self, observation):
        state = self.cg.update(observation)
        front = state if self.front is self.cg else self.front.update(observation)
        curvature = state.curvature
        if self.preview_time > 0:  # feedforward read ahead by the steering/yaw response time
            curvature = float(self.cg.ahead(observation.v_x * self.preview_time).curvature)
        measured, observation = observation, self.feedforward_observation(observation, curvature)
        a_x, a_y = self.path_demand(observation, curvature, state.v_ref)
        yaw_accel, weights = 0.0, None
        yaw_weight = self.yaw_weight_at(observation.v_x)
        if yaw_weight > 0.0:  # pull the yaw rate towards the path's: damps the yaw mode
            yaw_accel = ((measured.speed * curvature - measured.yaw_rate)
                         / self.feedback.yaw_time)
            weights = (self.weights[0], self.weights[1], yaw_weight)
        result = self.solve(observation, a_x, a_y, yaw_accel, weights=weights)
        wheelbase = self.params.wheelbase
        curvature_ff = math.tan(result.steer) / wheelbase
        # theta_e = path heading - car heading; with "course" the car's heading is its
        # direction of travel yaw + beta, so steady cornering with sideslip is no error.
        observation = measured  # the feedback acts on the measured errors
        heading_error = -front.heading_error
        settings = self.feedback
        if settings.heading_reference == "course":
            heading_error -= observation.slip_angle
        lateral_error = -front.cross_track_error  # + when the car is right of the path (steer left)
        heading_rate = lateral_rate = 0.0
        if self._previous is not None and observation.time > self._previous[0]:
            dt = observation.time - self._previous[0]
            heading_rate = (heading_error - self._previous[1]) / dt
            lateral_rate = (lateral_error - self._previous[2]) / dt
        self._previous = (observation.time, heading_error, lateral_error)
        raw = (settings.kp_heading * heading_error + settings.kd_heading * heading_rate
               + settings.kp_lateral * lateral_error + settings.kd_lateral * lateral_rate)
        if observation.v_x > settings.schedule_speed:  # constant lateral-acceleration authority
            raw *= (settings.schedule_speed / observation.v_x) ** 2
        gate = 1.0 / (1.0 + math.exp(-(observation.v_x - settings.v_mid) / settings.k_sigma))
        alpha = settings.alpha
        self._filtered = alpha * self._filtered + (1.0 - alpha) * gate * raw
        steer = math.atan(wheelbase * (curvature_ff + self._filtered))
        info = self.solver_info(result)
        info.update(cte=front.cross_track_error, curvature_ff=curvature_ff,
                    curvature_fb=self._filtered, gate=gate)
        return Command(steer, result.drive_force), info


@register("full_state_lm_inverse")
class FullStateLMInverse(InverseController):
    """Next-step body-velocity targets with yaw-rate anticipation, eq. (84)/(96)."""

    settings_groups = {"inverse": InverseSettings(yaw_weight=0.2), "speed": SpeedLoopSettings(),
                       "targets": FullStateSettings()}
    """The thesis' three-channel solve: the yaw channel weighs 0.2 by default."""

    def __init__(self, *, inverse: InverseSettings | None = None,
                 speed: SpeedLoopSettings | None = None,
                 targets: FullStateSettings | None = None, **options):
        """See :class:`~forceinv.control.inverse_base.InverseController`; ``targets``:
        :class:`FullStateSettings` (dt, yaw_time_constant)."""
        super().__init__(inverse=inverse, speed=speed, targets=targets, **options)

    def inverse_step(self, observation):
        state = self.cg.update(observation)
        v_ref = state.v_ref
        dt = self.targets.dt
        ahead = self.cg.ahead(max(observation.v_x, 0.0) * dt)
        yaw_rate_ref = v_ref * state.curvature
        yaw_rate_next = float(ahead.v_ref) * float(ahead.curvature)
        anticipation = (yaw_rate_next - yaw_rate_ref) / dt           # eq. (96)
        if not self.targets.anticipation:
            anticipation = 0.0
        yaw_accel = anticipation + ((yaw_rate_ref - observation.yaw_rate)
                                    / self.targets.yaw_time_constant)
        a_y = observation.v_x * yaw_rate_ref
        a_x = self.longitudinal_demand(observation, v_ref)
        result = self.solve(observation, a_x, a_y, yaw_accel)
        info = self.solver_info(result)
        info.update(cte=state.cross_track_error, yaw_accel_demand=yaw_accel)
        return Command(result.steer, result.drive_force), info
