"""`forceinv bench env`: how many steps per second the gymnasium environments take.

For each environment (``gymnasium.make`` with its registered wrappers, no
rendering; RaceCar-v0 with its default sensors, the LiDAR among them) the
benchmark times ``repeats`` runs of ``steps`` steps each with seeded random
actions from the action space and reports the median steps per second:
``random`` draws all four channels, ``drive`` steer and throttle with the
brakes released (a braked MuJoCo step does more work: see
:mod:`forceinv.plants.mujoco.plant`).
Only ``env.step`` is timed: an episode that ends is reset outside the
clock (the resets are counted).  The process is pinned to one CPU while it
measures (where the OS allows it), so the numbers are one core's.
Needs the ``envs`` extra (gymnasium).
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

import numpy as np

from forceinv.errors import OptionError
from forceinv.files import atomic_write_text

ENVS = ("PathTracking-v0", "RaceCar-v0")
DEFAULT_STEPS = {"PathTracking-v0": 20_000, "RaceCar-v0": 4_000}
ACTIONS = ("random", "drive")
DRIVE_ONLY = np.array([1.0, 1.0, 0.0, 0.0], np.float32)


def _env_id(name: str) -> str:
    return name if name.startswith("forceinv/") else f"forceinv/{name}"


def time_steps(env, steps: int, seed: int, actions: str = "random") -> tuple[float, int]:
    """Seconds spent in ``env.step`` over ``steps`` seeded random actions, and the resets.

    ``actions``: ``"random"`` draws all four channels, ``"drive"`` only steer
    and throttle (brake and handbrake at 0).
    """
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(steps)] if actions == "random" else [
        env.action_space.sample() * DRIVE_ONLY for _ in range(steps)]
    env.reset(seed=seed)
    elapsed, resets, done = 0.0, 0, 0
    step = env.step
    while done < steps:
        start = time.perf_counter()
        while done < steps:
            _, _, terminated, truncated, _ = step(actions[done])
            done += 1
            if terminated or truncated:
                break
        elapsed += time.perf_counter() - start
        if done < steps:
            env.reset()
            resets += 1
    return elapsed, resets


def measure(name: str, steps: int, repeats: int, seed: int = 0, progress=None,
            actions: str = "random") -> dict:
    """The median steps per second of ``repeats`` timed runs of environment ``name``."""
    import gymnasium

    import forceinv.envs  # noqa: F401  (registers the environments)

    env = gymnasium.make(_env_id(name))
    time_steps(env, min(steps, 200), seed, actions)  # compile and warm up
    rates, resets = [], []
    for k in range(repeats):
        elapsed, count = time_steps(env, steps, seed + k, actions)
        rates.append(steps / elapsed)
        resets.append(count)
        if progress is not None:
            progress.update(1, note=f"{name} {actions}")
    env.close()
    median = float(np.median(rates))
    return {"env": _env_id(name), "actions": actions, "steps_per_s": median,
            "us_per_step": 1e6 / median,
            "min_steps_per_s": float(min(rates)), "max_steps_per_s": float(max(rates)),
            "steps": steps, "repeats": repeats, "resets": int(sum(resets))}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--envs", default=",".join(ENVS),
                        help=f"comma-separated environments (default: {','.join(ENVS)})")
    parser.add_argument("--steps", type=int, default=None,
                        help="steps per timed run (default: 20000 PathTracking, 4000 RaceCar)")
    parser.add_argument("--repeats", type=int, default=5,
                        help="timed runs per environment; the median is reported")
    parser.add_argument("--actions", default="both", choices=(*ACTIONS, "both"),
                        help="random: all four channels drawn; drive: steer and throttle only, "
                             "brakes released; both: a row for each")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random actions")
    parser.add_argument("--out", type=Path, default=None, help="write DIR/env_speed.json")


def _pin_one_cpu():
    """Pin this process to one CPU; the previous affinity (None where not supported)."""
    if not hasattr(os, "sched_setaffinity"):
        return None
    previous = os.sched_getaffinity(0)
    os.sched_setaffinity(0, {min(previous)})
    return previous


def run(args) -> int:
    try:
        import gymnasium  # noqa: F401
    except ImportError:
        raise OptionError("forceinv bench env needs gymnasium: pip install 'forceinv[envs]'") \
            from None
    from forceinv.progress import Progress

    names = [n.strip().removeprefix("forceinv/") for n in args.envs.split(",") if n.strip()]
    unknown = [n for n in names if n not in ENVS]
    if unknown or not names:
        raise OptionError(f"unknown environment(s) {', '.join(unknown) or '(none)'}; "
                          f"choose from {', '.join(ENVS)}")
    if (args.steps is not None and args.steps <= 0) or args.repeats <= 0:
        raise OptionError("--steps and --repeats must be positive")
    previous = _pin_one_cpu()
    try:
        modes = ACTIONS if args.actions == "both" else (args.actions,)
        with Progress(len(names) * len(modes) * args.repeats, "bench env",
                      unit="run") as progress:
            rows = [measure(n, args.steps or DEFAULT_STEPS[n], args.repeats, args.seed, progress,
                            mode) for n in names for mode in modes]
    finally:
        if previous is not None:
            os.sched_setaffinity(0, previous)
    print(f"gymnasium environment speed (one core, no rendering; median of {args.repeats} runs, "
          "seeded random actions)")
    print(f"{'environment':<28}{'actions':>8}{'steps/s':>12}{'us/step':>10}"
          f"{'min..max steps/s':>22}{'resets':>8}")
    for row in rows:
        spread = f"{row['min_steps_per_s']:.0f}..{row['max_steps_per_s']:.0f}"
        print(f"{row['env']:<28}{row['actions']:>8}{row['steps_per_s']:>12.0f}"
              f"{row['us_per_step']:>10.1f}{spread:>22}{row['resets']:>8}")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
        atomic_write_text(args.out / "env_speed.json", json.dumps({"rows": rows}, indent=2))
    return 0
