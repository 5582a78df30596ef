"""Behaviour cloning of a reference policy into a PPO actor: a starting point for ``cfr-gym train --init-from``.

PPO from scratch is slow to find the forward-only parking manoeuvre (a loop instead of a cusp): its
dense reward pulls the robot straight at the goal, where a cusp-free robot cannot turn in time.
A reference policy of the same class already parks (``dubins_track``, plan-then-track on the Dubins
path). Cloning it gives the actor that manoeuvre; PPO then improves it on the randomised robot.

The teacher runs on the training env with its randomisation and sees only the observation (odometry),
as the student will. Executed actions carry Gaussian noise (DART: the teacher is labelled on the
states it reaches after small mistakes, the states the student will visit); the labels are the
teacher's clean actions. The student is the PPO of the training config (same ``net_arch``), fitted
by least squares on observations normalised with the data's statistics, and written as a shipped
policy folder (``policy.npz`` and manifest) that ``--init-from`` reads::

    python -m cfr_gym.agents.imitate --teacher dubins_track --env CFRParking-v1 \\
        --config ppo_forward_only.yml --steps 200000 --out runs/bc_forward
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path
from typing import Any

import numpy as np


def collect(
    teacher: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    steps: int,
    n_envs: int,
    noise: float,
    seed: int,
    student: Any = None,
    student_share: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, float]:
    """``steps`` (observation, teacher action) pairs on ``n_envs`` robots; also the success rate of what ran.

    ``noise``: standard deviation of the Gaussian added to the executed action (in the env's
    action units, each entry in [-1, 1]); the executed action is clipped to the action space.
    ``student`` (a callable: observations -> actions) drives a ``student_share`` of the episodes,
    drawn per episode (DAgger): the teacher still runs beside it on every step, so its labels are
    what it would do from the states the student reaches.
    """
    import gymnasium as gym

    from cfr_gym.baselines import reference_policies
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    policies = reference_policies()

    if teacher not in policies:
        raise ValueError(f"--teacher must be a reference policy ({', '.join(sorted(policies))}), got {teacher!r}")
    venv = make_sb3_vec_env(env_id, n_envs, seed=seed, **env_kwargs)
    facts_env = gym.make(env_id, **env_kwargs)  # the teacher reads the env's published facts only
    policy = policies[teacher](facts_env.unwrapped)
    action_space = venv.action_space
    assert isinstance(action_space, gym.spaces.Box)  # every cfr-gym env acts in a Box
    low, high = action_space.low, action_space.high
    rng = np.random.default_rng(seed)
    rounds = -(-steps // n_envs)
    observations, actions = [], []
    obs = venv.reset()
    starts = np.ones(n_envs, dtype=bool)
    successes, episodes = 0, 0
    driven = rng.random(n_envs) < student_share
    for _ in range(rounds):
        action, _ = policy.predict(obs, episode_start=starts)
        observations.append(np.asarray(obs, dtype=np.float64))
        actions.append(np.asarray(action, dtype=np.float64))
        run = action if student is None else np.where(driven[:, None], student(obs), action)
        executed = np.clip(run + noise * rng.standard_normal(action.shape), low, high).astype(np.float32)
        obs, _, dones, infos = venv.step(executed)
        starts = np.asarray(dones, dtype=bool)
        driven[starts] = rng.random(int(starts.sum())) < student_share
        for i in np.flatnonzero(starts):
            episodes += 1
            successes += bool(infos[i].get("is_success", False))
    venv.close()
    facts_env.close()
    rate = successes / episodes if episodes else float("nan")
    return np.concatenate(observations)[:steps], np.concatenate(actions)[:steps], rate


def fit_actor(model: Any, obs: np.ndarray, actions: np.ndarray, epochs: int, seed: int) -> list[float]:
    """Least-squares fit of ``model``'s deterministic PPO action to ``actions``; returns the loss per epoch."""
    import torch

    from cfr_gym.agents.warm_start import actor_layers

    torch.manual_seed(seed)
    params = [p for layer in actor_layers(model) for p in layer.parameters()]
    optimiser = torch.optim.Adam(params, lr=1e-3)
    x = torch.as_tensor(obs, dtype=torch.float32)
    y = torch.as_tensor(actions, dtype=torch.float32)
    losses = []
    batch = 4096
    for _ in range(epochs):
        order = torch.randperm(len(x))
        total = 0.0
        for start in range(0, len(x), batch):
            pick = order[start : start + batch]
            features = model.policy.mlp_extractor.forward_actor(x[pick])
            predicted = model.policy.action_net(features)
            loss = torch.mean((predicted - y[pick]) ** 2)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
            total += float(loss.detach()) * len(pick)
        losses.append(total / len(x))
    return losses


