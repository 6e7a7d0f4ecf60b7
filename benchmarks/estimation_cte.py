"""What driving from the EKF estimate costs in RMS CTE on the sec. 8.1 grid (never in tests).

Usage::

    python benchmarks/estimation_cte.py --estimator none --out est_none.csv
    python benchmarks/estimation_cte.py --estimator ekf --out est_ekf.csv
    python benchmarks/estimation_cte.py --table est_none.csv est_ekf.csv

Each run is ``forceinv run --plant mujoco --controller CONTROLLER --path P
--speed V [--estimator ekf]`` for the 4 x 4 grid (ellipse, circle, figure8,
slalom at 4, 5.5, 7 and 8.5 m/s), one row per run appended to ``--out`` as it
finishes (a rerun skips the runs already there); ``--mocap-rate 0`` drops the
motion-capture fixes (IMUs and wheel speeds alone: dead reckoning).  ``--table`` prints the
per-run RMS CTE side by side with the difference and the estimate's errors.
"""

from __future__ import annotations

import argparse
import csv
import math
from dataclasses import replace
from pathlib import Path

import numpy as np

from forceinv.bench.experiment import RunSpec, default_internal_model, resolve
from forceinv.bench.suites import PATHS, SPEEDS
from forceinv.estimation import EstimatingController, EstimatorSettings
from forceinv.progress import Progress

FIELDS = ("path", "speed", "estimator", "internal_model", "diverged", "completed", "rms_cte",
          "max_cte", "rms_speed_error", "est_rms_position", "est_rms_yaw_deg", "est_rms_v_x",
          "est_rms_v_y", "rejected")


def _rms(values) -> float:
    values = np.asarray(values, float)
    values = values[np.isfinite(values)]
    return float(np.sqrt(np.mean(values ** 2))) if values.size else math.nan


def run_one(controller: str, path: str, speed: float, estimator: str, internal: str,
            settings: EstimatorSettings | None = None) -> dict:
    extra = {} if estimator == "none" else {"estimator": estimator}
    spec = RunSpec(controller, path, speed, internal_model=internal, plant="mujoco", **extra)
    resolved = resolve(spec)
    if settings is not None and estimator != "none":
        inner = resolved.controller.controller
        resolved = replace(resolved, controller=EstimatingController(inner, resolved.plant,
                                                                      settings))
    row, trajectory, _ = resolved.execute()
    out = {"path": path, "speed": speed, "estimator": estimator, "internal_model": internal,
           "diverged": row["diverged"], "completed": row["completed"],
           "rms_cte": row["rms_cte"], "max_cte": row["max_cte"],
           "rms_speed_error": row["rms_speed_error"]}
    if estimator != "none":
        ex = trajectory.info_series("estimate_error_x")
        ey = trajectory.info_series("estimate_error_y")
        out.update(est_rms_position=_rms(np.hypot(ex, ey)),
                   est_rms_yaw_deg=math.degrees(_rms(trajectory.info_series(
                       "estimate_error_yaw"))),
                   est_rms_v_x=_rms(trajectory.info_series("estimate_error_v_x")),
                   est_rms_v_y=_rms(trajectory.info_series("estimate_error_v_y")),
                   rejected=int(np.nanmax(trajectory.info_series("estimate_rejected"))))
    return out


def table(files) -> None:
    rows = {}
    for file in files:
        with open(file, newline="") as handle:
            for row in csv.DictReader(handle):
                rows.setdefault((row["path"], float(row["speed"])), {})[row["estimator"]] = row
    print(f"{'path':<9}{'speed':>6}  {'CTE none':>9}{'CTE ekf':>9}{'delta':>8}"
          f"{'pos err':>9}{'yaw err':>9}  diverged (none/ekf)")
    deltas = []
    for (path, speed), by in sorted(rows.items()):
        base, est = by.get("none"), by.get("ekf")
        if base is None or est is None:
            continue
        b, e = float(base["rms_cte"]), float(est["rms_cte"])
        deltas.append(e - b)
        print(f"{path:<9}{speed:>6.1f}  {b:>9.3f}{e:>9.3f}{e - b:>+8.3f}"
              f"{float(est['est_rms_position']):>9.3f}{float(est['est_rms_yaw_deg']):>9.2f}"
              f"  {base['diverged']}/{est['diverged']}")
    if deltas:
        print(f"mean delta RMS CTE {np.mean(deltas):+.4f} m over {len(deltas)} runs")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--estimator", default="ekf", choices=["none", "ekf"])
    parser.add_argument("--controller", default="curvature_feedback_inverse")
    parser.add_argument("--internal-model", default=None,
                        help="default: the controller's own on MuJoCo (enhanced_calibrated)")
    parser.add_argument("--mocap-rate", type=float, default=20.0,
                        help="[Hz] motion-capture pose updates (0: none, IMU and wheels only)")
    parser.add_argument("--out", type=Path, default=None)
    parser.add_argument("--table", nargs="+", default=None, metavar="CSV")
    args = parser.parse_args()
    if args.table:
        table(args.table)
        return
    if args.out is None:
        parser.error("--out is required unless --table is given")
    internal = args.internal_model or default_internal_model(args.controller, "mujoco")
    done = set()
    if args.out.exists():
        with open(args.out, newline="") as handle:
            done = {(r["path"], float(r["speed"])) for r in csv.DictReader(handle)}
    todo = [(p, v) for p in PATHS for v in SPEEDS if (p, v) not in done]
    bar = Progress(len(todo), f"estimator {args.estimator}", unit="run")
    for path, speed in todo:
        settings = EstimatorSettings(mocap_rate=args.mocap_rate or None)
        row = run_one(args.controller, path, speed, args.estimator, internal, settings)
        new = not args.out.exists()
        with open(args.out, "a", newline="") as handle:
            writer = csv.DictWriter(handle, FIELDS)
            if new:
                writer.writeheader()
            writer.writerow(row)
        bar.update(1)
    bar.close()


if __name__ == "__main__":
    main()
