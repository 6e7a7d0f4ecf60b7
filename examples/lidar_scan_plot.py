"""A bird's-eye plot of one LiDAR revolution of forceinv/RaceCar-v0 over its arena.

    python examples/lidar_scan_plot.py --out docs/img/lidar_scan.png

An 8 m x 6 m hall with two pillars (wall polygons), the F1TENTH car
placed by ``reset(options={"pose": ...})``; the plot shows the walls, every
second beam of the revolution in ``info["lidar"]`` (ISO angles from the
sensor's forward axis, drawn from its ``origin``), the returns and the car.
Needs the ``envs`` extra (``pip install 'forceinv[envs]'``).
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import gymnasium
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import forceinv.envs  # noqa: E402,F401  (registers the environments)

HALL = [(-4.0, -3.0), (4.0, -3.0), (4.0, 3.0), (-4.0, 3.0)]
PILLARS = [[(0.5, -0.6), (1.5, -0.6), (1.5, 0.4), (0.5, 0.4)],
           [(-1.0, 1.2), (-0.2, 1.9), (-1.3, 2.2)]]
POSE = (-2.2, -0.9, 0.35)


def plot(out: Path) -> None:
    env = gymnasium.make("forceinv/RaceCar-v0", arena=[HALL, *PILLARS])
    _, info = env.reset(seed=0, options={"pose": POSE, "speed": 0.0})
    scan = info["lidar"]
    arena = env.unwrapped.arena
    x0, y0, yaw0 = scan["origin"]
    angles, ranges = scan["angles"], scan["ranges"]
    valid = np.isfinite(ranges)
    hit_x = x0 + ranges * np.cos(angles + yaw0)
    hit_y = y0 + ranges * np.sin(angles + yaw0)

    figure, axes = plt.subplots(figsize=(6.4, 4.8), dpi=90)
    for wall in arena.walls:
        c, s = math.cos(wall.yaw), math.sin(wall.yaw)
        half = 0.5 * wall.length
        axes.plot([wall.x - half * c, wall.x + half * c], [wall.y - half * s, wall.y + half * s],
                  color="0.25", lw=4, solid_capstyle="butt")
    for k in np.flatnonzero(valid)[::3]:
        axes.plot([x0, hit_x[k]], [y0, hit_y[k]], color="tab:orange", lw=0.4, alpha=0.5)
    axes.plot(hit_x[valid], hit_y[valid], ".", color="tab:red", ms=2.5, label="returns")
    p = env.unwrapped.params
    corners = np.array([[0.5, 0.5], [0.5, -0.5], [-0.5, -0.5], [-0.5, 0.5], [0.5, 0.5]])
    corners *= (p.body_length, p.body_width)
    x, y, yaw = info["pose_true"]
    c, s = math.cos(yaw), math.sin(yaw)
    axes.fill(x + c * corners[:, 0] - s * corners[:, 1], y + s * corners[:, 0] + c * corners[:, 1],
              color="tab:blue", label="car", zorder=5)
    axes.annotate("", xy=(x + 0.6 * c, y + 0.6 * s), xytext=(x, y),
                  arrowprops={"arrowstyle": "->", "color": "tab:blue"}, zorder=5)
    axes.set_aspect("equal")
    axes.set_xlabel("x [m]")
    axes.set_ylabel("y [m]")
    axes.set_title(f"one LiDAR revolution at t = {scan['time']:.2f} s "
                   f"({valid.sum()} of {len(ranges)} beams returned)", fontsize=10)
    axes.legend(loc="upper right", fontsize=8)
    figure.text(0.01, 0.01, "python examples/lidar_scan_plot.py", fontsize=7, color="0.4")
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out)
    plt.close(figure)
    env.close()


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("lidar_scan.png"), help="PNG to write")
    plot(parser.parse_args(argv).out)


if __name__ == "__main__":
    main()
