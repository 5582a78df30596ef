"""Residual learning over a reference law (Silver et al. 2018; Johannink et al. 2019).

:class:`ResidualPolicyWrapper` turns a cfr-gym env into one whose action is a bounded correction
to a reference policy's action: the env receives ``clip(a_base + scale * a_residual, low, high)``,
so an agent starts from the reference law (a zero correction reproduces it exactly) and learns
only what the law gets wrong.

    env = ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="indiveri", scale=0.3)
    model = PPO("MlpPolicy", env).learn(100_000)

The reference policy is built from the wrapped env through the package's policy registry
(``cfr_gym.baselines.reference_policies()``) and sees only what any agent sees: the env's observation, its
reset info and its published facts. Its internal state restarts at every reset.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Mapping
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from cfr_gym.baselines import reference_policies, reference_policy_tasks
from cfr_gym.envs.config import is_real
from cfr_gym.evaluation.residual_policy import MAX_SCALE, CorrectionFade, check_fade_distance
from cfr_gym.tasks import TASKS, TaskSpec


def task_of_env(env: gym.Env) -> TaskSpec:
    """The task of a cfr-gym env (any wrapper around one); anything else raises ``ValueError``."""
    inner = env.unwrapped
    for task in TASKS.values():
        env_class = getattr(importlib.import_module(task.module), task.env_class)
        if isinstance(inner, env_class):
            return task
    raise ValueError(f"env must be a cfr-gym env (CFRParking-v1, CFRPathFollow-v1), got {type(inner).__name__}")


def policies_of_task(task: TaskSpec) -> list[str]:
    """The registered reference policies that serve ``task`` (those of every task included)."""
    return [name for name, served in reference_policy_tasks().items() if served in (None, task.name)]


def check_scale(scale: Any) -> float:
    """``scale`` as a float in (0, MAX_SCALE], else ``ValueError`` naming the range."""
    if not is_real(scale) or not (0.0 < float(scale) <= MAX_SCALE):
        raise ValueError(f"scale must be a real number in (0, {MAX_SCALE:g}], got {scale!r}")
    return float(scale)


class ResidualPolicyWrapper(gym.Wrapper):
    """A cfr-gym env whose action is a learned correction to a reference policy's action.

    Each step the reference policy ``base`` proposes ``a_base`` for the current observation; the
    agent's action ``a_residual`` in ``Box(-1, 1)`` (the env's action shape) is scaled by
    ``scale`` and added, and the env receives ``clip(a_base + scale * a_residual, low, high)``
    with the env's own action bounds (``[0, 1]`` for the speed of ``forward_only=True``). That
    clip is the one place where cfr-gym clips an action by design: the sum of two in-range actions
    can leave the range, and the correction is bounded, not the sum. The residual itself is
    checked like any action (outside [-1, 1] or non-finite raises ``ValueError``).

    A zero residual reproduces the reference policy exactly: the wrapped env's trajectory equals
    the policy's own run on the same seed and start, bit for bit.

    Args:
        env: a cfr-gym env with a ``Box`` observation (``CFRParking-v1``, ``CFRPathFollow-v1``; the
            goal-conditioned ``CFRParkingGoal-v1`` is refused: the reference laws read the Box
            observation), with any wrappers (``gym.make``'s time limit included).
        base: the reference policy's name in ``cfr_gym.baselines.reference_policies()``, one of the env's task
            (parking: ``indiveri``, ``signed_polar_parking``, ``aicardi``, the plan and MPC peers;
            path following: ``signed_polar``, ``pure_pursuit``, ``stanley``, ``mpc_path``; ``zero``
            for either). A policy of another task raises ``ValueError`` naming the allowed ones.
        scale: the largest correction per action entry, in (0, 2] (action units: 0.3 is 30 % of
            the full-speed command).
        observe_base_action: append ``a_base`` (the action the reference proposes for this
            observation) to the observation, so the agent sees what it corrects. Default True:
            the reference law's action is a discontinuous function of the pose near the goal
            (the signed-polar laws switch sign), which a small network learns slowly from the
            pose alone. The env's own entries keep their places (``observation_layout`` still
            indexes them); the base action is the last ``action_dim`` entries.
        base_kwargs: keyword arguments of the reference policy (its gains), e.g.
            ``{"k_u": 1.0}``; None for its defaults.
        fade_distance: [m] parking only: the correction fades out near the goal, the env receiving
            ``clip(a_base + fade * scale * a_residual, ...)`` with ``fade = min(1, (e / d)^2)`` at the
            goal distance ``e`` the agent sees (:class:`cfr_gym.evaluation.residual_policy.CorrectionFade`),
            so the law's own final approach and stop are kept; None (default): no fade.

    Attributes:
        base_policy: the reference policy (SB3's ``predict``).
        base_action: the action the reference proposes for the current observation, ``float32``.
    """

    def __init__(
        self,
        env: gym.Env,
        base: str = "indiveri",
        scale: float = 0.3,
        observe_base_action: bool = True,
        base_kwargs: Mapping[str, Any] | None = None,
        fade_distance: float | None = None,
    ) -> None:
        super().__init__(env)
        task = task_of_env(env)
        if not isinstance(env.observation_space, spaces.Box):
            raise ValueError(
                f"ResidualPolicyWrapper needs a Box observation (the reference laws read it), got "
                f"{type(env.observation_space).__name__}: use {task.env_id}, not its goal-conditioned form"
            )
        allowed = policies_of_task(task)
        if base not in allowed:
            raise ValueError(f"base must be a reference policy of {task.env_id}, one of {allowed}, got {base!r}")
        if not isinstance(observe_base_action, bool):
            raise ValueError(f"observe_base_action must be a bool, got {observe_base_action!r}")
        if base_kwargs is not None and not isinstance(base_kwargs, Mapping):
            raise ValueError(f"base_kwargs must be a mapping of the policy's arguments or None, got {base_kwargs!r}")
        self.scale = check_scale(scale)
        self.observe_base_action = observe_base_action
        self.base_policy = reference_policies()[base](env, **dict(base_kwargs or {}))
        self.base_name = base
        inner_space = env.action_space
        assert isinstance(inner_space, spaces.Box)
        self._low = inner_space.low.astype(np.float64)
        self._high = inner_space.high.astype(np.float64)
        self.action_space = spaces.Box(-1.0, 1.0, inner_space.shape, dtype=np.float32)
        if observe_base_action:
            obs_space = env.observation_space
            self.observation_space = spaces.Box(
                np.concatenate([obs_space.low, inner_space.low]).astype(np.float32),
                np.concatenate([obs_space.high, inner_space.high]).astype(np.float32),
                dtype=np.float32,
            )
        self.base_action = np.zeros(inner_space.shape, dtype=np.float32)
        self.fade = CorrectionFade(getattr(env.unwrapped, "observation_layout", None), fade_distance)
        self.fade_distance = self.fade.fade_distance
        self._share = 1.0  # the fade at the observation the next action answers

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self.base_policy.reset(info)
        self.base_action = self._propose(obs, episode_start=True)
        self._share = self.fade(obs)
        return self._observe(obs), info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        residual = self._check_residual(action)
        # float64 sum, then the env's float32 action: a zero residual leaves a_base's float32 value unchanged
        correction = self._share * self.scale * residual
        applied = np.clip(self.base_action.astype(np.float64) + correction, self._low, self._high)
        obs, reward, terminated, truncated, info = self.env.step(applied.astype(np.float32))
        self.base_action = self._propose(obs, episode_start=False)
        self._share = self.fade(obs)
        return self._observe(obs), reward, terminated, truncated, info

    def _propose(self, obs: Any, episode_start: bool) -> NDArray[np.float32]:
        starts = np.full(1, episode_start, dtype=bool)
        action, _ = self.base_policy.predict(obs, episode_start=starts, deterministic=True)
        return np.asarray(action, dtype=np.float32).reshape(self.action_space.shape)

    def _observe(self, obs: Any) -> Any:
        if not self.observe_base_action:
            return obs
        return np.concatenate([np.asarray(obs, dtype=np.float32), self.base_action])

    def _check_residual(self, action: Any) -> NDArray[np.float64]:
        """The residual as float64 of the action shape; what the env would refuse is refused here, naming it."""
        raw = np.asarray(action)
        if isinstance(action, np.ma.MaskedArray) or raw.dtype.kind not in "fiu":
            raise ValueError(f"residual action must hold real numbers (integers or floats), got {action!r}")
        residual = raw.astype(np.float64)
        shape = self.action_space.shape
        if residual.shape != shape:
            raise ValueError(f"residual action must have shape {shape}, got {residual.shape}")
        outside = ~(np.abs(residual) <= 1.0)
        if outside.any():
            index = int(np.flatnonzero(outside)[0])
            value = float(residual[index])
            fix = (
                "; wrap the residual env in gymnasium.wrappers.ClipAction to clip a Gaussian policy's actions"
                if math.isfinite(value)
                else ""
            )
            raise ValueError(f"residual action[{index}] must be finite and within [-1, 1], got {value!r}{fix}")
        return residual


def make_residual_vec_env(
    env_id: str,
    n_envs: int,
    seed: int | None,
    base: str,
    scale: float,
    fade_distance: float | None = None,
    **env_kwargs: Any,
) -> Any:
    """SB3's ``DummyVecEnv`` of ``n_envs`` envs of ``env_id``, each in a :class:`ResidualPolicyWrapper` over
    ``base`` (``scale``, ``fade_distance``), under a ``VecMonitor`` that logs ``is_success`` (as
    ``make_sb3_vec_env``'s does).

    One env per wrapper, not the native batched env: the law is stepped per env, and with partial
    resets a batch would have to step it for some envs only.
    """
    from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

    check_scale(scale)
    check_fade_distance(fade_distance)

    def one(rank: int) -> Any:
        def build() -> gym.Env:
            return ResidualPolicyWrapper(gym.make(env_id, **env_kwargs), base, scale, fade_distance=fade_distance)

        return build

    venv = DummyVecEnv([one(rank) for rank in range(n_envs)])
    if seed is not None:
        venv.seed(seed)
    return VecMonitor(venv, info_keywords=("is_success",))
