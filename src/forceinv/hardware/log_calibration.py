"""Fit the effective model from a recorded session with motion capture (thesis A.1).

The calibration fit (:func:`forceinv.calibration.fit.fit`) works on
:class:`~forceinv.calibration.manoeuvres.ManoeuvreLog` s: states on a uniform grid and the
commands that drove them.  :func:`session_manoeuvres` makes them from a session:

1. motion capture -> states: the tracked body's positions and unwrapped yaw are smoothed
   interpolated onto a grid of step ``dt``, then smoothed and differentiated by a
   Savitzky-Golay filter (cubic, over ``smoothing`` seconds), giving the world velocity and
   the yaw rate; the velocity is rotated by -yaw into the body frame (v_x, v_y).  Roll
   comes from the quaternion (ZYX angles).
2. pulse widths -> commands: the command in force at each grid time (held between
   commands) through the car's :class:`~forceinv.hardware.pwm.PwmMap` gives the drive
   force [N] and the road-wheel steer command [rad].
3. the road-wheel angle is not measured: the log's steer column is the command passed
   through the preset's first-order lag (``steer_lag``), so ``steer_lag`` itself is not
   fitted from a log.
4. segments: the grid is cut where tracking is lost (a gap longer than ``max_gap``) or the
   car is slower than ``min_speed`` (the single-track model's slip angles are undefined at
   rest); a stretch of at least ``COAST_MIN`` seconds with zero drive force and zero steer
   becomes a ``coast_down`` manoeuvre (the drag stage fits on these), every other stretch
   a lateral one (labelled ``steer_step``: the tire stage fits on these).  Every fourth
   segment is held out for the reported prediction error when there are four or more.

The v_y of the fit is the ground-plane velocity at the roll axis; the mocap body's origin
is taken to be that point (put the rigid body's pivot there in Motive).
"""

from __future__ import annotations

import hashlib
import math
import sys
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError, PathError

__all__ = ["COAST_MIN", "LOG_FITTED", "calibrate_from_log", "log_description", "run",
           "session_manoeuvres"]

COAST_MIN = 1.0
"""Shortest zero-drive, zero-steer stretch taken as a coast-down [s]."""
LOG_FITTED = ("cornering_stiffness_front", "cornering_stiffness_rear", "mu",
              "drag_coefficient", "rolling_resistance")
"""Parameters fitted from a log (the steering lag is not observable without a steer
sensor)."""


