"""PPO in one file, CleanRL style, on cfr-gym's native vector env (torch).

    python examples/cleanrl_ppo.py --timesteps 200000 --num-envs 16

The structure (the agent, the rollout, GAE, the clipped update) follows CleanRL's
``ppo_continuous_action.py`` (https://github.com/vwxyzjn/cleanrl, MIT licence). CleanRL itself pins
gymnasium 0.29, whose vector envs reset a finished sub-env inside ``step``; this port runs on
Gymnasium 1.x's default NEXT_STEP autoreset, where the step after an episode's end is the reset:
its action is ignored and its reward is 0, so that transition is masked out of GAE and the loss.
The env is ``gym.make_vec(ID, num_envs=N, vectorization_mode="vector_entry_point")``: one compiled
kernel steps every robot, no subprocesses. The wrappers are CleanRL's, from ``gymnasium.wrappers.vector``.

The last line printed is JSON with the mean return of the episodes finished while training.
"""

from __future__ import annotations

import argparse
import json
import math
import time

import gymnasium as gym
import numpy as np
import torch
from gymnasium.wrappers import vector as vector_wrappers
from torch import nn
from torch.distributions.normal import Normal

import cfr_gym  # noqa: F401  (registers the ids)


def parse_args() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--env-id", default="CFRParking-v1", help="CFRParking-v1 or CFRPathFollow-v1")
    parser.add_argument("--timesteps", type=int, default=200_000, help="env steps in all (all envs together)")
    parser.add_argument("--num-envs", type=int, default=16)
    parser.add_argument("--num-steps", type=int, default=128, help="steps per env per rollout")
    parser.add_argument("--max-episode-steps", type=int, default=None, help="cut episodes short (default: the env's)")
    parser.add_argument("--learning-rate", type=float, default=3e-4)
    parser.add_argument("--gamma", type=float, default=0.99)
    parser.add_argument("--gae-lambda", type=float, default=0.95)
    parser.add_argument("--num-minibatches", type=int, default=4)
    parser.add_argument("--update-epochs", type=int, default=10)
    parser.add_argument("--clip-coef", type=float, default=0.2)
    parser.add_argument("--ent-coef", type=float, default=0.0)
    parser.add_argument("--vf-coef", type=float, default=0.5)
    parser.add_argument("--max-grad-norm", type=float, default=0.5)
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    for name in ("timesteps", "num_envs", "num_steps", "num_minibatches", "update_epochs"):
        if getattr(args, name) < 1:
            parser.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.num_envs * args.num_steps % args.num_minibatches:
        parser.error("--num-envs x --num-steps must be a multiple of --num-minibatches")
    return args


def make_envs(args: argparse.Namespace) -> gym.vector.VectorEnv:
    """The native vector env under CleanRL's wrapper stack (observation and reward normalised and clipped)."""
    kwargs = {} if args.max_episode_steps is None else {"max_episode_steps": args.max_episode_steps}
    envs = gym.make_vec(args.env_id, num_envs=args.num_envs, vectorization_mode="vector_entry_point", **kwargs)
    envs = vector_wrappers.RecordEpisodeStatistics(envs)
    envs = vector_wrappers.ClipAction(envs)  # the Gaussian's samples leave [-1, 1]; the env refuses them unclipped
    envs = vector_wrappers.NormalizeObservation(envs)
    envs = vector_wrappers.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10), envs.observation_space)
    envs = vector_wrappers.NormalizeReward(envs, gamma=args.gamma)
    return vector_wrappers.TransformReward(envs, lambda reward: np.clip(reward, -10, 10))


def layer_init(layer: nn.Linear, std: float = math.sqrt(2), bias_const: float = 0.0) -> nn.Linear:
    torch.nn.init.orthogonal_(layer.weight, std)
    torch.nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    def __init__(self, obs_dim: int, act_dim: int) -> None:
        super().__init__()
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )  # fmt: skip
        self.actor_mean = nn.Sequential(
            layer_init(nn.Linear(obs_dim, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, 64)), nn.Tanh(),
            layer_init(nn.Linear(64, act_dim), std=0.01),
        )  # fmt: skip
        self.actor_logstd = nn.Parameter(torch.zeros(1, act_dim))

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(
        self, x: torch.Tensor, action: torch.Tensor | None = None
    ) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        mean = self.actor_mean(x)
        probs = Normal(mean, self.actor_logstd.expand_as(mean).exp())
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action).sum(1), probs.entropy().sum(1), self.critic(x)


