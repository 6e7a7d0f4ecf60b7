"""Achievable speed profile along a path: the classic forward-backward pass.

A point mass follows the path's samples; between samples ``i`` and ``i+1``
(arc length ``ds``) it has constant longitudinal acceleration, so

    a_x = (v_{i+1}^2 - v_i^2) / (2 ds)          (= v dv/ds on the segment)
    a_y = v_i^2 kappa_i  at each sample.

A segment is admissible when, with the larger of its two end lateral
demands ``a_y``, the longitudinal tire demand lies inside the friction ellipse

    (a_x / a_x_max)^2 + (a_y / a_y_max)^2 <= 1,   a_y_max = margin mu g,

with ``a_x_max = min(accel_max, margin mu g)`` when driving (``accel_max``
lowered to ``accel_max v_switch / v`` above a preset's ``accel_switch_speed``,
as the plants apply it, and the speed capped at its ``speed_max``) and
``min(-accel_min, margin mu g)`` when braking (``envelope="ellipse"``, the
default). Because ``a_x_max <= a_y_max`` this ellipse lies inside the friction
circle ``sqrt(a_x^2 + a_y^2) <= margin mu g``. ``envelope="circle"`` uses the
larger set ``|a_x| <= min(engine/brake limit, sqrt(a_y_max^2 - a_y^2))``
(tire friction circle, actuator limits applied separately); it gives the
point-mass *lower bound* on lap time of :func:`minimum_lap_time`.

Driving, the tires must also overcome aero drag and rolling resistance
(``0.5 rho C_d A v^2 / m + c_rr g``, with the larger end speed of the
segment); braking, resistance is ignored (conservative), so the kinematic
``a_x`` of the profile always lies inside the envelope. The speed at each
sample is further capped by the demanded speed (``path.v_ref``, or ``v_max``)
and by the largest speed the tires can hold in steady cornering.

Forward pass (limited by acceleration) and backward pass (limited by braking)
are combined by a pointwise minimum. Open paths start at the initial demanded
speed and may end at any speed. Closed paths are periodic: both passes start
at the sample with the lowest steady-state limit, where the periodic optimum
equals that limit, and run one lap around, so the start/finish joins exactly.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from forceinv.params import GRAVITY, VehicleParams
from forceinv.paths import Path
from forceinv.planning.budget import DEFAULT_MARGIN, check_margin, demanded_speed, segment_lengths

ENVELOPES = ("ellipse", "circle")

_BISECTION_STEPS = 60


@njit(cache=True)
def _longitudinal_limit(lateral, longitudinal_max, lateral_max, circle):
    """Largest |a_x| the envelope allows next to lateral demand ``lateral`` (>= 0); -1
    when ``lateral`` is too big.
    """
    if lateral > lateral_max:
        return -1.0
    if circle:
        return min(
            longitudinal_max, math.sqrt(max(0.0, lateral_max * lateral_max - lateral * lateral))
        )
    ratio = lateral / lateral_max
    return longitudinal_max * math.sqrt(max(0.0, 1.0 - ratio * ratio))


@njit(cache=True)
def _drive_max(u, drive_actuator, switch_sq, lateral_max):
    """Largest planned drive acceleration at speed^2 ``u``: the actuator's share, lowered
    as a_max v_switch / v above the switching speed (``switch_sq`` = v_switch^2, inf when
    the car has none; :mod:`forceinv.vehicle.drive_limit`), and never above the grip."""
    actuator = drive_actuator
    if u > switch_sq:
        actuator = drive_actuator * math.sqrt(switch_sq / u)
    return min(actuator, lateral_max)


@njit(cache=True)
def _steady_ok(u, kappa, drive_actuator, switch_sq, lateral_max, resist_const, resist_quad,
               circle):
    """Can the tires hold speed^2 ``u`` on curvature ``kappa`` against drag and rolling
    resistance?
    """
    drive_max = _drive_max(u, drive_actuator, switch_sq, lateral_max)
    limit = _longitudinal_limit(u * kappa, drive_max, lateral_max, circle)
    return limit >= 0.0 and resist_const + resist_quad * u <= limit


@njit(cache=True)
def _accelerate_ok(
    w, u, kappa_from, kappa_to, ds, drive_actuator, switch_sq, lateral_max, resist_const,
    resist_quad, circle
):
    """Segment from speed^2 ``w`` up to ``u`` (>= w): tire drive demand inside the envelope?
    (The drive limit is taken at the segment's higher end speed.)"""
    lateral = max(w * kappa_from, u * kappa_to)
    drive_max = _drive_max(u, drive_actuator, switch_sq, lateral_max)
    limit = _longitudinal_limit(lateral, drive_max, lateral_max, circle)
    demand = (u - w) / (2.0 * ds) + resist_const + resist_quad * u
    return limit >= 0.0 and demand <= limit


@njit(cache=True)
def _brake_ok(w, u, kappa_from, kappa_to, ds, brake_max, lateral_max, circle):
    """Segment from speed^2 ``w`` down to ``u`` (<= w): braking demand inside the
    envelope (resistance ignored)?
    """
    lateral = max(w * kappa_from, u * kappa_to)
    limit = _longitudinal_limit(lateral, brake_max, lateral_max, circle)
    return limit >= 0.0 and (w - u) / (2.0 * ds) <= limit


@njit(cache=True)
def _speed_squared_profile(
    abs_kappa,
    ds,
    cap_sq,
    lateral_max,
    drive_actuator,
    switch_sq,
    brake_max,
    resist_const,
    resist_quad,
    circle,
    closed,
    start_sq,
):
    """Forward-backward pass on speed^2; ``ds[i]`` joins sample i to i+1 (mod n when ``closed``)."""
    n = abs_kappa.size
    limit_sq = np.empty(n)
    for i in range(n):  # steady-state limit: cap, lateral grip, drag
        hi = cap_sq[i]
        if _steady_ok(hi, abs_kappa[i], drive_actuator, switch_sq, lateral_max, resist_const,
                      resist_quad, circle):
            limit_sq[i] = hi
            continue
        lo = 0.0
        for _ in range(_BISECTION_STEPS):
            mid = 0.5 * (lo + hi)
            if _steady_ok(
                mid, abs_kappa[i], drive_actuator, switch_sq, lateral_max, resist_const,
                resist_quad, circle
            ):
                lo = mid
            else:
                hi = mid
        limit_sq[i] = lo

    if closed:
        first = int(np.argmin(limit_sq))
        count = n + 1  # one lap, ending where it started
    else:
        first = 0
        count = n
    order = np.empty(count, dtype=np.int64)
    for j in range(count):
        order[j] = (first + j) % n

    forward = np.empty(count)
    forward[0] = limit_sq[first] if closed else min(limit_sq[0], start_sq)
    for j in range(count - 1):
        a, b = order[j], order[j + 1]
        seg = ds[a]
        w = forward[j]
        top = limit_sq[b]
        if top <= w:
            forward[j + 1] = top
        elif _accelerate_ok(
            w,
            top,
            abs_kappa[a],
            abs_kappa[b],
            seg,
            drive_actuator,
            switch_sq,
            lateral_max,
            resist_const,
            resist_quad,
            circle,
        ):
            forward[j + 1] = top
        elif not _accelerate_ok(
            w,
            w,
            abs_kappa[a],
            abs_kappa[b],
            seg,
            drive_actuator,
            switch_sq,
            lateral_max,
            resist_const,
            resist_quad,
            circle,
        ):
            forward[j + 1] = w  # cannot hold speed either: the backward pass brakes earlier
        else:
            lo, hi = w, top
            for _ in range(_BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                if _accelerate_ok(
                    w,
                    mid,
                    abs_kappa[a],
                    abs_kappa[b],
                    seg,
                    drive_actuator,
                    switch_sq,
                    lateral_max,
                    resist_const,
                    resist_quad,
                    circle,
                ):
                    lo = mid
                else:
                    hi = mid
            forward[j + 1] = lo

    backward = np.empty(count)
    backward[count - 1] = limit_sq[order[count - 1]]
    for j in range(count - 2, -1, -1):
        a, b = order[j], order[j + 1]
        seg = ds[a]
        u = backward[j + 1]
        top = limit_sq[a]
        if top <= u:
            backward[j] = top
        elif _brake_ok(top, u, abs_kappa[a], abs_kappa[b], seg, brake_max, lateral_max, circle):
            backward[j] = top
        else:
            lo, hi = u, top
            for _ in range(_BISECTION_STEPS):
                mid = 0.5 * (lo + hi)
                if _brake_ok(
                    mid, u, abs_kappa[a], abs_kappa[b], seg, brake_max, lateral_max, circle
                ):
                    lo = mid
                else:
                    hi = mid
            backward[j] = lo

    result = np.empty(n)
    for j in range(n):
        result[order[j]] = min(forward[j], backward[j])
    return result


def achievable_speed_profile(
    path: Path,
    params: VehicleParams,
    margin: float = DEFAULT_MARGIN,
    v_max=None,
    envelope: str = "ellipse",
    start_speed: float | None = None,
    transition_length: float = 0.0,
    longitudinal_margin: float = 1.0,
) -> np.ndarray:
    """Fastest speed per sample [m/s] that stays inside the friction envelope and under the cap.

    ``margin`` (0, 1]: share of ``mu g`` the profile may use. ``v_max``: the
    speed cap, a constant or one value per sample; None uses ``path.v_ref``.
    ``envelope``: ``"ellipse"`` (default, see the module docstring) or
    ``"circle"``. A closed path's profile is periodic; an open path's starts at
    the first capped speed (lowered if even that cannot be held) and ends free.
    ``start_speed`` (e.g. 0 for a standing start, as in the thesis protocol)
    makes the first lap start at that speed: the profile is then the lower of
    the periodic one and the launch from ``start_speed`` (both respect the
    envelope, so their minimum does too).
    ``transition_length`` > 0 [m] also limits the speed where the curvature
    jumps (the figure-8 junction): a curvature change Delta kappa within that
    distance asks for a lateral-acceleration change v^2 Delta kappa almost at
    once, which a car with steering lag and yaw inertia cannot make; the
    profile keeps it within the planning budget, v^2 Delta kappa <= margin mu g.
    ``longitudinal_margin`` (0, 1]: share of the actuator's acceleration range
    (``accel_max``, ``-accel_min``) the profile plans with; below 1 it leaves
    the speed loop room for force the plant does not deliver (wheel inertia,
    slip) and for catching up.
    """
    margin = check_margin(margin)
    longitudinal_margin = check_margin(longitudinal_margin, "longitudinal_margin")
    if envelope not in ENVELOPES:
        raise ValueError(f"envelope must be one of {ENVELOPES}, got {envelope!r}")
    cap = demanded_speed(path, v_max)
    grip = margin * params.mu * GRAVITY
    if transition_length > 0.0:
        cap = np.minimum(cap, _transition_cap(path, transition_length, grip))
    drive_actuator = longitudinal_margin * params.accel_max
    switch = params.accel_switch_speed
    switch_sq = math.inf if switch is None or not math.isfinite(switch) else switch**2
    if params.speed_max is not None and math.isfinite(params.speed_max):
        cap = np.minimum(cap, params.speed_max)  # the drive stops pushing there
    brake_max = min(-longitudinal_margin * params.accel_min, grip)
    resist_quad = params.drag_factor / params.mass
    resist_const = params.rolling_resistance * GRAVITY
    if start_speed is not None and not (math.isfinite(start_speed) and start_speed >= 0.0):
        raise ValueError(f"start_speed must be a finite speed >= 0, got {start_speed!r}")
    arguments = (
        np.abs(np.asarray(path.curvature, dtype=np.float64)),
        segment_lengths(path),
        cap**2,
        grip,
        drive_actuator,
        switch_sq,
        brake_max,
        resist_const,
        resist_quad,
        envelope == "circle",
    )
    speed_sq = _speed_squared_profile(*arguments, path.closed, float(cap[0]) ** 2)
    if start_speed is not None:
        launch_sq = _speed_squared_profile(
            *arguments, False, min(float(start_speed), float(cap[0])) ** 2
        )
        speed_sq = np.minimum(speed_sq, launch_sq)
    return np.minimum(np.sqrt(speed_sq), cap)


def segment_accelerations(path: Path, speed) -> np.ndarray:
    """Per-segment ``a_x = (v_{i+1}^2 - v_i^2) / (2 ds)``; a closed path's last segment
    closes the loop.
    """
    v = demanded_speed(path, speed)
    ahead = np.roll(v, -1) if path.closed else v[1:]
    start = v if path.closed else v[:-1]
    return (ahead**2 - start**2) / (2.0 * segment_lengths(path))


def traverse_time(path: Path, speed, finish_speed: float | None = None) -> float:
    """Time [s] to traverse the path (one lap when closed) at per-sample ``speed``,
    constant accel. per segment.

    ``finish_speed`` is the speed at the end of a closed lap when it differs
    from the speed at its start (a standing start).
    """
    v = demanded_speed(path, speed)
    ahead = np.roll(v, -1) if path.closed else v[1:]
    if path.closed and finish_speed is not None:
        ahead = ahead.copy()
        ahead[-1] = finish_speed
    start = v if path.closed else v[:-1]
    mean = 0.5 * (ahead + start)
    ds = segment_lengths(path)
    if np.any(mean <= 0.0):
        return math.inf
    return float(np.sum(ds / mean))


def minimum_lap_time(
    path: Path, params: VehicleParams, v_cap=None, start_speed: float | None = None
) -> float:
    """Point-mass lower bound on the traverse time [s] (one lap when closed).

    The full friction budget (margin 1) with the tire friction circle and the
    vehicle's drive/brake limits, under the demanded speed cap ``v_cap``
    (constant, per sample, or None for ``path.v_ref``). No real vehicle
    following the path under that cap can be faster than this point mass
    (up to the small help of drag in braking, which the pass ignores), so
    ``actual_time / minimum_lap_time`` (the ``time_ratio_to_limit`` metric)
    is >= 1 for an honest run. An open path starts at its first capped speed,
    or at ``start_speed`` when given (a closed lap then ends at the periodic
    speed of its start point).
    """
    profile = achievable_speed_profile(
        path, params, margin=1.0, v_max=v_cap, envelope="circle", start_speed=start_speed
    )
    finish = None
    if path.closed and start_speed is not None:
        finish = float(
            achievable_speed_profile(path, params, margin=1.0, v_max=v_cap, envelope="circle")[0]
        )
    return traverse_time(path, profile, finish_speed=finish)


def _transition_cap(path: Path, transition_length: float, grip: float) -> np.ndarray:
    """Per-sample speed cap sqrt(grip / Delta kappa) from the curvature change within
    +-``transition_length`` (wrapping on closed paths)."""
    kappa = np.asarray(path.curvature, dtype=np.float64)
    reach = max(1, int(round(transition_length / path.spacing)))
    change = np.zeros_like(kappa)
    for shift in range(1, reach + 1):
        if path.closed:
            ahead = np.roll(kappa, -shift)
        else:
            ahead = np.concatenate([kappa[shift:], np.repeat(kappa[-1], shift)])
        jump = np.abs(ahead - kappa)
        change = np.maximum(change, jump)
        # the sample ``shift`` ahead sees the same jump behind it
        if path.closed:
            change = np.maximum(change, np.roll(jump, shift))
        else:
            change[shift:] = np.maximum(change[shift:], jump[:-shift])
    with np.errstate(divide="ignore"):
        return np.where(change > 0.0, np.sqrt(grip / np.maximum(change, 1e-12)), np.inf)