def _smooth(time: np.ndarray, values: np.ndarray, window: float, step: float):
    """Savitzky-Golay value and first derivative on a uniform grid of ``step``.

    The samples (at any, possibly uneven, times) are first interpolated linearly onto the
    grid, so the filter's derivative uses the true spacing.  Returns the grid too.
    """
    from scipy.signal import savgol_filter

    grid = np.arange(time[0], time[-1] + 0.5 * step, step)
    uniform = np.column_stack([np.interp(grid, time, values[:, i])
                               for i in range(values.shape[1])])
    length = max(5, int(round(window / step)) | 1)
    if length > grid.size:
        length = grid.size if grid.size % 2 else grid.size - 1
    order = min(3, length - 1)
    value = savgol_filter(uniform, length, order, axis=0, mode="interp")
    slope = savgol_filter(uniform, length, order, deriv=1, delta=step, axis=0, mode="interp")
    return grid, value, slope


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of every run of True."""
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True))


def session_manoeuvres(log, params, pwm_map, *, dt: float = 0.004, min_speed: float = 0.5,
                       smoothing: float = 0.08, max_gap: float = 0.05,
                       min_duration: float = 0.6):
    """Cut a session's motion capture and commands into calibration manoeuvre logs.

    Parameters
    ----------
    log : SessionLog
        From :func:`forceinv.hardware.replay.load_log` (needs ``/mocap`` and ``/commands``).
    params : VehicleParams
        The preset (its ``steer_lag`` models the unmeasured road-wheel angle).
    pwm_map : PwmMap
        Pulse widths -> (steer, drive force).
    dt : float, default 0.004
        [s] Grid step of the logs (the fit's integration step).
    min_speed : float, default 0.5
        [m/s] Samples slower than this are left out.
    smoothing : float, default 0.08
        [s] Savitzky-Golay window for the mocap derivatives.
    max_gap : float, default 0.05
        [s] A longer gap between valid mocap poses splits a segment.
    min_duration : float, default 0.6
        [s] Shorter segments are dropped.

    Returns
    -------
    list of ManoeuvreLog
        The segments, in time order.

    Raises
    ------
    PathError
        When the log has too little valid motion capture or no usable segment.
    OptionError
        For invalid settings.
    """
    from forceinv.calibration.manoeuvres import ManoeuvreLog, ManoeuvreSpec, summarize
    from forceinv.hardware.replay import yaw_roll

    for name, value in (("dt", dt), ("min_speed", min_speed), ("smoothing", smoothing),
                        ("max_gap", max_gap), ("min_duration", min_duration)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise OptionError(f"invalid {name}={value!r}: must be a positive number")
    valid = log.mocap_valid & np.all(np.isfinite(log.mocap_position), axis=1) \
        & np.all(np.isfinite(log.mocap_orientation), axis=1)
    if np.count_nonzero(valid) < 10:
        raise PathError(f"{log.path}: calibration needs motion capture (/mocap with tracked "
                        f"poses); the log has {np.count_nonzero(valid)} valid poses")
    time = log.mocap_time[valid]
    position = log.mocap_position[valid]
    yaw, roll = yaw_roll(log.mocap_orientation[valid])
    yaw = np.unwrap(yaw)
    # Tracking pieces: smoothed and differentiated separately.
    breaks = np.flatnonzero(np.diff(time) > max_gap) + 1
    pieces = np.split(np.arange(time.size), breaks)
    steer_command = np.array([pwm_map.to_command(t, s)[0] for t, s in
                              zip(log.throttle_us, log.steering_us, strict=True)])
    force_command = np.array([pwm_map.to_command(t, s)[1] for t, s in
                              zip(log.throttle_us, log.steering_us, strict=True)])
    tau = max(float(params.steer_lag), 1e-6)
    blend = 1.0 - math.exp(-dt / tau)
    logs = []
    for piece in pieces:
        if piece.size < 10:
            continue
        t = time[piece]
        series = np.column_stack([position[piece, 0], position[piece, 1], yaw[piece]])
        if t[-1] - t[0] < 3 * dt:
            continue
        grid, smoothed, velocity = _smooth(t, series, smoothing, dt)
        x, y, heading_grid = smoothed.T
        vx_w, vy_w, yaw_rate = velocity.T
        c, s = np.cos(heading_grid), np.sin(heading_grid)
        v_x = c * vx_w + s * vy_w
        v_y = -s * vx_w + c * vy_w
        roll_grid = np.interp(grid, t, roll[piece])

        index = np.searchsorted(log.command_time, grid + 0.25 * dt, side="right") - 1
        neutral = pwm_map.to_command(1500.0, 1500.0)
        steer_cmd = np.where(index >= 0, steer_command[np.maximum(index, 0)], neutral[0])
        force = np.where(index >= 0, force_command[np.maximum(index, 0)], neutral[1])
        steer_cmd = np.clip(steer_cmd, -params.steer_max, params.steer_max)
        force = np.clip(force, params.mass * params.accel_min, params.mass * params.accel_max)
        steer = np.empty(grid.size)
        steer[0] = steer_cmd[0]
        for k in range(1, grid.size):
            steer[k] = steer[k - 1] + blend * (steer_cmd[k - 1] - steer[k - 1])
        states = np.column_stack([x, y, heading_grid,
                                  v_x, v_y, yaw_rate, roll_grid,
                                  np.gradient(roll_grid, grid), steer])
        moving = v_x >= min_speed
        for start, stop in _runs(moving):
            if (stop - start - 1) * dt < min_duration:
                continue
            # coast-downs: long enough stretches with neither drive nor steer
            idle = (np.abs(force[start:stop - 1]) < 1e-9) & (np.abs(steer_cmd[start:stop - 1])
                                                             < 1e-9)
            cuts = []
            for a, b in _runs(idle):
                if (b - a) * dt >= COAST_MIN:
                    cuts.append((start + a, start + b, "coast_down"))
            bounds, cursor = [], start
            for a, b, kind in cuts:
                if a > cursor:
                    bounds.append((cursor, a, "steer_step"))
                bounds.append((a, b, kind))
                cursor = b
            if cursor < stop - 1:
                bounds.append((cursor, stop - 1, "steer_step"))
            for a, b, kind in bounds:
                if (b - a) * dt < min_duration:
                    continue
                seg_states = states[a:b + 1].copy()
                seg_commands = np.column_stack([force[a:b], steer_cmd[a:b]])
                seg_time = grid[a:b + 1] - grid[a]
                steer_peak = float(np.max(np.abs(seg_commands[:, 1])))
                spec = ManoeuvreSpec(kind, speed=float(max(np.mean(seg_states[:, 3]), 1e-3)),
                                     steer=0.0 if kind == "coast_down" else steer_peak,
                                     duration=float(seg_time[-1]))
                manoeuvre = ManoeuvreLog(spec=spec, dt=float(dt), time=seg_time,
                                         states=seg_states, commands=seg_commands)
                manoeuvre.summary = summarize(manoeuvre)
                manoeuvre.summary["log_start"] = float(grid[a])
                logs.append(manoeuvre)
    if not logs:
        raise PathError(f"{log.path}: no stretch of at least {min_duration:g} s above "
                        f"{min_speed:g} m/s with tracked motion capture; nothing to fit")
    return logs


def _file_digest(path: Path) -> str:
    digest = hashlib.sha256()
    with path.open("rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()[:16]


def calibrate_from_log(path, preset="f1tenth", pwm=None, *, dt: float = 0.004,
                       fitted=LOG_FITTED, staged: bool = True, body_id: int | None = None,
                       min_speed: float = 0.5, progress=None):
    """Fit the enhanced model to a recorded session (motion capture + commands).

    Parameters
    ----------
    path : str or pathlib.Path
        An MCAP session with ``/commands`` and ``/mocap``.
    preset : str, pathlib.Path or VehicleParams, default "f1tenth"
        The starting parameters (unfitted values are kept).
    pwm : PwmMap, str or None, default None
        The pulse-width maps, a preset or TOML file holding them; None: ``preset``'s.
    dt : float, default 0.004
        [s] Grid step of the manoeuvre logs.
    fitted : sequence of str, default LOG_FITTED
        Parameters to fit (names of :data:`forceinv.calibration.FIT_PARAMETERS`).
    staged : bool, default True
        Staged fit (else joint), as :func:`forceinv.calibration.fit.fit`.
    body_id : int, optional
        The car's rigid body (default the first in the log).
    min_speed : float, default 0.5
        [m/s] Slower samples are left out.
    progress : callable, optional
        Called with progress messages.

    Returns
    -------
    CalibrationResult
        As :func:`forceinv.calibration.calibrate`; ``plant`` names the log and
        ``train_logs`` / ``heldout_logs`` hold the segments.

    Raises
    ------
    PathError
        For an unreadable log or one without usable motion capture.
    ParameterError
        For an unknown preset or PWM source.
    OptionError
        For ``steer_lag`` in ``fitted`` or invalid settings.
    """
    from forceinv import params as parameters
    from forceinv.calibration.fit import FIT_PARAMETERS
    from forceinv.calibration.fit import fit as fit_model
    from forceinv.hardware.replay import load_log
    from forceinv.vehicle import enhanced

    say = progress or (lambda message: None)
    fitted = tuple(dict.fromkeys(fitted))
    unknown = [name for name in fitted if name not in FIT_PARAMETERS]
    if unknown or not fitted:
        raise OptionError(f"unknown fitted parameter(s) {unknown}; choose from "
                          f"{', '.join(FIT_PARAMETERS)}")
    if "steer_lag" in fitted:
        raise OptionError("steer_lag cannot be fitted from a log: the road-wheel angle is not "
                          "measured (it is modelled with the preset's lag)")
    base = parameters.resolve(preset)
    pwm_map = _pwm_map(pwm if pwm is not None else preset)
    path = Path(path)
    log = load_log(path, body_id)
    segments = session_manoeuvres(log, base, pwm_map, dt=dt, min_speed=min_speed)
    heldout = segments[3::4] if len(segments) >= 4 else []
    train = [s for i, s in enumerate(segments) if len(segments) < 4 or i % 4 != 3]
    kinds = {kind: sum(s.spec.kind == kind for s in segments) for kind in
             ("coast_down", "steer_step")}
    say(f"{len(segments)} segments from {path.name} ({kinds['coast_down']} coast-downs, "
        f"{kinds['steer_step']} lateral; {sum(s.duration for s in segments):.1f} s), "
        f"{len(heldout)} held out")
    say("fitting the enhanced model")
    result = fit_model(train, base, heldout or None, fitted=fitted, staged=staged,
                       config=enhanced.DEFAULT_CONFIG)
    result.plant = f"session {path.name}"
    result.fingerprint = _file_digest(path)
    result.settings = {"plant": "log", "log": str(path), "dt": dt, "staged": staged,
                       "body_id": log.body_id, "min_speed": min_speed}
    result.train_logs, result.heldout_logs = train, heldout
    result.params = result.params.replace(name=f"{base.name}_log_calibrated")
    return result


def _pwm_map(source):
    from forceinv import params as parameters
    from forceinv.hardware.pwm import PwmMap
    from forceinv.params import VehicleParams

    if isinstance(source, PwmMap):
        return source
    if isinstance(source, VehicleParams):
        source = source.name
    text = str(source)
    if text in parameters.preset_names():
        return PwmMap.from_preset(text)
    return PwmMap.from_file(text)


def log_description(result, preset_name: str, out: str = "FILE.toml") -> str:
    """Date-free provenance for a parameter file calibrated from a log."""
    s = result.settings
    text = (f"Enhanced-model ({result.config.tire} tires) parameters calibrated from the "
            f"recorded {result.plant} (motion capture + PWM commands) for preset {preset_name} "
            f"[log sha256 {result.fingerprint}]. Fitted by "
            f"{'staged' if s.get('staged', True) else 'joint'} bounded least squares on "
            f"{result.fit_horizon:.2f} s windows: {', '.join(result.fitted)}; every other value "
            f"is the preset's. Prediction error over {result.eval_horizon:.2f} s windows, "
            f"normalised (1 = predict no change), preset -> calibrated: training "
            f"{result.train_before.normalized:.3f} -> {result.train_after.normalized:.3f}")
    if result.heldout_after is not None:
        text += (f", held-out {result.heldout_before.normalized:.3f} -> "
                 f"{result.heldout_after.normalized:.3f}")
    return text + (f". Generated by: forceinv calibrate --log {Path(s['log']).name} "
                   f"--preset {preset_name} --out {out}")


def run(args) -> int:
    """``forceinv calibrate --log LOG``: fit, print the table, write the parameter file."""
    from forceinv import params as parameters
    from forceinv.calibration.command import _check_out
    from forceinv.progress import is_quiet

    out = _check_out(Path(args.out))
    for option, value in (("--tire", args.tire), ("--plant-mu", args.plant_mu)):
        if value is not None:
            raise OptionError(f"{option} applies to a plant, not to --log (the log is the "
                              "plant)")
    if args.reduced:
        raise OptionError("--reduced selects simulated manoeuvres; it does not apply to --log")
    preset = parameters.resolve(args.preset)
    preset_name = args.preset if args.preset in parameters.preset_names() else preset.name

    def progress(message: str) -> None:
        if not (args.quiet or is_quiet()):
            print(f"forceinv calibrate: {message}", file=sys.stderr)

    result = calibrate_from_log(args.log, preset, pwm=args.preset, staged=not args.joint,
                                progress=progress)
    from forceinv.calibration.command import write_result

    return write_result(result, out, log_description(result, preset_name, str(out)),
                        f"calibration of preset {preset_name} from {result.plant}")
