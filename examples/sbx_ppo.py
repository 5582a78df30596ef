"""SBX (Stable-Baselines3 in JAX) PPO on cfr-gym's batched simulator.

    python examples/sbx_ppo.py --timesteps 500000 --n-envs 16

SBX's algorithms take SB3's ``VecEnv`` API, so the env is the same adapter SB3 uses
(``cfr_gym.envs.sb3.make_sb3_vec_env``: the native batched simulator, same-step autoreset, one
process) under SB3's ``VecNormalize``. The networks run in JAX (CPU here; a JAX CUDA install moves
them to the GPU with no change to this file).

The last line printed is JSON with the mean return of a deterministic evaluation after training.
"""

from __future__ import annotations

import argparse
import json

from sbx import PPO
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecNormalize

from cfr_gym.envs.sb3 import make_sb3_vec_env


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env-id", default="CFRParking-v1", help="CFRParking-v1 or CFRPathFollow-v1")
    parser.add_argument("--timesteps", type=int, default=500_000, help="env steps in all (all envs together)")
    parser.add_argument("--n-envs", type=int, default=16)
    parser.add_argument("--n-steps", type=int, default=256, help="steps per env per rollout")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="cut episodes short (default: the env's)")
    parser.add_argument("--eval-episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name in ("timesteps", "n_envs", "n_steps", "max_episode_steps", "eval_episodes"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    return args


def main() -> None:
    args = parse_args()
    kwargs = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    venv = VecNormalize(make_sb3_vec_env(args.env_id, n_envs=args.n_envs, seed=args.seed, **kwargs), gamma=0.99)
    rollout = args.n_envs * args.n_steps
    model = PPO("MlpPolicy", venv, n_steps=args.n_steps, batch_size=min(rollout, 4096), gamma=0.99, seed=args.seed)
    model.learn(total_timesteps=args.timesteps)
    # the evaluation sees observations scaled with the training statistics, frozen, and the raw reward
    eval_env = make_sb3_vec_env(args.env_id, n_envs=1, seed=args.seed + 10_000, **kwargs)
    eval_env = VecNormalize(eval_env, training=False, norm_reward=False)
    eval_env.obs_rms = venv.obs_rms
    mean, std = evaluate_policy(model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True)
    print(f"SBX PPO, {model.num_timesteps} steps: evaluation return {mean:.2f} +- {std:.2f}")
    print(json.dumps({"example": "sbx_ppo", "env": args.env_id, "timesteps": int(model.num_timesteps),
                      "episodes": args.eval_episodes, "mean_return": float(mean)}))  # fmt: skip


if __name__ == "__main__":
    main()
