"""`forceinv mjcf`: the MuJoCo model of a preset as a standalone MJCF file.

Prints the model :class:`~forceinv.plants.mujoco.MujocoPlant` loads (the
generated car of :func:`forceinv.plants.mujoco.build_mjcf`: chassis on a free
joint, four wheels with suspension, steer and spin joints, steer servos, drive
motors, CG sensors, tire-ground contact pairs) to stdout or ``--out FILE``, so
``python -m mujoco.viewer --mjcf car.xml`` shows the car.  The file uses no
external asset (its one texture is MuJoCo's built-in checker).

What the file alone does not do: the plant's run-time parts (the Ackermann
servo targets, drive torques from a drive force, the calibrated tire law,
switching tire friction on the low-friction patches, which the file draws as
visual boxes) live in the plant's Python code.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forceinv import params as parameters
from forceinv.errors import OptionError
from forceinv.files import atomic_write_text
from forceinv.plants.mujoco import mjcf


def parse_patch(text: str) -> mjcf.FrictionPatch:
    """``NAME,X,Y,SIZE_X,SIZE_Y,MU`` (metres, full side lengths) -> a friction patch.

    Parameters
    ----------
    text : str
        The six comma-separated fields.

    Returns
    -------
    FrictionPatch
        The patch.

    Raises
    ------
    OptionError
        Not six fields, a field that is not a number, or an invalid patch.
    """
    fields = [field.strip() for field in text.split(",")]
    if len(fields) != 6:
        raise OptionError(f"invalid patch {text!r}: expected NAME,X,Y,SIZE_X,SIZE_Y,MU")
    try:
        numbers = [float(field) for field in fields[1:]]
    except ValueError:
        raise OptionError(f"invalid patch {text!r}: X, Y, SIZE_X, SIZE_Y and MU must be "
                          "numbers") from None
    return mjcf.FrictionPatch(fields[0], *numbers)


def export_mjcf(preset, *, mu: float = 1.0, patches=None,
                timestep: float = mjcf.TIMESTEP) -> str:
    """The standalone MJCF text of a preset's MuJoCo car.

    Parameters
    ----------
    preset : str, path or VehicleParams
        A preset name, a parameter TOML file or parameters.
    mu : float, default 1.0
        The ground's sliding friction (the plant's default, thesis sec. 8.7).
    patches : sequence or None, default None
        Low-friction patches (:class:`~forceinv.plants.mujoco.FrictionPatch`
        or ``(name, x, y, size_x, size_y, mu)`` tuples), drawn as visual boxes.
    timestep : float, default 0.004
        [s] The MuJoCo timestep.

    Returns
    -------
    str
        The MJCF document, loadable with ``mujoco.MjModel.from_xml_string``.

    Raises
    ------
    ParameterError
        An unknown preset or a bad parameter file.
    OptionError
        A bad ``mu``, ``timestep`` or patch, or a preset the MuJoCo car
        cannot be built for.
    """
    return mjcf.build_mjcf(parameters.resolve(preset), mu=mu, patches=patches,
                           timestep=timestep)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``forceinv mjcf``."""
    parser.add_argument("--preset", default="thesis_sedan", help="preset name or TOML file")
    parser.add_argument("--patches", nargs="+", default=(), metavar="NAME,X,Y,SX,SY,MU",
                        help="low-friction patches drawn on the ground: centre x, y [m], full "
                             "sizes [m] and friction, e.g. ice,20,0,6,4,0.3")
    parser.add_argument("--mu", type=float, default=1.0, help="ground friction (default 1)")
    parser.add_argument("--out", type=Path, default=None,
                        help="write the model to FILE instead of stdout")


def run(args) -> int:
    """Write the MJCF of ``args.preset`` to ``args.out`` or stdout."""
    patches = [parse_patch(text) for text in args.patches]
    xml = export_mjcf(args.preset, mu=args.mu, patches=patches)
    if args.out is None:
        sys.stdout.write(xml)
    else:
        out = Path(args.out)
        if out.is_dir():
            raise OptionError(f"--out {out} is a folder; give a file name (car.xml)")
        out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(out, xml)
        print(f"wrote {out}", file=sys.stderr)
    return 0


__all__ = ["add_arguments", "export_mjcf", "parse_patch", "run"]
