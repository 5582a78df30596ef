"""TorchRL PPO on cfr-gym's native vector env.

    python examples/torchrl_ppo.py --timesteps 500000 --num-envs 16

TorchRL's ``GymWrapper`` takes a Gymnasium vector env but refuses Gymnasium's default NEXT_STEP
autoreset; the native vector env is made with ``autoreset_mode=gym.vector.AutoresetMode.SAME_STEP``
(DISABLED works too), and TorchRL reads a finished episode's last observation from its infos. The
policy is a tanh-squashed Gaussian, whose actions stay inside the env's strict ``[-1, 1]`` bounds.
The loop is TorchRL's PPO tutorial: a collector, GAE, ``ClipPPOLoss`` on minibatches.

The last line printed is JSON with the mean return of the episodes finished while training.
"""

from __future__ import annotations

import argparse
import json

import gymnasium as gym
import torch
from tensordict.nn import NormalParamExtractor, TensorDictModule
from torch import nn
from torchrl.data import LazyTensorStorage, ReplayBuffer, SamplerWithoutReplacement
from torchrl.envs import Compose, GymWrapper, InitTracker, RewardSum, TransformedEnv
from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value import GAE

import cfr_gym  # noqa: F401  (registers the ids)

try:
    from torchrl.collectors import Collector  # TorchRL 0.15
except ImportError:
    from torchrl.collectors import SyncDataCollector as Collector  # its name before


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env-id", default="CFRParking-v1", help="CFRParking-v1 or CFRPathFollow-v1")
    parser.add_argument("--timesteps", type=int, default=500_000, help="env steps in all (all envs together)")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--num-steps", type=int, default=128, help="steps per env per rollout")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="cut episodes short (default: the env's)")
    parser.add_argument("--epochs", type=int, default=10)
    parser.add_argument("--minibatch-size", type=int, default=512)
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name in ("timesteps", "num_envs", "num_steps", "max_episode_steps", "epochs", "minibatch_size"):
        value = getattr(args, name)
        if value is not None and value < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {value}")
    return args


def mlp(inputs: int, outputs: int) -> nn.Sequential:
    return nn.Sequential(nn.Linear(inputs, 64), nn.Tanh(), nn.Linear(64, 64), nn.Tanh(), nn.Linear(64, outputs))


def main() -> None:
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # the simulator is batched already
    kwargs = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    vector_env = gym.make_vec(args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point",
                              autoreset_mode=gym.vector.AutoresetMode.SAME_STEP, **kwargs)  # fmt: skip
    # RewardSum: "episode_reward" at each episode's end; InitTracker: the "is_init" flag TorchRL's collector asks for
    env = TransformedEnv(GymWrapper(vector_env), Compose(InitTracker(), RewardSum()))
    env.set_seed(args.seed)
    obs_dim = vector_env.single_observation_space.shape[0]
    act_dim = vector_env.single_action_space.shape[0]

    actor = TensorDictModule(
        nn.Sequential(mlp(obs_dim, 2 * act_dim), NormalParamExtractor()),
        in_keys=["observation"],
        out_keys=["loc", "scale"],
    )
    # TanhNormal's default bounds are the env's [-1, 1]: no action is ever out of the box
    policy = ProbabilisticActor(actor, spec=env.action_spec, in_keys=["loc", "scale"], distribution_class=TanhNormal,
                                return_log_prob=True)  # fmt: skip
    value = ValueOperator(mlp(obs_dim, 1), in_keys=["observation"])

    frames_per_batch = args.num_envs * args.num_steps
    collector = Collector(
        env, policy, frames_per_batch=frames_per_batch, total_frames=max(frames_per_batch, args.timesteps)
    )
    buffer = ReplayBuffer(storage=LazyTensorStorage(frames_per_batch), sampler=SamplerWithoutReplacement())
    advantage = GAE(gamma=0.99, lmbda=0.95, value_network=value, average_gae=True)
    loss_module = ClipPPOLoss(policy, value, clip_epsilon=0.2, entropy_coeff=0.0)
    optimizer = torch.optim.Adam(loss_module.parameters(), lr=args.learning_rate)

    returns: list[float] = []
    frames = 0
    minibatch = min(args.minibatch_size, frames_per_batch)
    for iteration, data in enumerate(collector, start=1):  # data: [num_envs, num_steps], time last
        frames += data.numel()
        done = data["next", "done"].squeeze(-1)
        returns.extend(data["next", "episode_reward"].squeeze(-1)[done].tolist())
        for _ in range(args.epochs):
            with torch.no_grad():
                advantage(data)
            buffer.extend(data.reshape(-1))
            for _ in range(frames_per_batch // minibatch):
                losses = loss_module(buffer.sample(minibatch))
                loss = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(loss_module.parameters(), 0.5)
                optimizer.step()
        collector.update_policy_weights_()
        recent = returns[-20:]
        mean = f"{sum(recent) / len(recent):.2f}" if recent else "-"
        print(f"iteration {iteration}  frames {frames}  episodes {len(returns)}  mean return (last 20) {mean}")
    collector.shutdown()
    if not returns:
        raise SystemExit("no episode ended within --timesteps: raise it or lower --max-episode-steps")
    recent = returns[-20:]
    print(json.dumps({"example": "torchrl_ppo", "env": args.env_id, "timesteps": frames, "episodes": len(returns),
                      "mean_return": sum(recent) / len(recent)}))  # fmt: skip


if __name__ == "__main__":
    main()
