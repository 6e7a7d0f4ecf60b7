"""The ``forceinv`` command line.

Every user mistake (unknown preset or name, impossible parameter, malformed
file, NaN) raises a :class:`~forceinv.errors.ForceinvError` and ends with one
``forceinv: error: ...`` line on stderr and exit status 2, as does an OS error
(a missing or unwritable file) and a malformed command line (an unknown
option, a missing argument, a value of the wrong type: one line naming the
command's ``--help``, no usage block); nothing already written is removed.
Results go to stdout (and files); progress of the long jobs (``run``,
``calibrate``, the ``bench`` commands) goes to stderr through
:class:`forceinv.progress.Progress`, silenced by ``-q/--quiet``.  Any
other exception is a bug in forceinv: it ends with one
``forceinv: internal error: ...`` line asking for a report and exit status 3,
or, with the environment variable ``FORCEINV_DEBUG=1``, keeps its traceback.
"""

from __future__ import annotations

import argparse
import math
import os
import re
import sys

from forceinv import params as parameters
from forceinv.errors import ForceinvError

DEBUG_ENV = "FORCEINV_DEBUG"
"""Set to 1 to let an internal error propagate with its traceback instead of one line."""


def _cmd_params_list(args) -> int:
    for name in parameters.preset_names():
        print(f"{name:<16} {parameters.preset_description(name)}")
    return 0


def _cmd_params_show(args) -> int:
    p = parameters.resolve(args.name)
    data = p.to_dict()
    print(f"# {p.name}")
    for table in ("vehicle", "tire"):
        print(f"[{table}]")
        for key, value in data[table].items():
            print(f"{key:<28} = {value!r}")
    print("# derived")
    print(f"{'static_load_front':<28} = {p.static_load_front:.2f} N")
    print(f"{'static_load_rear':<28} = {p.static_load_rear:.2f} N")
    print(f"{'understeer_gradient':<28} = {p.understeer_gradient:.6f} rad/(m/s^2)")
    print(f"{'min_turn_radius':<28} = {p.min_turn_radius:.3f} m")
    print(f"{'steer_max_deg':<28} = {math.degrees(p.steer_max):.3f} deg")
    return 0


def _cmd_simulate(args) -> int:
    from forceinv.sim.steer_step import run_steer_step
    from forceinv.vehicle.parameter_vector import ModelConfig

    p = parameters.resolve(args.preset)
    config = ModelConfig(tire=args.tire, longitudinal_load_transfer=not args.no_load_transfer,
                         lateral_load_transfer=not args.no_load_transfer, roll=not args.no_roll,
                         aero=not args.no_aero, steering_lag=not args.no_lag)
    result = run_steer_step(p, speed=args.speed, steer=math.radians(args.steer_deg),
                            duration=args.duration, config=config)
    layers = [
        name
        for name, on in (
            ("load transfer", config.lateral_load_transfer),
            ("roll", config.roll),
            ("aero", config.aero),
            ("steering lag", config.steering_lag),
        )
        if on
    ]
    print(f"steer step on the enhanced model: preset {p.name}, {config.tire} tires, "
          f"layers: {', '.join(layers) or 'none'}")
    print(f"speed {args.speed:.2f} m/s, steer {args.steer_deg:.2f} deg (step at 0.5 s), "
          f"RK4 at 4 ms, {args.duration:.1f} s")
    print(f"{'':<24}{'simulated':>12}{'linear theory':>16}{'ratio':>8}")
    for label, sim, lin, note in result.summary_rows():
        ratio = f"{sim / lin:>8.3f}" if lin != 0.0 else f"{'-':>8}"
        print(f"{label:<24}{sim:>12.4f}{lin:>16.4f}{ratio}  {note}")
    print(f"understeer gradient K = {p.understeer_gradient * 1e3:.3f} mrad/(m/s^2); "
          f"steady roll {math.degrees(result.roll):.2f} deg; "
          f"yaw-rate rise time (90 %) {result.rise_time:.3f} s")
    if args.out:
        from pathlib import Path

        import numpy as np

        from forceinv.vehicle import enhanced

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        header = "time," + ",".join(enhanced.STATE) + ",drive_force,steer_command"
        commands = np.vstack([result.commands, result.commands[-1:]])
        from forceinv.files import atomic_write

        with atomic_write(out / "steer_step.csv", "w", newline="") as handle:
            np.savetxt(handle, np.column_stack([result.time, result.states, commands]),
                       delimiter=",", header=header, comments="")
        print(f"wrote {out / 'steer_step.csv'}")
    return 0


def _cmd_controllers(args) -> int:
    from forceinv import control

    if args.name is not None:
        from forceinv.cli_options import describe_options

        for line in describe_options(args.name):
            print(line)
        return 0
    for name in control.names():
        cls = control.controller_class(name)
        doc = (cls.__doc__ or "").strip().splitlines()[0]
        kind = "model-based" if cls.uses_internal_model else "geometric"
        print(f"{name:<30} {kind:<12} {doc}")
    return 0


