"""`forceinv bench fidelity|mu|single|speed|circuits`: the sweep suites on the command line."""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import replace
from pathlib import Path

from forceinv import paths
from forceinv.bench import suites
from forceinv.bench.experiment import FIDELITY_LEVELS, INTERNAL_MODELS, RunSpec
from forceinv.bench.sweep import is_error_row, run_sweep
from forceinv.cli_options import options_for, parse_assignments
from forceinv.errors import OptionError
from forceinv.params import MAX_SPEED


def _names(text: str | None, name: str = "list") -> list[str] | None:
    """A comma-separated option as a list without repeats (None: the option was not given)."""
    if text is None:
        return None
    names = list(dict.fromkeys(t.strip() for t in text.split(",") if t.strip()))
    if not names:
        raise OptionError(f"--{name} {text!r} names nothing; leave it out for the default")
    return names


def _floats(text: str | None, name: str) -> list[float] | None:
    if text is None:
        return None
    try:
        values = list(dict.fromkeys(float(t) for t in text.split(",") if t.strip()))
    except ValueError:
        raise OptionError(f"--{name} must be comma-separated numbers, got {text!r}") from None
    if not values:
        raise OptionError(f"--{name} {text!r} names no value; leave it out for the default")
    bad = [v for v in values if not (v > 0 and math.isfinite(v))]
    if bad:
        raise OptionError(f"--{name} values must be positive, got {bad}")
    return values


def with_options(specs: list[RunSpec], items) -> list[RunSpec]:
    """``specs`` with the ``--set KEY=VALUE`` options of each spec's controller.

    Every selected controller gets the keys it accepts, typed by its own
    settings (:func:`forceinv.cli_options.options_for`); a key that no
    selected controller accepts is an OptionError listing the valid keys, and
    a note on stderr names the controllers a key does not apply to.
    """
    if not items:
        return specs
    controllers = list(dict.fromkeys(spec.controller for spec in specs))
    chosen = options_for(controllers, items)
    for key in dict.fromkeys(key for key, _ in parse_assignments(items)):
        without = [name for name in controllers if key not in chosen[name]]
        if without:
            print(f"note: --set {key} applies to "
                  f"{', '.join(n for n in controllers if key in chosen[n])}; not to "
                  f"{', '.join(without)}", file=sys.stderr)
    return [replace(spec, options={**dict(spec.options), **chosen[spec.controller]})
            for spec in specs]


