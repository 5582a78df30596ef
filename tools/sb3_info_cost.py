"""What the SB3 adapter's per-env infos cost: env-steps/s with and without building them.

    python tools/sb3_info_cost.py [--env CFRParking-v1] [--sizes 64 1024]

"no infos" steps the batch and restarts ended episodes, building nothing (what the adapter did
before it reported infos); "arrays" is the vector env's same-step ``step_same_step``, which also
builds the ``(N, ...)`` info arrays; "dicts" is the adapter's ``step_wait``, which turns them into
N info dicts (every key, ``TimeLimit.truncated``, at episode ends ``terminal_observation`` and
the reset info).
Medians over repeats after a warm-up (the machine is shared).
"""

from __future__ import annotations

import argparse

import numpy as np

from cfr_gym.envs.sb3 import make_sb3_vec_env
from cfr_gym.speed import _median_rate


def rates(env_id: str, num_envs: int, steps: int, repeats: int) -> tuple[float, float, float]:
    """env-steps/s with no infos, with info arrays, with per-env info dicts, for ``num_envs`` robots."""
    venv = make_sb3_vec_env(env_id, n_envs=num_envs, seed=0, monitor=False, max_episode_steps=40)
    venv.reset()
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, num_envs, 2)).astype(np.float32)
    inner = venv.vector_env

    def nothing() -> int:
        for a in actions:
            terminated, truncated = inner.advance(a)
            ended = np.flatnonzero(terminated | truncated)
            if ended.size:
                inner.restart(ended)
            inner.current_observations()
        return steps * num_envs

    def bare() -> int:
        for a in actions:
            inner.step_same_step(a)
        return steps * num_envs

    def with_infos() -> int:
        for a in actions:
            venv.step(a)
        return steps * num_envs

    nothing(), bare(), with_infos()  # warm-up (compilation)
    none = _median_rate(nothing, repeats, "no infos", "env-steps/s").rate
    arrays = _median_rate(bare, repeats, "arrays", "env-steps/s").rate
    dicts = _median_rate(with_infos, repeats, "dicts", "env-steps/s").rate
    return none, arrays, dicts


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="CFRParking-v1")
    parser.add_argument("--sizes", type=int, nargs="+", default=[64, 1024])
    parser.add_argument("--steps", type=int, default=100)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{args.env}: env-steps/s of the SB3 adapter (median of {args.repeats})")
    print(f"{'N':>6} {'no infos':>10} {'arrays':>10} {'dicts':>10} {'cost of the infos':>18}")
    for n in args.sizes:
        none, arrays, dicts = rates(args.env, n, args.steps, args.repeats)
        print(f"{n:>6} {none:>10,.0f} {arrays:>10,.0f} {dicts:>10,.0f} {100 * (1 - dicts / none):>17.1f}%")


if __name__ == "__main__":
    main()