def _bench_commands():
    """Benchmark subcommands: name -> (module with add_arguments(parser), its run(args))."""
    from forceinv.bench import model_speed
    from forceinv.bench.commands import SUITES

    commands = {"models": (model_speed, model_speed.run)}
    from forceinv.bench import env_speed

    commands["env"] = (env_speed, env_speed.run)
    from forceinv.bench import odometry

    commands["odometry"] = (odometry, odometry.run)
    commands.update({name: (suite, suite.run) for name, suite in SUITES.items()})
    try:
        from forceinv.bench import solvers
    except ImportError:
        pass
    else:
        commands["solvers"] = (solvers, solvers.run)
    return commands


def version() -> str:
    """The installed forceinv version (``forceinv.__version__`` when it is not installed)."""
    from importlib import metadata

    try:
        return metadata.version("forceinv")
    except metadata.PackageNotFoundError:
        from forceinv import __version__

        return __version__


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows every option's default, unless its help already says it or the
    default is nothing (None, off)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if ("default" in text.lower() or action.default is None or action.default is False
                or action.default == []):
            return text
        return super()._get_help_string(action)


class RawDescriptionHelpFormatter(argparse.RawDescriptionHelpFormatter, HelpFormatter):
    """:class:`HelpFormatter` keeping the description's line breaks (a module docstring)."""


class ArgumentParser(argparse.ArgumentParser):
    """An argument parser whose errors are one ``forceinv: error: ...`` line (exit status 2),
    with a pointer to the command's ``--help`` instead of the usage block."""

    def error(self, message: str):
        self.exit(2, f"forceinv: error: {message} (see {self.prog} --help)\n")

    def parse_args(self, args=None, namespace=None):
        parsed, extra = self.parse_known_args(args, namespace)
        if extra:  # blame the subcommand that was being parsed, whose --help lists its options
            owner = getattr(parsed, "command_parser", None) or self
            owner.error(f"unrecognized arguments: {' '.join(extra)}")
        return parsed


def _first_line(doc: str | None, fallback: str) -> str:
    """A docstring's first line as command help: reST markup and a leading
    ``forceinv ...:`` name removed."""
    from forceinv.cli_options import plain_text

    line = plain_text((doc or fallback).strip().splitlines()[0]).strip()
    return re.sub(r"^forceinv [\w |-]+:\s*", "", line).rstrip(".") or fallback


def _command(sub, name: str, help_text: str, description: str | None = None,
             raw: bool = False) -> argparse.ArgumentParser:
    """A subcommand parser with the house formatter; it records itself for error messages."""
    parser = sub.add_parser(name, help=help_text, description=description or help_text,
                            formatter_class=RawDescriptionHelpFormatter if raw else HelpFormatter)
    parser.set_defaults(command_parser=parser)
    return parser


LONG_JOBS = ("run", "calibrate", "bench")
"""Subcommands whose progress goes to stderr (``-q/--quiet`` silences it)."""


def _add_quiet(parser: argparse.ArgumentParser) -> None:
    """``-q/--quiet`` on a long-job subcommand, unless it declares its own."""
    if "--quiet" in parser._option_string_actions:
        return
    flags = ["--quiet"] if "-q" in parser._option_string_actions else ["-q", "--quiet"]
    parser.add_argument(*flags, action="store_true",
                        help="no progress on stderr (results and errors still print)")


