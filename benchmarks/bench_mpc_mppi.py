"""Compute time and tracking of the MPC and MPPI controllers on the model plant.

Never asserted in tests.

Usage::

    python benchmarks/bench_mpc_mppi.py [--speeds 4,7,10] [--laps 1] [--quick] [--no-solvers]

For each reference speed v the references are sized for a lateral
acceleration ``--a-lat`` (3 m/s^2 by default): a circle of radius
max(15 m, v^2 / a_lat) and an ellipse with semi-axes (A, A/2),
A = max(40 m, 4 v^2 / a_lat) (peak curvature A / (A/2)^2 = 4 / A, so the
tightest part of the ellipse sees a_lat, its flanks much less).  Each run
starts on the path at the reference speed and drives one lap on the thesis
sedan ModelPlant (enhanced model, every layer on, 4 ms).

Reported per run: RMS CTE and RMS speed error after the first 2 s, the
divergence flag, and the compute time of each re-plan (MPC: one NLP solve;
MPPI: one sampling iteration) as wall-clock median and p95 (what a real-time
loop sees) and process CPU time median (all threads; on a loaded machine it
separates our work from waiting), plus the 4 ms control step (median / p95
over every step, re-plan steps included).  The machine load average is
printed with the results: on a shared machine the wall-clock p95 moves with
the neighbours.

``--solvers`` compares the NLP back ends of the MPC (H = 10, circle at 7 m/s):
Gauss-Newton SQP with hpipm (the default) and with qrqp, exact-Hessian fatrop
and ipopt.  ``--models`` compares the internal models (dynamic / enhanced) for
both controllers.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from forceinv.control import make
from forceinv.params import load_preset
from forceinv.paths import circle, ellipse
from forceinv.plants import ModelPlant
from forceinv.sim.rollout import rollout


def references(speed: float, a_lat: float):
    radius = max(15.0, speed * speed / a_lat)
    semi_major = max(40.0, 4.0 * speed * speed / a_lat)
    return [circle(radius, speed=speed), ellipse(semi_major, semi_major / 2.0, speed=speed)]


def _stats(values: np.ndarray) -> tuple[float, float]:
    values = values[np.isfinite(values)]
    if values.size == 0:
        return float("nan"), float("nan")
    return float(np.median(values)), float(np.percentile(values, 95))


def run(name: str, options: dict, path, params, max_time: float | None = None) -> dict:
    controller = make(name, **options)
    start = time.perf_counter()
    trajectory = rollout(ModelPlant(params), controller, path, params, max_time=max_time)
    wall = time.perf_counter() - start
    settled = trajectory["time"] > 2.0
    cte = trajectory["cte"][settled]
    speed_error = (trajectory["v_x"] - trajectory["speed_ref"])[settled]
    key, cpu_key = (
        ("solve_time_us", "solve_cpu_us") if name == "mpc" else ("plan_time_us", "plan_cpu_us")
    )
    plan_median, plan_p95 = _stats(trajectory.info_series(key))
    cpu_median, _ = _stats(trajectory.info_series(cpu_key))
    step_median, step_p95 = _stats(trajectory.info_series("step_time_us"))
    iterations = (
        trajectory.info_series("iterations") if name == "mpc" else trajectory.info_series("ess")
    )
    return {
        "path": f"{path.name}",
        "speed": float(path.v_ref[0]),
        "length": path.length,
        "completed": trajectory.completed,
        "diverged": trajectory.diverged,
        "rms_cte": float(np.sqrt(np.mean(cte**2))) if cte.size else float("nan"),
        "rms_dv": float(np.sqrt(np.mean(speed_error**2))) if speed_error.size else float("nan"),
        "plan_median": plan_median,
        "plan_p95": plan_p95,
        "cpu_median": cpu_median,
        "step_median": step_median,
        "step_p95": step_p95,
        "plans": int(np.isfinite(trajectory.info_series(key)).sum()),
        "fallback": float(np.mean(trajectory.info_series("fallback"))),
        "extra": float(np.nanmedian(iterations))
        if np.any(np.isfinite(iterations))
        else float("nan"),
        "wall": wall,
    }


HEADER = (
    f"{'controller':26s} {'path':8s} {'v':>5s} {'done':>5s} {'div':>5s} {'rmsCTE':>8s} "
    f"{'rmsDv':>7s} {'plan med':>9s} {'p95':>7s} {'cpu med':>8s} {'step med':>9s} {'p95':>7s} "
    f"{'plans':>6s} {'fb':>5s} {'it/ESS':>7s}"
)


def print_row(label: str, row: dict) -> None:
    print(
        f"{label:26s} {row['path']:8s} {row['speed']:5.1f} {str(row['completed']):>5s} "
        f"{str(row['diverged']):>5s} {row['rms_cte']:8.4f} {row['rms_dv']:7.4f} "
        f"{row['plan_median']:8.0f}u {row['plan_p95']:6.0f}u {row['cpu_median']:7.0f}u "
        f"{row['step_median']:8.0f}u {row['step_p95']:6.0f}u "
        f"{row['plans']:6d} {row['fallback']:5.3f} {row['extra']:7.1f}",
        flush=True,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--speeds", default="4,7,10")
    parser.add_argument("--a-lat", type=float, default=3.0)
    parser.add_argument("--preset", default="thesis_sedan")
    parser.add_argument(
        "--max-time", type=float, default=None, help="cap each run [s] (default: one lap)"
    )
    parser.add_argument("--quick", action="store_true", help="one speed (7 m/s), 10 s runs")
    parser.add_argument("--solvers", action="store_true", help="also compare the MPC's NLP solvers")
    parser.add_argument("--models", action="store_true", help="also compare internal models")
    args = parser.parse_args()
    params = load_preset(args.preset)
    speeds = [7.0] if args.quick else [float(v) for v in args.speeds.split(",")]
    max_time = 10.0 if args.quick and args.max_time is None else args.max_time
    controllers = [
        ("mpc H=10", "mpc", {"horizon": 10}),
        ("mpc H=25", "mpc", {"horizon": 25}),
        ("mppi K=500 H=25", "mppi", {"samples": 500, "horizon": 25}),
    ]
    print(f"load average before: {os.getloadavg()}, cpus: {os.cpu_count()}")
    # Warm-up: numba compilation / cache load and the NLP builds are not part of the timings.
    warm = circle(20.0, speed=6.0)
    for _, name, options in controllers:
        run(name, options, warm, params, max_time=0.5)
    print(HEADER)
    for speed in speeds:
        for path in references(speed, args.a_lat):
            for label, name, options in controllers:
                print_row(label, run(name, options, path, params, max_time=max_time))
    if args.solvers:
        print("\nMPC NLP back ends (H = 10, circle at 7 m/s, 10 s)")
        print(HEADER)
        path = references(7.0, args.a_lat)[0]
        for solver in ("sqp", "sqp_qrqp", "fatrop", "ipopt"):
            print_row(f"mpc {solver}", run("mpc", {"solver": solver}, path, params, max_time=10.0))
    if args.models:
        print("\nInternal models (7 m/s, 10 s)")
        print(HEADER)
        for path in references(7.0, args.a_lat):
            for model in ("dynamic", "enhanced"):
                for label, name, options in controllers:
                    print_row(
                        f"{label} {model}",
                        run(name, dict(options, internal_model=model), path, params, max_time=10.0),
                    )
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    main()
