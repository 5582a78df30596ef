"""Stable-Baselines3 SAC with hindsight experience replay (HER) on goal-conditioned parking.

    python examples/sb3_her.py --timesteps 200000

``CFRParkingGoal-v1`` observes ``Dict(observation, achieved_goal, desired_goal)`` and has the
vectorised ``compute_reward`` that SB3's ``HerReplayBuffer`` relabels goals with. SB3 takes its own
``VecEnv`` API (same-step autoreset), not a Gymnasium vector env: ``cfr_gym.envs.sb3.make_sb3_vec_env``
gives it over the native batched simulator, in one process. ``cfr-gym train --algo sac --her`` is
the same with the package's hyperparameters (``sac.yml``), evaluation callback and run folder.

The last line printed is JSON with the mean return of a deterministic evaluation after training.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import torch
from stable_baselines3 import SAC, HerReplayBuffer
from stable_baselines3.common.evaluation import evaluate_policy

from cfr_gym.envs.sb3 import make_sb3_vec_env

ENV_ID = "CFRParkingGoal-v1"


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps in all")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="cut episodes short (default: the env's)")
    parser.add_argument("--learning-starts", type=int, default=1_500, help="steps before the first update")
    parser.add_argument("--eval-episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name in ("timesteps", "max_episode_steps", "learning_starts", "eval_episodes"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    return args


def main() -> None:
    args = parse_args()
    torch.set_num_threads(1)  # the simulator is batched already
    import cfr_gym  # noqa: F401  (registers the ids, for gym.spec)

    kwargs = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    episode_steps = args.max_episode_steps or gym.spec(ENV_ID).max_episode_steps
    venv = make_sb3_vec_env(ENV_ID, n_envs=1, seed=args.seed, **kwargs)
    model = SAC(
        "MultiInputPolicy",
        venv,
        replay_buffer_class=HerReplayBuffer,
        replay_buffer_kwargs={"n_sampled_goal": 4, "goal_selection_strategy": "future"},
        # HER relabels with goals of finished episodes: sample only once one has ended
        learning_starts=max(args.learning_starts, episode_steps + 1),
        gamma=0.98,
        batch_size=256,
        seed=args.seed,
        verbose=0,
    )
    model.learn(total_timesteps=args.timesteps)
    eval_env = make_sb3_vec_env(ENV_ID, n_envs=1, seed=args.seed + 10_000, **kwargs)
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    print(f"SAC + HER, {args.timesteps} steps: evaluation return {mean:.2f} +- {std:.2f}")
    print(json.dumps({"example": "sb3_her", "env": ENV_ID, "timesteps": args.timesteps,
                      "episodes": args.eval_episodes, "mean_return": float(mean)}))  # fmt: skip


if __name__ == "__main__":
    main()
