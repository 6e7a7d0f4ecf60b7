"""`forceinv calibrate`: fit the enhanced model to a plant and write a parameter file.

Runs the identification manoeuvres (steady circles, steer steps, a sine
steer, ramp steers to the friction limit, coast-downs) on the plant, fits
the enhanced model's cornering stiffnesses, mu, steering lag, drag
coefficient and rolling resistance, prints a before/after table with the
training and held-out prediction errors, and writes the parameters as a
preset-layout TOML file (load it with ``forceinv params show FILE`` or use it
as an internal model).  Also runs as ``python -m forceinv.calibration.command``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forceinv import params as parameters
from forceinv.calibration import pipeline
from forceinv.errors import ForceinvError, OptionError
from forceinv.progress import is_quiet


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--plant", default="mujoco", choices=list(pipeline.PLANTS),
                        help="plant to calibrate against (default mujoco)")
    parser.add_argument("--preset", default=None,
                        help="vehicle preset or TOML file (default thesis_sedan; f1tenth with "
                             "--log)")
    parser.add_argument("--log", default=None, metavar="LOG",
                        help="fit from a recorded hardware session (MCAP with /commands and "
                             "/mocap) instead of a plant; the preset's [hardware.pwm] maps "
                             "convert its pulse widths")
    parser.add_argument("--out", type=Path, required=True, help="parameter file to write (.toml)")
    parser.add_argument("--tire", default=None, choices=list(pipeline.TIRES),
                        help="MuJoCo tire mode (default contact on the mujoco plant; mujoco "
                             "plant only)")
    parser.add_argument(
        "--plant-mu",
        type=float,
        default=None,
        help=f"MuJoCo ground friction (default {pipeline.DEFAULT_PLANT_MU:g}; mujoco plant only)",
    )
    parser.add_argument("--reduced", action="store_true",
                        help="smaller, shorter manoeuvre set (quick check, less accurate)")
    parser.add_argument("--joint", action="store_true",
                        help="fit all parameters at once instead of the staged fit")
    parser.add_argument("-q", "--quiet", action="store_true",
                        help="no progress on stderr (results and errors still print)")


def _check_out(out: Path) -> Path:
    if out.suffix.lower() != ".toml":
        raise OptionError(f"--out {out}: the parameter file must end in .toml")
    if out.exists() and out.is_dir():
        raise OptionError(f"--out {out} is a folder; give a file name ending in .toml")
    return out


def run(args) -> int:
    if getattr(args, "log", None) is not None:
        from forceinv.hardware import log_calibration

        args.preset = "f1tenth" if args.preset is None else args.preset
        return log_calibration.run(args)
    args.preset = "thesis_sedan" if getattr(args, "preset", None) is None else args.preset
    out = _check_out(Path(args.out))
    pipeline.check_settings(args.plant, args.tire, args.plant_mu)
    preset = parameters.resolve(args.preset)  # ParameterError for an unknown preset or bad file
    preset_name = args.preset if args.preset in parameters.preset_names() else preset.name

    def progress(message: str) -> None:
        if not (args.quiet or is_quiet()):
            print(f"forceinv calibrate: {message}", file=sys.stderr)

    result = pipeline.calibrate(preset, args.plant, args.tire, args.plant_mu, reduced=args.reduced,
                                staged=not args.joint,
                                progress=None if args.quiet else progress)
    return write_result(result, out, pipeline.description(result, preset_name, str(out)),
                        f"calibration of preset {preset_name} against {result.plant}")


def write_result(result, out: Path, description: str, headline: str) -> int:
    """Save a calibration result as a parameter file (checked by loading it back) and print
    its table, notes and held-out error; the exit status 0."""
    parameters.save(result.params, out, description=description)
    parameters.load(out)  # the file must round-trip
    print(headline)
    print(result.table())
    for note in result.notes:
        print(f"note: {note}")
    if not result.success:
        print(f"warning: the optimiser did not converge ({result.message})")
    if result.heldout_after is not None:
        print(f"held-out normalised RMSE: {result.heldout_before.normalized:.4f} (preset) -> "
              f"{result.heldout_after.normalized:.4f} (calibrated)")
    print(f"wrote {out}")
    return 0


def main(argv: list[str] | None = None) -> int:
    from forceinv.cli import ArgumentParser, RawDescriptionHelpFormatter

    parser = ArgumentParser(prog="forceinv calibrate", description=__doc__,
                            formatter_class=RawDescriptionHelpFormatter)
    add_arguments(parser)
    args = parser.parse_args(argv)
    try:
        return run(args)
    except BrokenPipeError:
        return 0
    except (ForceinvError, OSError) as exc:
        print(f"forceinv calibrate: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("forceinv calibrate: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
