"""A forceinv controller against a random policy, on the same environment and seed.

    python examples/controller_vs_random.py                       # PathTracking-v0, stanley
    python examples/controller_vs_random.py --env RaceCar-v0 --controller pure_pursuit

Both policies drive one episode from the same seeded reset; the script prints
each one's return, progress along the path, RMS and largest cross-track
error, the steps it lasted and why it stopped.  Needs the ``envs`` extra
(``pip install 'forceinv[envs]'``).
"""

from __future__ import annotations

import argparse
import math

import gymnasium
import numpy as np

import forceinv.envs  # noqa: F401  (registers the environments)
from forceinv.envs import ControllerPolicy


def episode(env, policy, seed: int) -> dict:
    """Run one episode of ``policy(obs, info) -> action`` from ``env.reset(seed=seed)``."""
    obs, info = env.reset(seed=seed)
    total, errors, steps = 0.0, [], 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += reward
        errors.append(info["cross_track_error"])
        steps += 1
        if terminated or truncated:
            break
    errors = np.asarray(errors)
    return {"return": total, "progress": info["progress"],
            "rms_cte": float(np.sqrt(np.mean(errors**2))), "max_cte": float(np.abs(errors).max()),
            "steps": steps, "stop": info.get("stop_reason", "time limit" if truncated else "")}


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="PathTracking-v0", help="PathTracking-v0 or RaceCar-v0")
    parser.add_argument("--controller", default="stanley", help="a forceinv controller name")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=10.0, help="episode time limit [s]")
    args = parser.parse_args(argv)
    env_id = f"forceinv/{args.env.removeprefix('forceinv/')}"
    steps = max(1, math.ceil(args.seconds / 0.004))
    env = gymnasium.make(env_id, max_episode_steps=steps)

    controller = ControllerPolicy(args.controller, env)
    env.action_space.seed(args.seed)

    def random_policy(obs, info):
        return env.action_space.sample()

    rows = {args.controller: episode(env, controller, args.seed),
            "random": episode(env, random_policy, args.seed)}
    print(f"{env_id}, seed {args.seed}, at most {args.seconds:g} s")
    print(f"{'policy':<28}{'return':>10}{'progress [m]':>14}{'RMS CTE [m]':>13}"
          f"{'max CTE [m]':>13}{'steps':>7}  stop")
    for name, row in rows.items():
        print(f"{name:<28}{row['return']:>10.2f}{row['progress']:>14.2f}{row['rms_cte']:>13.3f}"
              f"{row['max_cte']:>13.3f}{row['steps']:>7}  {row['stop']}")
    env.close()


if __name__ == "__main__":
    main()