def main() -> None:
    args = parse_args()
    torch.manual_seed(args.seed)
    torch.set_num_threads(1)  # the simulator is batched already: small networks train fastest on one thread
    envs = make_envs(args)
    obs_dim, act_dim = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    agent = Agent(obs_dim, act_dim)
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)

    batch_size = args.num_envs * args.num_steps
    minibatch_size = batch_size // args.num_minibatches
    num_iterations = max(1, args.timesteps // batch_size)
    obs = torch.zeros((args.num_steps, args.num_envs, obs_dim))
    actions = torch.zeros((args.num_steps, args.num_envs, act_dim))
    logprobs = torch.zeros((args.num_steps, args.num_envs))
    rewards = torch.zeros((args.num_steps, args.num_envs))
    dones = torch.zeros((args.num_steps, args.num_envs))
    values = torch.zeros((args.num_steps, args.num_envs))

    global_step, returns, start = 0, [], time.time()
    next_obs_np, _ = envs.reset(seed=args.seed)
    next_obs, next_done = torch.as_tensor(next_obs_np, dtype=torch.float32), torch.zeros(args.num_envs)
    for iteration in range(1, num_iterations + 1):
        optimizer.param_groups[0]["lr"] = (1.0 - (iteration - 1.0) / num_iterations) * args.learning_rate
        for step in range(args.num_steps):
            global_step += args.num_envs
            obs[step], dones[step] = next_obs, next_done
            with torch.no_grad():
                action, logprob, _, value = agent.get_action_and_value(next_obs)
            values[step], actions[step], logprobs[step] = value.flatten(), action, logprob
            next_obs_np, reward, terminations, truncations, infos = envs.step(action.numpy())
            rewards[step] = torch.as_tensor(reward, dtype=torch.float32)
            next_obs = torch.as_tensor(next_obs_np, dtype=torch.float32)
            next_done = torch.as_tensor(np.logical_or(terminations, truncations), dtype=torch.float32)
            if "episode" in infos:
                returns.extend(float(r) for r in infos["episode"]["r"][infos["_episode"]])

        # NEXT_STEP autoreset: where dones[t] is set, obs[t] is the finished episode's last observation and the
        # step taken from it was the reset (action ignored, reward 0): not a transition to learn from
        valid = 1.0 - dones
        with torch.no_grad():
            next_value = agent.get_value(next_obs).reshape(1, -1)
            advantages = torch.zeros_like(rewards)
            lastgaelam = torch.zeros(args.num_envs)
            for t in reversed(range(args.num_steps)):
                nextnonterminal = 1.0 - (next_done if t == args.num_steps - 1 else dones[t + 1])
                nextvalues = next_value if t == args.num_steps - 1 else values[t + 1]
                delta = rewards[t] + args.gamma * nextvalues * nextnonterminal - values[t]
                lastgaelam = delta + args.gamma * args.gae_lambda * nextnonterminal * lastgaelam
                advantages[t] = lastgaelam * valid[t]
            returns_to_go = advantages + values

        b_obs, b_actions = obs.reshape(-1, obs_dim), actions.reshape(-1, act_dim)
        b_logprobs, b_advantages = logprobs.reshape(-1), advantages.reshape(-1)
        b_returns, b_valid = returns_to_go.reshape(-1), valid.reshape(-1)
        indices = np.arange(batch_size)
        for _ in range(args.update_epochs):
            np.random.default_rng(args.seed + iteration).shuffle(indices)
            for begin in range(0, batch_size, minibatch_size):
                mb = indices[begin : begin + minibatch_size]
                mask = b_valid[mb]
                count = mask.sum().clamp(min=1.0)
                _, newlogprob, entropy, newvalue = agent.get_action_and_value(b_obs[mb], b_actions[mb])
                ratio = (newlogprob - b_logprobs[mb]).exp()
                mb_adv = b_advantages[mb]
                centred = (mb_adv - (mb_adv * mask).sum() / count) * mask
                mb_adv = centred / (((centred**2).sum() / count).sqrt() + 1e-8)
                pg_loss1 = -mb_adv * ratio
                pg_loss2 = -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)
                pg_loss = (torch.max(pg_loss1, pg_loss2) * mask).sum() / count
                v_loss = 0.5 * (((newvalue.view(-1) - b_returns[mb]) ** 2) * mask).sum() / count
                entropy_loss = (entropy * mask).sum() / count
                loss = pg_loss - args.ent_coef * entropy_loss + v_loss * args.vf_coef
                optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(agent.parameters(), args.max_grad_norm)
                optimizer.step()
        recent = returns[-20:]
        mean = f"{np.mean(recent):.2f}" if recent else "-"
        print(f"iteration {iteration}/{num_iterations}  steps {global_step}  episodes {len(returns)}  "
              f"mean return (last 20) {mean}  {global_step / (time.time() - start):.0f} steps/s")  # fmt: skip
    envs.close()
    if not returns:
        raise SystemExit("no episode ended within --timesteps: raise it or lower --max-episode-steps")
    print(json.dumps({"example": "cleanrl_ppo", "env": args.env_id, "timesteps": global_step,
                      "episodes": len(returns), "mean_return": float(np.mean(returns[-20:]))}))  # fmt: skip


if __name__ == "__main__":
    main()
