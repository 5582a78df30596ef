"""skrl PPO (torch) on cfr-gym's native vector env.

    python examples/skrl_ppo.py --timesteps 500000 --num-envs 16

Two things skrl needs here:

* skrl's vector-env wrapper assumes a finished sub-env is reset inside ``step`` (the observation
  after an end is the new episode's first), so the native vector env is made with
  ``autoreset_mode=gym.vector.AutoresetMode.SAME_STEP``; under Gymnasium's default NEXT_STEP skrl
  would learn from the reset step (action ignored, reward 0) as if it were a transition.
* skrl's ``GaussianMixin`` samples an unbounded Gaussian and, by default, sends its samples to the
  env as they are. cfr-gym refuses an action outside ``Box(-1, 1)`` with a ``ValueError`` (it never
  clips silently), so the default policy crashes on its first wide sample. The fix is skrl's own
  ``GaussianMixin.__init__(self, clip_actions=True)``: samples clipped to the action space.

The last line printed is JSON with the mean return of a deterministic evaluation after training.
"""

from __future__ import annotations

import argparse
import json
import os

import gymnasium as gym
import numpy as np
import torch
from skrl.agents.torch.ppo import PPO, PPO_CFG
from skrl.envs.wrappers.torch import wrap_env
from skrl.memories.torch import RandomMemory
from skrl.models.torch import DeterministicMixin, GaussianMixin, Model
from skrl.resources.preprocessors.torch import RunningStandardScaler
from skrl.trainers.torch import SequentialTrainer
from torch import nn

import cfr_gym  # noqa: F401  (registers the ids)


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env-id", default="CFRParking-v1", help="CFRParking-v1 or CFRPathFollow-v1")
    parser.add_argument("--timesteps", type=int, default=500_000, help="env steps in all (all envs together)")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--rollouts", type=int, default=128, help="steps per env per rollout")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="cut episodes short (default: the env's)")
    parser.add_argument("--eval-episodes", type=int, default=4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name in ("timesteps", "num_envs", "rollouts", "max_episode_steps", "eval_episodes"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    return args


def mlp(inputs: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, outputs))


class Policy(GaussianMixin, Model):
    def __init__(self, observation_space: gym.Space, action_space: gym.Space, device: str) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        # clip_actions=True: the env's Box(-1, 1) is strict, and the default (False) sends wide samples as they are
        GaussianMixin.__init__(self, clip_actions=True)
        self.net = mlp(self.num_observations, self.num_actions)
        self.log_std_parameter = nn.Parameter(torch.zeros(self.num_actions))

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {"log_std": self.log_std_parameter}


class Value(DeterministicMixin, Model):
    def __init__(self, observation_space: gym.Space, action_space: gym.Space, device: str) -> None:
        Model.__init__(self, observation_space=observation_space, action_space=action_space, device=device)
        DeterministicMixin.__init__(self)
        self.net = mlp(self.num_observations, 1)

    def compute(self, inputs: dict, role: str = "") -> tuple[torch.Tensor, dict]:
        return self.net(inputs["observations"]), {}


def native_env(args: argparse.Namespace, num_envs: int) -> gym.vector.VectorEnv:
    kwargs = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    return gym.make_vec(args.env_id, num_envs=num_envs, vectorization_mode="vector_entry_point",
                        autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **kwargs)  # fmt: skip


def evaluate(agent: PPO, args: argparse.Namespace) -> list[float]:
    """The first episode's return in each of ``eval_episodes`` envs, with the policy's mean action."""
    envs = native_env(args, args.eval_episodes)
    obs, _ = envs.reset(seed=args.seed + 10_000)
    returns, total, running = np.full(envs.num_envs, np.nan), np.zeros(envs.num_envs), np.ones(envs.num_envs, bool)
    agent.enable_training_mode(False)
    while running.any():
        with torch.no_grad():
            inputs = {"observations": agent._observation_preprocessor(torch.as_tensor(obs, dtype=torch.float32))}
            _, outputs = agent.policy.act(inputs, role="policy")
        action = outputs["mean_actions"].clamp(-1.0, 1.0).numpy()
        obs, reward, terminated, truncated, _ = envs.step(action)
        total += np.where(running, reward, 0.0)
        ended = running & (terminated | truncated)
        returns[ended], running = total[ended], running & ~ended
    envs.close()
    return returns.tolist()


def main() -> None:
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # the simulator is batched already
    env = wrap_env(native_env(args, args.num_envs), wrapper="gymnasium")
    device = env.device
    models = {
        "policy": Policy(env.observation_space, env.action_space, device),
        "value": Value(env.observation_space, env.action_space, device),
    }
    cfg = PPO_CFG(
        rollouts=args.rollouts,
        learning_epochs=8,
        mini_batches=4,
        learning_rate=3e-4,
        observation_preprocessor=RunningStandardScaler,
        observation_preprocessor_kwargs={"size": env.observation_space, "device": device},
    )
    cfg.experiment.directory = os.path.join(os.getcwd(), "runs", "skrl")  # TensorBoard logs and checkpoints
    memory = RandomMemory(memory_size=args.rollouts, num_envs=env.num_envs, device=device)
    agent = PPO(models=models, memory=memory, observation_space=env.observation_space,
                action_space=env.action_space, device=device, cfg=cfg)  # fmt: skip
    steps = max(1, args.timesteps // env.num_envs)  # skrl counts a step of all envs as one timestep
    SequentialTrainer(
        env=env, agents=agent, cfg={"timesteps": steps, "headless": True, "disable_progressbar": True}
    ).train()
    returns = evaluate(agent, args)
    mean = float(np.mean(returns))
    print(f"skrl PPO, {steps * env.num_envs} steps: evaluation return {mean:.2f} ({args.eval_episodes} episodes)")
    print(json.dumps({"example": "skrl_ppo", "env": args.env_id, "timesteps": steps * env.num_envs,
                      "episodes": len(returns), "mean_return": mean}))  # fmt: skip


if __name__ == "__main__":
    main()
