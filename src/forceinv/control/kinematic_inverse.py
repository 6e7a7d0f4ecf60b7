"""The algebraic kinematic inverse (thesis sec. 4.1 and 5.1, eqs. (57)-(63), (77)).

Kinematic bicycle (eq. 57, rear-axle reference point, ISO axes)::

    x' = v cos(yaw),   y' = v sin(yaw),   yaw' = v tan(steer) / L

Projecting the inertial velocity on the body axis gives the signed speed
``v = x' cos(yaw) + y' sin(yaw)`` (eq. 60), and the yaw-rate equation inverts
algebraically (eqs. 61-63)::

    steer = atan(L yaw_rate_des / v).

A desired yaw rate written as speed times a desired path curvature,
``yaw_rate_des = v kappa_des``, makes the speed cancel: ``steer = atan(L
kappa_des)`` (eq. 77, with ``kappa_des = kappa_ref`` it is the nominal
feedforward eq. 86).  Working in curvature keeps the inverse well defined at
``v = 0``, where eq. (61) is 0/0.

:func:`~forceinv.control.geometric.curvature_to_steer` is that map.
"""

from __future__ import annotations

import math

from forceinv.control.base import check_number, register
from forceinv.control.geometric import GeometricController, curvature_to_steer

# Guards of the Frenet error dynamics (see KinematicInverse): the heading
# error's cosine and the path-frame speed factor 1 - kappa e never drop below
# these, so the correction stays finite when the car points across the path
# or sits beyond the reference's centre of curvature.
MIN_COS_HEADING = 0.2
MIN_PATH_SPEED_FACTOR = 0.1
# The rear axle's velocity direction replaces the body heading above this speed [m/s]
# (below it v_y / v_x is noise), and is trusted up to this angle from the body axis [rad].
COURSE_MIN_SPEED = 0.5
MAX_REAR_SLIP = 0.35
DEFAULT_CURVATURE_PREVIEW = 0.2  # s, see KinematicInverse


