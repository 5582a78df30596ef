"""RLlib's PPO on cfr-gym: the envs as RLlib sees them, and a few training iterations.

    from cfr_gym.agents.rllib import ppo_config
    algo = ppo_config("CFRParking-v1", num_envs=32).build_algo()
    for _ in range(10):
        result = algo.train()

RLlib (its new API stack; Ray 2.61 is the oldest tested, since RLlib hands ``VECTOR_ENTRY_POINT``
on to Gymnasium only from late 2025) builds each env runner's envs with ``gym.make_vec``, so nothing
needs registering with RLlib itself: the env is named as Gymnasium knows it, ``"cfr_gym:CFRParking-v1"``
(the ``cfr_gym:`` prefix imports the package, and so registers the ids, in every env-runner process, as
SubprocVecEnv workers need too). With ``native=True`` (the default)
RLlib's ``gym_env_vectorize_mode`` is ``VECTOR_ENTRY_POINT``: the runner gets the package's own
batched vector env (``CFRParkingVectorEnv``: N robots in one set of arrays, one simulator call per
step). ``native=False`` lets RLlib vectorise by itself (``SYNC``: N single envs stepped one after
another in a Python loop), which is what any Gymnasium env gets; docs/scaling.md gives the measured
cost of each.

``ray[rllib]`` pins its own Gymnasium (``gymnasium==1.2.2`` for Ray 2.61), inside cfr-gym's range
(``>=1.1,<2``): install it in an environment of its own (``pip install "cfr-gym[rllib]"``), since it
replaces a newer Gymnasium there.
"""

from __future__ import annotations

from typing import Any

from cfr_gym.tasks import TASKS

#: the env ids RLlib can train on (the goal-conditioned form takes a Dict observation and HER: SB3's)
RLLIB_ENVS = tuple(task.env_id for task in TASKS.values())


def ppo_config(
    env_id: str = "CFRParking-v1",
    num_envs: int = 32,
    native: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    num_env_runners: int = 0,
    train_batch_size: int = 4096,
    minibatch_size: int = 512,
    num_epochs: int = 10,
    hidden: tuple[int, ...] = (256, 256),
    seed: int = 0,
) -> Any:
    """An RLlib ``PPOConfig`` for one cfr-gym env (call ``.build_algo()`` on it, then ``.train()``).

    Args:
        env_id: one of :data:`RLLIB_ENVS`.
        num_envs: robots each env runner steps at once (``num_envs_per_env_runner``).
        native: True: the package's batched vector env (``VECTOR_ENTRY_POINT``); False: RLlib's
            ``SYNC`` vectorisation of ``num_envs`` single envs.
        env_kwargs: the env's constructor arguments (``reward_weights``, ``path``, ...), as ``gym.make`` takes them.
        num_env_runners: Ray actors that sample (0: the driver samples itself, nothing else starts).
        train_batch_size: [env steps] sampled per training iteration.
        minibatch_size: [env steps] per gradient step; num_epochs: passes over each batch.
        hidden: units of each hidden layer of the policy and value networks.
        seed: seeds RLlib's networks and the envs' resets.

    Raises:
        ValueError: an env RLlib cannot train here, or a size below 1.
    """
    import gymnasium as gym
    from ray.rllib.algorithms.ppo import PPOConfig
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    if env_id not in RLLIB_ENVS:
        raise ValueError(f"env_id must be one of {RLLIB_ENVS} for RLlib, got {env_id!r}")
    for name, value in (("num_envs", num_envs), ("train_batch_size", train_batch_size),
                        ("minibatch_size", minibatch_size), ("num_epochs", num_epochs)):  # fmt: skip
        if value < 1:
            raise ValueError(f"{name} must be >= 1, got {value}")
    mode = gym.VectorizeMode.VECTOR_ENTRY_POINT if native else gym.VectorizeMode.SYNC
    return (
        PPOConfig()
        .environment(f"cfr_gym:{env_id}", env_config=dict(env_kwargs or {}))
        .env_runners(num_env_runners=num_env_runners, num_envs_per_env_runner=num_envs, gym_env_vectorize_mode=mode)
        .training(train_batch_size_per_learner=train_batch_size, minibatch_size=minibatch_size, num_epochs=num_epochs)
        .rl_module(model_config=DefaultModelConfig(fcnet_hiddens=list(hidden), vf_share_layers=False))
        .debugging(seed=seed)
    )


def sampling_rate(algo: Any, steps: int) -> float:
    """[env steps/s] of the driver's env runner sampling ``steps`` env steps with the current policy.

    The env's cost as RLlib pays it (simulation, observation, the policy's forward pass and RLlib's
    episode bookkeeping), without the gradient steps; needs ``num_env_runners=0``.
    """
    import time

    runner = algo.env_runner
    if runner is None:
        raise ValueError("sampling_rate needs the driver's env runner: build the config with num_env_runners=0")
    runner.sample(num_timesteps=min(steps, 256), random_actions=False)  # first calls compile and allocate
    started = time.perf_counter()
    episodes = runner.sample(num_timesteps=steps, random_actions=False)
    wall = time.perf_counter() - started
    return sum(len(e) for e in episodes) / wall
