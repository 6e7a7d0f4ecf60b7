"""`forceinv tracks`: the paths a run accepts by name, with their length and tightest corner."""

from __future__ import annotations

import argparse

import numpy as np

from forceinv.paths import generators
from forceinv.paths.circuits import SYNTHETIC, bundled_circuits, data_folder, load_circuit


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--folder", action="store_true",
                        help="print only the folder of the shipped track files and exit")


def catalog() -> list[dict]:
    """One entry per named path: name, kind, source, closed, length [m], tightest radius [m]."""
    entries = []
    named = [(name, "circuit", "TUMFTM racetrack database (LGPL-3.0)", load_circuit(name))
             for name in bundled_circuits()]
    named += [(name, "circuit", "synthetic", load_circuit(name)) for name in SYNTHETIC]
    named += [(name, "generator", "thesis sec. 8.1 reference", generators.make(name))
              for name in generators.names()]
    for name, kind, source, path in named:
        peak = float(np.max(np.abs(path.curvature)))
        entries.append({"name": name, "kind": kind, "source": source, "closed": path.closed,
                        "length": path.length, "min_radius": 1.0 / peak if peak > 0 else np.inf})
    return entries


def run(args) -> int:
    if args.folder:
        print(data_folder())
        return 0
    print(f"{'name':<16} {'kind':<10} {'length [m]':>11} {'tightest radius [m]':>20} "
          f"{'closed':>7}  source")
    for e in catalog():
        print(f"{e['name']:<16} {e['kind']:<10} {e['length']:>11.1f} {e['min_radius']:>20.1f} "
              f"{'yes' if e['closed'] else 'no':>7}  {e['source']}")
    print("Names are case-insensitive (--path monza). Any TUMFTM (x_m,y_m,w_tr_right_m,"
          "w_tr_left_m) or F1TENTH track CSV works as --path FILE too;")
    print(f"the shipped files and their licence are in {data_folder()}")
    return 0