class Suite:
    """One suite subcommand (an object with the add_arguments / run pair the CLI expects)."""

    def __init__(self, name: str, doc: str):
        self.name = name
        self.__doc__ = doc

    def add_arguments(self, parser: argparse.ArgumentParser) -> None:
        default_controllers = (", ".join(suites.CIRCUIT_CONTROLLERS) if self.name == "circuits"
                               else "all but mpc, mppi")
        parser.add_argument(
            "--controllers", help=f"comma-separated controllers (default: {default_controllers})"
        )
        if self.name == "fidelity":
            parser.add_argument(
                "--internal-models",
                default=",".join(FIDELITY_LEVELS),
                help=f"comma-separated internal models, any of {', '.join(INTERNAL_MODELS)} "
                     f"(default: {', '.join(FIDELITY_LEVELS)})",
            )
        if self.name == "mu":
            parser.add_argument("--mus", default="1.0,0.8,0.6,0.5",
                                help="comma-separated assumed mu values of the internal model")
        if self.name == "circuits":
            parser.add_argument("--circuits", default=None,
                                help="comma-separated circuit names (default: the bundled "
                                     "ones, " + ", ".join(paths.bundled_circuits()) + "; also "
                                     "chicane_circuit)")
            parser.add_argument("--tracks", type=Path, default=None,
                                help="also every TUMFTM-format .csv centre line in this folder")
            parser.add_argument("--speed", type=float, default=suites.CIRCUIT_SPEED,
                                help="speed cap [m/s] (default %(default)s: the front end's "
                                     "friction-limited profile sets the pace)")
        elif self.name == "speed":
            parser.add_argument("--paths", default=";".join(suites.SPEED_PATHS),
                                help="references, separated by ';'")
            parser.add_argument("--speeds", default=",".join(str(v) for v in suites.SPEED_SPEEDS),
                                help="comma-separated speeds [m/s]")
            parser.add_argument("--quick", action="store_true", help="two speeds only")
        elif self.name != "single":
            parser.add_argument("--paths", default=",".join(suites.PATHS),
                                help="comma-separated references")
            parser.add_argument("--speeds", default=",".join(str(v) for v in suites.SPEEDS),
                                help="comma-separated speeds [m/s]")
            parser.add_argument(
                "--quick", action="store_true", help="a small grid (2 paths x 2 speeds)"
            )
        parser.add_argument("--plant", default="model", choices=["model", "mujoco"],
                            help="the simulated car: the enhanced model or MuJoCo "
                                 "(default %(default)s)")
        parser.add_argument("--preset", default="thesis_sedan",
                            help="vehicle preset or TOML file (default %(default)s)")
        mode = parser.add_mutually_exclusive_group()
        mode.add_argument(
            "--faithful", action="store_true",
            help="thesis protocol as written, without the front end (default: the default "
                 "mode, with it)"
        )
        mode.add_argument(
            "--both-modes", action="store_true", help="default and faithful side by side"
        )
        parser.add_argument(
            "--set", dest="set_options", action="append", default=None, metavar="KEY=VALUE",
            help="a controller option for every selected controller that takes it, typed by "
                 "that controller (repeatable; keys: forceinv controllers NAME)",
        )
        parser.add_argument(
            "--workers", type=int, default=None,
            help="processes (default: all cores, os.cpu_count())"
        )
        parser.add_argument(
            "--resume", action="store_true",
            help="continue an interrupted sweep in --out: finished runs are kept, runs that "
                 "raised are retried"
        )
        parser.add_argument(
            "--out", type=Path, default=Path(f"results/{self.name}"), help="output folder"
        )
        parser.add_argument("--report", action="store_true", help="also write DIR/report.html")

    def specs(self, args):
        modes = (
            ("default", "faithful")
            if args.both_modes
            else (("faithful",) if args.faithful else ("default",))
        )
        common = dict(
            controllers=_names(args.controllers, "controllers"), modes=modes, plant=args.plant,
            preset=args.preset
        )
        if self.name == "single":
            return suites.single(**common)
        if self.name == "circuits":
            controllers = common.pop("controllers") or suites.CIRCUIT_CONTROLLERS
            tracks = _names(args.circuits, "circuits") or ([] if args.tracks
                                                           else paths.bundled_circuits())
            for name in tracks:
                if not paths.is_circuit(name) and not Path(name).is_file():
                    raise OptionError(f"unknown circuit {name!r}; choose from "
                                      f"{', '.join(paths.circuit_names())} or use --tracks DIR")
            if args.tracks:
                tracks += suites.circuit_files(args.tracks)
            if not (0 < args.speed <= MAX_SPEED and math.isfinite(args.speed)):
                raise OptionError(f"--speed must be a positive number of m/s, at most "
                                  f"{MAX_SPEED:g}, got {args.speed}")
            return suites.circuits(controllers=controllers, tracks=tracks, speed=args.speed,
                                   **common)
        if self.name == "speed":
            controllers = common.pop("controllers") or suites.SPEED_CONTROLLERS
            references = [p.strip() for p in args.paths.split(";") if p.strip()]
            return suites.speed_tracking(
                controllers=controllers,
                paths=references,
                speeds=_floats(args.speeds, "speeds"),
                quick=args.quick,
                **common,
            )
        grid = dict(
            paths=_names(args.paths, "paths"), speeds=_floats(args.speeds, "speeds"),
            quick=args.quick
        )
        if self.name == "fidelity":
            return suites.fidelity(internal_models=_names(args.internal_models, "internal-models"),
                                   **common, **grid)
        return suites.mu_sensitivity(mus=_floats(args.mus, "mus"), **common, **grid)

    def run(self, args) -> int:
        if args.workers is not None and args.workers < 1:
            raise OptionError("--workers must be >= 1")
        specs = with_options(self.specs(args), getattr(args, "set_options", None))
        start = time.perf_counter()
        rows = run_sweep(specs, args.out, workers=args.workers, resume=args.resume,
                         label=f"{self.name} sweep")
        elapsed = time.perf_counter() - start
        print((args.out / "table.md").read_text())
        if self.name == "circuits":
            from forceinv.bench.circuits_table import write_circuits_table
            print(write_circuits_table(rows, args.out))
        diverged = sum(bool(r["diverged"]) for r in rows)
        failed = sum(not r["diverged"] and not r["completed"] for r in rows)
        errors = sum(is_error_row(r) for r in rows)
        print(
            f"{len(rows)} runs ({diverged} diverged, {failed} failed, of which {errors} raised "
            f"an error) in {elapsed:.1f} s -> {args.out}/metrics.csv, "
            f"summary.json, table.md" + (", circuits.md" if self.name == "circuits" else "")
        )
        if args.report:
            from forceinv.bench.report import write_report
            print(f"report: {write_report(args.out)}")
        return 0


SUITES = {
    "fidelity": Suite(
        "fidelity", "Table 12: internal model fidelity x controllers on the 4x4 grid"
    ),
    "mu": Suite("mu", "Table 14: assumed-mu sensitivity of the model-based controllers"),
    "single": Suite("single", "Table 11: every controller on the ellipse at 7 m/s"),
    "circuits": Suite(
        "circuits",
        "real circuits at the friction-limited speed: one lap per circuit and controller, "
        "with divergence, RMS CTE, lap time against the point-mass bound and RMS speed error",
    ),
    "speed": Suite(
        "speed",
        "Table 13: matched speed tracking at 1/4/7/10 m/s on R = 100 m references, "
        "with per-step compute time",
    ),
}