@register("kinematic_inverse")
class KinematicInverse(GeometricController):
    """Algebraic kinematic inverse: steer = atan(L kappa_des) (eqs. 61-63, 77), speed by PI.

    The reference point is the rear axle, the point whose motion the
    kinematic bicycle (eq. 57) describes exactly.  With ``feedback=False``
    this is the thesis' open-loop inverse as written: ``kappa_des =
    kappa_ref``, the reference curvature at the rear axle's projection
    (eq. 85-86).  Sec. 6.1 says what that does off the path: "generates no
    restoring force when the vehicle is displaced": a car started 1 m off
    the 15 m circle drives a circle of the same radius about a displaced
    centre, and the CTE keeps swinging by the initial offset.

    The default ``feedback=True`` adds the small geometric correction that
    makes the inverse usable as a controller: the desired curvature is chosen
    so that the rear-axle Frenet error of the kinematic bicycle obeys
    ``e'' + k_d e' + k_p e = 0`` in arc length (e' = de/ds of travel), i.e.
    exact linearisation of ``e' = sin(theta)``,
    ``theta' = kappa - kappa_ref cos(theta) / (1 - kappa_ref e)``::

        kappa_des = kappa_ref cos(theta) / (1 - kappa_ref e) - (k_d sin(theta) + k_p e) / cos(theta)

    with ``k_p = 1 / D^2`` and ``k_d = 2 zeta / D`` (``damping`` zeta,
    default 1) over the preview distance ``D = max(D_min, |v_x| T)``, the form
    of eq. (87) (``preview_time`` T = 0.5 s; ``preview_min`` D_min defaults
    to the wheelbase): a critically damped lateral loop of time constant
    about T, whatever the speed.  ISO signs: ``e`` positive when the rear
    axle is left of the path, ``theta`` positive when the car travels left
    of the tangent.  On the path with zero heading error the correction
    vanishes and the command is exactly eq. (77).

    ``theta`` is the direction of the rear axle's *velocity* relative to the
    tangent, ``heading_error + atan2(v_y - b r, v_x)`` (``use_course=True``,
    the default, above 0.5 m/s): that is the angle for which ``e' = sin(theta)``
    holds.  The kinematic bicycle assumes it equals the body heading; on the
    real car the rear tyres' slip angle separates the two, and a damping term
    fed the body heading would hold the car off the path by ``2 D alpha_r``
    (growing with speed as the slip does).  What remains is
    the understeer bias ``K_us a_y`` the kinematic map does not know, taken
    out only proportionally: ``e ~= -K_us a_y D^2 / L``.

    ``kappa_ref`` is read ``|v_x| * curvature_preview`` metres ahead of the
    rear axle's projection (default 0.2 s with feedback, 0 without).
    Kinematically the rear axle's curvature follows the steer at once; the
    real car answers a steer step only after the steering lag and the
    build-up of tyre slip and yaw rate, so without preview a curvature step
    (the figure-8 crossing) overshoots; reading the curvature ahead by about
    that delay removes most of it.
    ``curvature_preview=0`` reads it at the projection itself (eq. 85).
    """

    point = "rear"

    def __init__(
        self,
        feedback: bool = True,
        preview_time: float = 0.5,
        preview_min: float | None = None,
        damping: float = 1.0,
        use_course: bool = True,
        curvature_preview: float | None = None,
        speed_kp: float = 1.0,
        speed_ki: float = 0.2,
    ):
        super().__init__(speed_kp, speed_ki)
        self.feedback = bool(feedback)
        self.preview_time = check_number("preview_time", preview_time)
        self.preview_min = (
            None if preview_min is None else check_number("preview_min", preview_min, strict=True)
        )
        self.damping = check_number("damping", damping)
        self.use_course = bool(use_course)
        if curvature_preview is None:
            curvature_preview = DEFAULT_CURVATURE_PREVIEW if self.feedback else 0.0
        self.curvature_preview = check_number("curvature_preview", curvature_preview)

    def steer_command(self, observation, state):
        kappa_ref = state.curvature
        if self.curvature_preview > 0.0:
            kappa_ref = float(
                self.tracker.ahead(abs(observation.v_x) * self.curvature_preview).curvature
            )
        info = {"kappa_ref": kappa_ref}
        if self.feedback:
            preview_min = self.params.wheelbase if self.preview_min is None else self.preview_min
            preview = max(preview_min, abs(observation.v_x) * self.preview_time)
            k_p, k_d = 1.0 / preview**2, 2.0 * self.damping / preview
            e, theta = state.cross_track_error, state.heading_error
            rear_slip = 0.0
            if self.use_course and observation.v_x > COURSE_MIN_SPEED:
                rear_lateral = observation.v_y - self.params.cg_to_rear * observation.yaw_rate
                rear_slip = min(
                    max(math.atan2(rear_lateral, observation.v_x), -MAX_REAR_SLIP), MAX_REAR_SLIP
                )
                theta += rear_slip
            cos_theta = max(math.cos(theta), MIN_COS_HEADING)
            path_speed_factor = max(1.0 - kappa_ref * e, MIN_PATH_SPEED_FACTOR)
            kappa_path = kappa_ref * cos_theta / path_speed_factor
            kappa_correction = -(k_d * math.sin(theta) + k_p * e) / cos_theta
            kappa_des = kappa_path + kappa_correction
            info.update(preview_distance=preview, rear_slip=rear_slip, course_error=theta,
                        kappa_path=kappa_path, kappa_correction=kappa_correction)
        else:
            kappa_des = kappa_ref
        steer = curvature_to_steer(kappa_des, self.params.wheelbase)
        info.update(
            kappa_des=kappa_des,
            steer_ff=curvature_to_steer(kappa_ref, self.params.wheelbase),
            steer_unclipped=steer,
        )
        return steer, info
