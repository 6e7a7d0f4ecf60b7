"""`forceinv run`: one closed-loop run with its trajectory, metrics and plot.

The output folder gets ``trajectory.csv`` (the logged columns), ``trajectory.parquet``
(the same columns, the step wall times and the controller's per-step diagnostics, with
the run's description as metadata: :meth:`forceinv.sim.Trajectory.from_parquet` reads it
back, ``forceinv export-mcap`` turns it into an MCAP file), ``metrics.json`` and
``xy_cte.png``; every file is written atomically.
"""

from __future__ import annotations

import argparse
import json
import math
import shlex
from pathlib import Path

from forceinv.bench.experiment import RunSpec, default_internal_model, execute
from forceinv.cli_options import parse_set_options
from forceinv.files import atomic_write_text, check_writable_folder


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--controller", required=True,
        help="controller name (list: forceinv controllers; its --set keys: forceinv "
             "controllers NAME)",
    )
    parser.add_argument(
        "--path", required=True,
        help="ellipse, circle, figure8, slalom, a generator call such as 'circle(radius=100)', "
             "a circuit (Monza, Silverstone, Spielberg, chicane_circuit) or a track CSV",
    )
    parser.add_argument("--speed", type=float, required=True, help="reference speed (cap) [m/s]")
    parser.add_argument("--plant", default="model", choices=["model", "mujoco"],
                        help="the simulated car: the enhanced model or MuJoCo (default "
                             "%(default)s)")
    parser.add_argument(
        "--estimator", default="none", choices=["none", "ekf"],
        help="what the controller sees: the true state (none) or the EKF estimate from the "
             "MuJoCo car's IMUs, wheel speeds, motion capture and, with --odometry, LiDAR "
             "odometry (ekf; needs --plant mujoco; "
             "the log keeps the true state, with the estimate's errors as info columns) "
             "(default %(default)s)")
    parser.add_argument(
        "--odometry", default=None, metavar="METHOD",
        help="with --estimator ekf: feed the EKF LiDAR-odometry increments of METHOD "
             "(forceinv.odometry.METHODS, settings in brackets: 'svd_icp[metric=line]'); the "
             "car then carries its LiDAR; needs --arena-width, walls for it to see)")
    parser.add_argument(
        "--mocap-rate", type=float, default=None, metavar="HZ",
        help="with --estimator ekf: motion-capture pose updates per second (0: none; "
             "default 20)")
    parser.add_argument(
        "--arena-width", type=float, default=None, metavar="M",
        help="with --plant mujoco: walls along both sides of the path, M metres from its "
             "centre line (touching one ends the run as diverged)")
    parser.add_argument(
        "--internal-model",
        default=None,
        help="kinematic, kinematic_friction, dynamic, enhanced, enhanced_calibrated or a TOML "
             "file (default: the controller's own; on --plant mujoco enhanced_calibrated "
             "instead of enhanced)",
    )
    parser.add_argument("--mu-assumed", type=float, default=None,
                        help="mu of the internal model (default: the preset's)")
    parser.add_argument("--preset", default="thesis_sedan",
                        help="vehicle preset or TOML file (default %(default)s)")
    parser.add_argument(
        "--faithful", action="store_true",
        help="thesis protocol: no feasibility front end (default: the front end reshapes the "
             "reference to the friction budget)",
    )
    parser.add_argument(
        "--start-speed", type=float, default=0.0,
        help="initial speed [m/s] (default %(default)s, as the thesis)",
    )
    parser.add_argument(
        "--set", dest="set_options", action="append", default=None, metavar="KEY=VALUE",
        help="a controller option, typed by the controller (repeatable; e.g. --set k=1.5 "
             "--set solver=ipopt; keys: forceinv controllers NAME)",
    )
    parser.add_argument("--out", type=Path, required=True, help="output folder")


def run(args) -> int:
    out: Path = check_writable_folder(args.out)  # before simulating anything it could not save
    # unknown controller names fail here with the list of controllers; the default internal
    # model is named in the output
    internal = args.internal_model or default_internal_model(args.controller, args.plant)
    options = parse_set_options(args.controller, getattr(args, "set_options", None))
    spec = RunSpec(
        controller=args.controller,
        path=args.path,
        speed=args.speed,
        internal_model=internal,
        mu_assumed=args.mu_assumed,
        mode="faithful" if args.faithful else "default",
        plant=args.plant,
        preset=args.preset,
        start_speed=args.start_speed,
        options=options,
        estimator=args.estimator,
        odometry=getattr(args, "odometry", None),
        mocap_rate=getattr(args, "mocap_rate", None),
        arena_width=getattr(args, "arena_width", None),
    )
    row, trajectory, prepared = execute(spec, progress=True)
    out.mkdir(parents=True, exist_ok=True)
    trajectory.to_csv(out / "trajectory.csv")
    trajectory.to_parquet(out / "trajectory.parquet", metadata=run_metadata(spec, args))
    clean = {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in row.items()}
    atomic_write_text(out / "metrics.json", json.dumps(clean, indent=2))
    from forceinv.bench.plots import xy_and_cte
    xy_and_cte(trajectory, prepared.original, prepared.tracked, out / "xy_cte.png",
               title=f"{args.controller} on {args.path} at {args.speed} m/s ({spec.mode} mode)")
    print(prepared.report.describe())
    if prepared.reshape_report.changed:
        print(prepared.reshape_report.describe())
    width = max(len(k) for k in row)
    for key, value in row.items():
        text = f"{value:.4f}" if isinstance(value, float) else str(value)
        print(f"{key:<{width}}  {text}")
    print(f"wrote {out / 'trajectory.csv'}, {out / 'trajectory.parquet'}, "
          f"{out / 'metrics.json'}, {out / 'xy_cte.png'}")
    return 0


def command_line(args) -> str:
    """The ``forceinv run`` command line of ``args``, rebuilt from the parsed options
    (defaults spelled out, unset options left out), quoted for a POSIX shell."""
    words = ["forceinv", "run"]
    for name, value in vars(args).items():
        if name in ("command", "func") or value is None or value is False:
            continue
        option = "--" + name.replace("_", "-")
        words += [option] if value is True else [option, str(value)]
    return shlex.join(words)


def run_metadata(spec: RunSpec, args) -> dict:
    """What a run's ``trajectory.parquet`` records about it: controller, path, preset,
    plant, mode, internal model, estimator, speed, start speed and the command line."""
    return {"controller": spec.controller, "path": spec.path, "preset": spec.preset,
            "plant": spec.plant, "mode": spec.mode, "internal_model": spec.internal_model or "",
            "estimator": spec.estimator,
            "speed": spec.speed, "start_speed": spec.start_speed,
            "command": command_line(args)}
