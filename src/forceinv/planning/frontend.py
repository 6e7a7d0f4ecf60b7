"""The feasibility front end: reference path in, reference the vehicle can actually follow out.

``FrontEnd(params).prepare(path)`` runs, in order:

1. :func:`~forceinv.planning.budget.friction_report` on the ORIGINAL demand
   (path and its ``v_ref``), so an infeasible benchmark cell can be explained;
2. :func:`~forceinv.planning.reshape.reshape_path`: curvature above the
   steering limit is reshaped away (the path is kept where it is feasible);
3. :func:`~forceinv.planning.speed_profile.achievable_speed_profile` on the
   reshaped geometry, capped by the original ``v_ref`` and (``cornering=True``,
   the default) by the speed at which the car can hold each curvature in
   steady cornering with ``steer_share`` of its steering
   (:mod:`~forceinv.planning.cornering`): the tracked reference never asks
   for more than ``margin`` of the friction budget, nor for a corner the
   steering or the car's balance cannot make.

``enabled=False`` is the faithful thesis mode (sec. 8.1 runs the references
as written): ``tracked`` is the original path, untouched, but the report is
still filled. Reports and benchmark rows say which mode produced them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from forceinv.errors import OptionError
from forceinv.params import VehicleParams
from forceinv.paths import Path
from forceinv.planning.budget import DEFAULT_MARGIN, FrictionReport, check_margin, friction_report
from forceinv.planning.cornering import (
    DEFAULT_CORNERING_MARGIN,
    DEFAULT_STEER_SHARE,
    cornering_envelope,
)
from forceinv.planning.reshape import (
    DEFAULT_CURVATURE_MARGIN,
    ReshapeReport,
    project_near,
    reshape_path,
)
from forceinv.planning.speed_profile import (
    achievable_speed_profile,
    minimum_lap_time,
    traverse_time,
)

MODES = ("default", "faithful")

DEFAULT_FRONT_END_CURVATURE_MARGIN = 0.85
"""The front end reshapes corners to 85 % of the kinematic curvature limit: at 95 %
(reshape_path's own default) the steady-state steer of any speed above a crawl
exceeds steer_max, and the cornering envelope would slow the car to walking pace."""

FALLBACK_CURVATURE_MARGINS = (0.9, DEFAULT_CURVATURE_MARGIN)

DEFAULT_LONGITUDINAL_MARGIN = 0.85
"""The tracked profile plans with 85 % of the actuator's acceleration and braking range.

At the full ``accel_min`` a real (or MuJoCo) car decelerates less than m a_min
would suggest: the braking torque also spins down the wheels, and the contact
slips.  A profile planned at the full range leaves the speed loop nothing to
catch up with: the car falls behind the profile over a long braking zone (the
profile then asks for more deceleration in time than per metre) and reaches
the corner too fast."""


@dataclass(frozen=True, eq=False)
class PreparedReference:
    """A reference after the front end.

    ``original``: the path as given; ``tracked``: what the controller should
    follow (reshaped geometry with the achievable speed profile as ``v_ref``
    in default mode, the original in faithful mode); ``report``: friction
    report of the ORIGINAL demand; ``tracked_report``: the same for the
    tracked reference; ``reshape_report``: what reshaping changed (``changed``
    False in faithful mode); ``mode``: ``"default"`` or ``"faithful"``;
    ``minimum_time``: point-mass lower bound [s] (see :func:`minimum_lap_time`)
    on traversing the TRACKED geometry under the original ``v_ref`` cap, the
    bound a run on this reference is compared with; ``original_minimum_time``:
    the same bound on the original geometry (reshaping opens tight corners,
    so ``minimum_time`` is usually the smaller of the two).
    """

    original: Path
    tracked: Path
    report: FrictionReport
    tracked_report: FrictionReport
    reshape_report: ReshapeReport
    mode: str
    margin: float
    minimum_time: float
    original_minimum_time: float

    @property
    def modified(self) -> bool:
        """True when the tracked reference differs from the original (geometry or speed)."""
        return self.tracked is not self.original

    @property
    def planned_time(self) -> float:
        """Traverse time [s] of the tracked reference at its own ``v_ref``."""
        return traverse_time(self.tracked, self.tracked.v_ref)

    def to_original(self, s_tracked, reach_m: float | None = None):
        """Map arc length(s) on the tracked path to the original: ``(s_original, lateral_offset)``.

        ``lateral_offset`` is the signed distance of the tracked point from the
        original (positive left). The search starts from the original arc
        length matched to the neighbouring tracked samples and stays local,
        so a point near a crossing (figure-8) keeps to its own branch.
        """
        tracked, reshape = self.tracked, self.reshape_report
        point = tracked.at(s_tracked)
        matched = np.asarray(reshape.original_s, dtype=np.float64)
        if matched.size != len(tracked):  # no reshaping: both paths share their arc-length grid
            hint = point.s
        elif tracked.closed:
            period = self.original.length
            lap = np.append(
                np.unwrap(matched, period=period), np.unwrap(matched, period=period)[0] + period
            )
            hint = np.interp(point.s, tracked.polyline.s, lap)
        else:
            hint = np.interp(point.s, tracked.s, matched)
        if reach_m is None:
            reach_m = 3.0 * reshape.max_lateral_deviation + abs(reshape.length_change) + 1.0
        s_original, lateral = project_near(self.original, point.x, point.y, hint, reach_m=reach_m)
        if np.ndim(s_tracked) == 0:
            return float(s_original[0]), float(lateral[0])
        return s_original, lateral

    def summary(self) -> dict:
        """Flat dict for benchmark tables: mode, original demand, reshaping, planned speeds."""
        row = {"mode": self.mode, "margin": self.margin}
        row.update({f"demand_{k}": v for k, v in self.report.summary().items()})
        row.update({f"reshape_{k}": v for k, v in self.reshape_report.summary().items()})
        row["tracked_max_utilisation"] = self.tracked_report.max_utilisation
        row["tracked_min_speed"] = float(np.min(self.tracked.v_ref))
        row["tracked_max_speed"] = float(np.max(self.tracked.v_ref))
        row["planned_time"] = self.planned_time
        row["minimum_time"] = self.minimum_time
        row["original_minimum_time"] = self.original_minimum_time
        return row

    def describe(self) -> str:
        lines = [f"[{self.mode} mode] {self.report.describe()}"]
        if self.mode == "faithful":
            lines.append("Faithful mode: the reference is tracked as written.")
        else:
            lines.append(self.reshape_report.describe())
            v = self.tracked.v_ref
            lines.append(
                f"Tracked speed {np.min(v):.2f}-{np.max(v):.2f} m/s "
                f"(cap {np.max(self.original.v_ref):.2f} m/s), "
                f"peak utilisation {self.tracked_report.max_utilisation:.0%} "
                f"(margin {self.margin:.0%}); planned time {self.planned_time:.2f} s, "
                f"point-mass bound {self.minimum_time:.2f} s."
            )
        return "\n".join(lines)


class FrontEnd:
    """Feasibility front end (screen, reshape, speed profile) for one vehicle.

    ``FrontEnd(params).prepare(path)``; the options are documented on the
    constructor, ``enabled=False`` is the faithful thesis mode.
    """

    def __init__(self, params: VehicleParams, margin: float = DEFAULT_MARGIN, enabled: bool = True,
                 curvature_margin: float = DEFAULT_FRONT_END_CURVATURE_MARGIN,
                 transition_time: float = 0.25, cornering: bool = True,
                 steer_share: float = DEFAULT_STEER_SHARE,
                 cornering_margin: float = DEFAULT_CORNERING_MARGIN,
                 longitudinal_margin: float = DEFAULT_LONGITUDINAL_MARGIN):
        """Configure the front end for one vehicle.

        Parameters
        ----------
        params : VehicleParams
            The vehicle whose friction budget, steering limit and cornering
            envelope the tracked reference must respect.
        margin : float, default DEFAULT_MARGIN
            Share of ``mu g`` the tracked reference may use, in (0, 1].
        enabled : bool, default True
            False is the faithful thesis mode: the path is reported on but
            tracked as given.
        curvature_margin : float, default DEFAULT_FRONT_END_CURVATURE_MARGIN
            Share of the steering-limit curvature the reshaped path may use, in (0, 1].
        transition_time : float, default 0.25
            [s] Curvature jumps within the distance the car covers in this
            time count as steps the car must take at a speed whose
            lateral-acceleration step fits the planning budget (see
            :func:`~forceinv.planning.speed_profile.achievable_speed_profile`);
            0 disables it.
        cornering : bool, default True
            Also cap the speed by the steady-state cornering envelope.
        steer_share : float, default DEFAULT_STEER_SHARE
            Share of ``steer_max`` the envelope plans for the steady steer, in (0, 1].
        cornering_margin : float, default DEFAULT_CORNERING_MARGIN
            Share of the car's largest steady lateral acceleration the
            envelope uses where grip limits it, in (0, 1].
        longitudinal_margin : float, default DEFAULT_LONGITUDINAL_MARGIN
            Share of the actuator's acceleration range (``accel_max``,
            ``-accel_min``) the speed profile plans with, in (0, 1].

        Raises
        ------
        OptionError
            When ``params`` is not a :class:`~forceinv.params.VehicleParams`,
            or a margin or ``transition_time`` is out of range.
        """
        if not isinstance(params, VehicleParams):
            raise OptionError(f"params must be a VehicleParams, got {type(params).__name__}")
        if not (isinstance(transition_time, (int, float)) and math.isfinite(transition_time)
                and transition_time >= 0):
            raise OptionError(f"invalid transition_time={transition_time!r}: must be >= 0 s")
        self.transition_time = float(transition_time)
        self.cornering = bool(cornering)
        self.steer_share = check_margin(steer_share, "steer_share")
        self.cornering_margin = check_margin(cornering_margin, "cornering_margin")
        self.longitudinal_margin = check_margin(longitudinal_margin, "longitudinal_margin")
        self.params = params
        self.margin = check_margin(margin, "margin")
        self.curvature_margin = check_margin(curvature_margin, "curvature_margin")
        self.enabled = bool(enabled)

    def reshape_margins(self) -> list[float]:
        """Curvature margins tried in turn: ``curvature_margin``, then the tighter
        limits of :data:`FALLBACK_CURVATURE_MARGINS` above it (a larger radius can
        need a bulge that does not fit before an open path ends)."""
        return [self.curvature_margin] + [
            m for m in FALLBACK_CURVATURE_MARGINS if m > self.curvature_margin
        ]

    @property
    def mode(self) -> str:
        return "default" if self.enabled else "faithful"

    def __repr__(self) -> str:
        return (f"FrontEnd(params={self.params.name!r}, margin={self.margin}, "
                f"curvature_margin={self.curvature_margin}, mode={self.mode!r})")

    def prepare(self, path: Path, start_speed: float | None = None) -> PreparedReference:
        """Screen ``path`` and, in default mode, make it achievable (see the module docstring).

        Parameters
        ----------
        path : Path
            The reference with its demanded speed ``v_ref``.
        start_speed : float or None, default None
            [m/s] Speed at the start of the path (0 for the thesis' standing
            start): the tracked profile and the time bounds include the
            launch from it.  None: the profile starts at whatever speed the
            budget allows.

        Returns
        -------
        PreparedReference
            The original and tracked references, their friction reports, what
            reshaping changed, the mode and the point-mass time bounds.

        Raises
        ------
        OptionError
            When ``path`` is not a :class:`~forceinv.paths.Path`, or
            ``start_speed`` is negative or not finite.
        """
        if not isinstance(path, Path):
            raise OptionError(f"path must be a forceinv.paths.Path, got {type(path).__name__}")
        if start_speed is not None and not (isinstance(start_speed, (int, float))
                                            and math.isfinite(start_speed) and start_speed >= 0):
            raise OptionError(
                f"invalid start_speed={start_speed!r}: must be a finite speed >= 0 m/s"
            )
        report = friction_report(path, self.params, margin=self.margin)
        original_bound = minimum_lap_time(path, self.params, start_speed=start_speed)
        if not self.enabled:
            reshape_report = ReshapeReport.unchanged(
                path,
                "front end disabled (faithful mode)",
                self.curvature_margin * report.kappa_max,
                report.kappa_max,
            )
            return PreparedReference(
                path,
                path,
                report,
                report,
                reshape_report,
                "faithful",
                self.margin,
                original_bound,
                original_bound,
            )
        geometry = None
        for curvature_margin in self.reshape_margins():
            try:
                geometry, reshape_report = reshape_path(
                    path, self.params, curvature_margin=curvature_margin
                )
                break
            except (
                ValueError
            ) as error:  # try a tighter limit (less reshaping); if none fits, say why
                failure = error
        if geometry is None:  # no local reshaping fits: track the geometry as given
            geometry = path
            reshape_report = ReshapeReport.unchanged(
                path,
                f"reshaping failed: {failure}",
                self.curvature_margin * report.kappa_max,
                report.kappa_max,
            )
        # The reshaped geometry carries the original speed demand (matched point by point)
        # as its cap.
        cap = np.asarray(geometry.v_ref, dtype=float)
        if self.cornering:
            envelope = cornering_envelope(self.params, float(np.max(cap)), self.steer_share,
                                          self.cornering_margin)
            cap = np.minimum(cap, envelope.speed_limit(geometry.curvature))
        profile = achievable_speed_profile(
            geometry,
            self.params,
            margin=self.margin,
            v_max=cap,
            start_speed=start_speed,
            transition_length=self.transition_time * float(np.max(geometry.v_ref)),
            longitudinal_margin=self.longitudinal_margin,
        )
        if geometry is path and np.array_equal(profile, path.v_ref):
            tracked = path
        else:
            tracked = geometry.with_speed(profile)
        tracked_report = friction_report(tracked, self.params, margin=self.margin)
        bound = original_bound if geometry is path else minimum_lap_time(geometry, self.params,
                                                                         start_speed=start_speed)
        return PreparedReference(
            path,
            tracked,
            report,
            tracked_report,
            reshape_report,
            "default",
            self.margin,
            bound,
            original_bound,
        )