def build_parser() -> argparse.ArgumentParser:
    parser = ArgumentParser(prog="forceinv", formatter_class=HelpFormatter, description=(
        "Force-consistent inverse control of racing vehicles. ISO 8855 axes "
        "(x forward, y left); SI units; angles in degrees at the command line where marked. "
        "Results go to stdout and files, progress and errors to stderr."))
    parser.add_argument("--version", action="version", version=f"forceinv {version()}",
                        help="print the version and exit")
    parser.add_argument("-q", "--quiet", dest="quiet_all", action="store_true",
                        help="no progress on stderr for any subcommand")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    sim = _command(sub, "simulate", "steer step on the enhanced model vs. linear theory")
    sim.add_argument("--preset", default="thesis_sedan", help="preset name or TOML file")
    sim.add_argument("--speed", type=float, default=15.0, help="speed [m/s]")
    sim.add_argument("--steer-deg", type=float, default=1.5, help="steer step [deg]")
    sim.add_argument("--duration", type=float, default=6.0, help="simulated time [s]")
    sim.add_argument("--tire", default="pacejka", choices=["linear", "fiala", "pacejka", "dugoff"],
                     help="tire law")
    sim.add_argument("--no-load-transfer", action="store_true", help="switch load transfer off")
    sim.add_argument("--no-roll", action="store_true", help="switch roll dynamics off")
    sim.add_argument("--no-aero", action="store_true", help="switch aero drag off")
    sim.add_argument("--no-lag", action="store_true", help="switch steering lag off")
    sim.add_argument("--out", default=None, help="write DIR/steer_step.csv (default: no file)")
    sim.set_defaults(func=_cmd_simulate)

    prm = _command(sub, "params", "list or show parameter presets")
    prm_sub = prm.add_subparsers(dest="params_command", required=True, metavar="ACTION")
    _command(prm_sub, "list", "list shipped presets").set_defaults(func=_cmd_params_list)
    show = _command(prm_sub, "show", "show a preset or parameter file")
    show.add_argument("name", help="preset name or TOML file")
    show.set_defaults(func=_cmd_params_show)

    from forceinv.bench import run_command

    run = _command(sub, "run", "one closed-loop run: trajectory, metrics.json and a plot")
    run_command.add_arguments(run)
    _add_quiet(run)
    run.set_defaults(func=run_command.run)

    from forceinv.calibration import command as calibration_command

    cal = _command(sub, "calibrate", "fit the enhanced model's effective parameters to a plant")
    calibration_command.add_arguments(cal)
    _add_quiet(cal)
    cal.set_defaults(func=calibration_command.run)

    from forceinv.hardware import command as hardware_command

    hardware_command.add_group(sub, _command)

    from forceinv.bench import report

    rep = _command(sub, "report", "render DIR/report.html from a results folder")
    report.add_arguments(rep)
    rep.set_defaults(func=report.run)

    from forceinv.bench import mcap_export

    mca = _command(sub, "export-mcap", "write a run's trajectory.parquet as MCAP (Foxglove)")
    mcap_export.add_arguments(mca)
    mca.set_defaults(func=mcap_export.run)

    from forceinv.adapters import mjcf as mjcf_command
    from forceinv.cli_options import plain_text

    mjc = _command(sub, "mjcf", "print a preset's MuJoCo model (MJCF) for the viewer",
                   description=plain_text(mjcf_command.__doc__ or ""), raw=True)
    mjcf_command.add_arguments(mjc)
    mjc.set_defaults(func=mjcf_command.run)

    from forceinv import analyze_command
    from forceinv.cli_options import plain_text

    ana = _command(sub, "analyze", "linearisation, controllability and slip relations at an "
                   "operating point", description=plain_text(analyze_command.__doc__ or ""),
                   raw=True)
    analyze_command.add_arguments(ana)
    ana.set_defaults(func=analyze_command.run)

    from forceinv.bench import tracks_command

    trk = _command(sub, "tracks", "list the shipped circuits and path generators (--path NAME)")
    tracks_command.add_arguments(trk)
    trk.set_defaults(func=tracks_command.run)

    ctl = _command(sub, "controllers", "list the registered controllers, or one controller's "
                   "--set options")
    ctl.add_argument("name", nargs="?", default=None,
                     help="a controller: list its --set options with types and defaults "
                          "(default: list every controller)")
    ctl.set_defaults(func=_cmd_controllers)

    bench = _command(sub, "bench", "benchmarks: model speed, solvers and the sweep suites")
    bench_sub = bench.add_subparsers(dest="bench_command", required=True, metavar="BENCHMARK")
    for name, (module, run_subcommand) in _bench_commands().items():
        from forceinv.cli_options import plain_text

        description = plain_text((module.__doc__ or name).strip())
        p = _command(bench_sub, name, _first_line(module.__doc__, name),
                     description=description, raw=True)
        module.add_arguments(p)
        _add_quiet(p)
        p.set_defaults(func=run_subcommand)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line on ``argv`` (default ``sys.argv[1:]``); the exit status.

    Parameters
    ----------
    argv : list of str or None, default None
        The arguments after the program name.

    Returns
    -------
    int
        0 on success (also for ``--help`` and ``--version``), 2 for a user
        error (one ``forceinv: error: ...`` line on stderr, argument errors
        included), 3 for an internal error (a bug: one
        ``forceinv: internal error: ...`` line; with ``FORCEINV_DEBUG=1`` in
        the environment the exception propagates with its traceback instead),
        130 when interrupted.
    """
    from forceinv import progress

    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or an argument error already printed
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    was_quiet = progress.is_quiet()
    if args.quiet_all or getattr(args, "quiet", False):
        progress.set_quiet(True)
    try:
        return int(args.func(args) or 0)
    except BrokenPipeError:  # output piped into head and closed: not an error
        return 0
    except (ForceinvError, OSError) as exc:
        print(f"forceinv: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("forceinv: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        if os.environ.get(DEBUG_ENV, "") not in ("", "0"):
            raise
        what = f"{type(exc).__name__}: {_one_line(exc)}" if str(exc) else type(exc).__name__
        print(f"forceinv: internal error: {what} (a bug in forceinv: please report it with the "
              f"command line; {DEBUG_ENV}=1 shows the traceback)", file=sys.stderr)
        return 3
    finally:
        progress.set_quiet(was_quiet)


def _one_line(error: BaseException) -> str:
    """The error's message on one line (a multi-line message is joined with '; ')."""
    text = str(error) or type(error).__name__
    return "; ".join(line.strip() for line in text.splitlines() if line.strip())


if __name__ == "__main__":
    sys.exit(main())