def clone(
    teacher: str,
    env_id: str,
    out: str | Path,
    config_file: str | Path | None = None,
    steps: int = 200_000,
    n_envs: int = 64,
    noise: float = 0.1,
    epochs: int = 30,
    seed: int = 0,
    dagger_rounds: int = 0,
) -> Path:
    """Clone ``teacher`` on ``env_id`` (env kwargs, network and normalisation of the PPO config) into ``out``.

    After the first fit, each of ``dagger_rounds`` collects ``steps`` more pairs with the student
    driving half of the episodes (labels from the teacher), and refits on all pairs so far.
    """
    import torch
    from stable_baselines3.common.running_mean_std import RunningMeanStd
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.agents.safe_io import export_policy
    from cfr_gym.agents.train import _make_model, load_config
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    torch.set_num_threads(1)
    config = load_config(env_id, "ppo", config_file)
    started = time.perf_counter()
    obs, actions, teacher_success = collect(teacher, env_id, config.env_kwargs, steps, n_envs, noise, seed)
    venv = make_sb3_vec_env(env_id, 1, seed=seed, **config.env_kwargs)
    normalizer = VecNormalize(venv, norm_obs=config.normalize, norm_reward=False) if config.normalize else None
    if normalizer is not None:
        obs_rms = normalizer.obs_rms
        assert isinstance(obs_rms, RunningMeanStd)  # a Box observation: one running mean, not one per key
        obs_rms.mean = obs.mean(axis=0)
        obs_rms.var = obs.var(axis=0)
        obs_rms.count = float(len(obs))

    def seen(batch: np.ndarray) -> np.ndarray:
        """``batch`` as the student sees it: normalised with the data's statistics when the config normalises."""
        if normalizer is None:
            return batch
        normalised = normalizer.normalize_obs(batch.astype(np.float32))
        assert isinstance(normalised, np.ndarray)  # a Box observation normalises to an array
        return normalised

    model = _make_model(config, normalizer or venv, seed, None)
    losses = fit_actor(model, seen(obs), actions, epochs, seed)
    shares = []

    def student(batch: np.ndarray) -> np.ndarray:
        return model.predict(seen(batch), deterministic=True)[0]

    for round_ in range(dagger_rounds):
        more_obs, more_actions, share = collect(
            teacher, env_id, config.env_kwargs, steps, n_envs, noise, seed + 1 + round_, student, 0.5
        )
        shares.append(share)
        obs, actions = np.concatenate([obs, more_obs]), np.concatenate([actions, more_actions])
        losses += fit_actor(model, seen(obs), actions, epochs, seed + 1 + round_)
    record = {
        "teacher": teacher,
        "teacher_success_rate": teacher_success,
        "steps": len(obs),
        "n_envs": n_envs,
        "action_noise": noise,
        "epochs": epochs,
        "final_mse": losses[-1],
        "dagger_rounds": dagger_rounds,
        "dagger_success_rates": shares,
        "seed": seed,
        "wall_seconds": round(time.perf_counter() - started, 1),
        "env_kwargs": config.env_kwargs,
    }
    folder = export_policy(model, normalizer, env_id, config.env_kwargs, out, {"behaviour_cloning": record})
    (Path(out) / "imitation.json").write_text(json.dumps({**record, "losses": losses}, indent=1))
    venv.close()
    return folder


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teacher", required=True, help="a reference policy name, e.g. dubins_track")
    parser.add_argument("--env", required=True, help="e.g. CFRParking-v1")
    parser.add_argument("--config", default=None, help="PPO hyperparameters: a file or a packaged name")
    parser.add_argument("--steps", type=int, default=200_000, help="observation-action pairs to collect")
    parser.add_argument("--noise", type=float, default=0.1, help="std of the executed-action noise")
    parser.add_argument("--epochs", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--dagger-rounds", type=int, default=0, help="DAgger rounds after the first fit")
    parser.add_argument("--out", required=True, help="the policy folder to write")
    args = parser.parse_args(argv)
    if args.steps < 1 or args.epochs < 1 or args.dagger_rounds < 0 or not (0.0 <= args.noise <= 1.0):
        parser.error("--steps and --epochs must be >= 1, --dagger-rounds >= 0 and --noise within [0, 1]")
    folder = clone(args.teacher, args.env, args.out, args.config, args.steps, noise=args.noise, epochs=args.epochs,
                   seed=args.seed, dagger_rounds=args.dagger_rounds)  # fmt: skip
    record = json.loads((folder / "imitation.json").read_text())
    print(f"cloned {args.teacher}: teacher success {record['teacher_success_rate']:.2f}, "
          f"final MSE {record['final_mse']:.4f}, {record['steps']} pairs -> {folder}")  # fmt: skip
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
