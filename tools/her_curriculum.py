"""SAC + HER with the success and start curriculum on CFRParkingGoal-v1, on SBX (SB3's API on JAX).

    python tools/her_curriculum.py [--seed 0] [--steps 100000] [--out her_curriculum.json]

Needs ``sbx-rl`` (the ``jax`` extra). SB3's own SAC + HER ran 48 env-steps/s here (one gradient
step of a 256-256 network per env-step, torch's per-call cost dominating); SBX's jitted updates
with ``train_freq`` = ``gradient_steps`` = 8 ran 98 per CPU-second at 256-256 and 517 at 64-64
(docs/training.md), so 100,000 steps take about 20 minutes of one core.

The settings are ``agents/hyperparams/sac_her_jax.yml``'s: training episodes cut at 400 steps
(20 s) so that HER sees more episode ends; a curriculum that starts near and behind the goal with
a loose test and ends on the env's own test in the env's own start region
(``cfr_gym.agents.curriculum``; HER relabels against the test in force). Every
10,000 steps the deterministic policy is evaluated on 32 held-back starts of the plain
``CFRParkingGoal-v1`` (the env's own test and start region, its registered 60 s limit). Prints a
JSON line per evaluation and writes them, with the curriculum's stage history, to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from typing import Any

#: the settings: SAC + HER and the curriculum of the packaged file (also what `cfr-gym train --jax` takes)
CONFIG = "sac_her_jax.yml"
EVAL_EVERY = 10_000  # env-steps
EVAL_STARTS = 32
EVAL_SEED = 10_000


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--out", default="her_curriculum.json")
    args = parser.parse_args()
    # one XLA thread: the simulator and the learner share two cores
    os.environ.setdefault("XLA_FLAGS", "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1")

    import gymnasium as gym
    from sbx import SAC
    from stable_baselines3 import HerReplayBuffer
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList

    import cfr_gym  # noqa: F401  (registers the ids)
    from cfr_gym.agents.curriculum import SuccessCurriculum
    from cfr_gym.agents.train import load_config
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    config = load_config("CFRParkingGoal-v1", "sac", CONFIG)
    kwargs = {**config.algo_kwargs, "replay_buffer_class": HerReplayBuffer}
    venv = make_sb3_vec_env("CFRParkingGoal-v1", config.n_envs, seed=args.seed, **config.env_arguments())
    model = SAC(config.policy, venv, seed=args.seed, verbose=0, **kwargs)
    curriculum = SuccessCurriculum(config.curriculum)
    evaluation_env = gym.make("CFRParkingGoal-v1")

    def success_rate() -> float:
        parked = 0
        for k in range(EVAL_STARTS):
            obs, _ = evaluation_env.reset(seed=EVAL_SEED + k)
            done, info = False, {}
            while not done:
                action, _ = model.predict(obs, deterministic=True)
                obs, _, terminated, truncated, info = evaluation_env.step(action)
                done = terminated or truncated
            parked += bool(info["is_success"])
        return parked / EVAL_STARTS

    rows: list[dict[str, Any]] = []

    class Evaluate(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.next = EVAL_EVERY
            self.wall, self.cpu = time.time(), time.process_time()

        def _on_step(self) -> bool:
            if self.num_timesteps >= self.next:
                self.next += EVAL_EVERY
                stage = None if curriculum.schedule is None else curriculum.schedule.stage
                row = {"steps": self.num_timesteps, "success": success_rate(), "stage": stage,
                       "wall_s": round(time.time() - self.wall, 1),
                       "cpu_s": round(time.process_time() - self.cpu, 1)}  # fmt: skip
                rows.append(row)
                print(json.dumps(row), flush=True)
            return True

    model.learn(args.steps, callback=CallbackList([curriculum, Evaluate()]))
    with open(args.out, "w") as file:
        json.dump({"evaluations": rows, "curriculum_history": curriculum.history}, file, indent=1)


if __name__ == "__main__":
    main()
