"""Stable-Baselines3 on the native batched simulator.

SB3 cannot take a Gymnasium ``VectorEnv``: it has its own ``VecEnv`` API with same-step
autoreset (a finished sub-env is reset inside ``step``; its last observation goes to
``info["terminal_observation"]`` and a time-limit end is flagged ``info["TimeLimit.truncated"]``).
:class:`CFRSB3VecEnv` gives SB3 that API over the same batch the Gymnasium vector env drives, so
the physics is not copied and no subprocesses are needed.

    from cfr_gym.envs.sb3 import make_sb3_vec_env
    venv = make_sb3_vec_env("CFRParking-v1", n_envs=64, seed=0)
    model = PPO("MlpPolicy", venv).learn(100_000)
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.vec_env import VecEnv, VecMonitor
from stable_baselines3.common.vec_env.base_vec_env import VecEnvIndices, VecEnvObs, VecEnvStepReturn

from cfr_gym.envs.env_base import CFRBaseVectorEnv
from cfr_gym.envs.registration import register_envs


class CFRSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` over a :class:`~cfr_gym.envs.env_base.CFRBaseVectorEnv`'s batch (same-step autoreset).

    Each step's ``infos[i]`` holds what ``make_vec_env`` gives for sub-env ``i``: the env's full
    info (reward terms ``reward/<term>`` included, see docs/environments.md) and
    ``TimeLimit.truncated``; where an episode ended, the info of its last step and
    ``terminal_observation``, and the new episode's reset info in ``reset_infos[i]``.
    ``seed`` and ``set_options`` act per sub-env, as in ``DummyVecEnv``.

    Args:
        vector_env: a native vector env, e.g. ``gym.make_vec(id, n, vectorization_mode="vector_entry_point")``
            (its own autoreset mode does not matter: the adapter steps it with same-step autoreset).
    """

    def __init__(self, vector_env: gym.vector.VectorEnv) -> None:
        inner = vector_env.unwrapped
        if not isinstance(inner, CFRBaseVectorEnv):
            raise ValueError(f"vector_env must be a cfr-gym native vector env, got {type(inner).__name__}")
        self.vector_env = inner
        self.render_mode = None
        super().__init__(inner.num_envs, inner.single_observation_space, inner.single_action_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ stepping
    def reset(self) -> VecEnvObs:
        everyone = np.arange(self.num_envs)
        facts = self.vector_env.reset_envs(everyone, list(self._seeds), [dict(o or {}) for o in self._options])
        self.reset_infos = per_env_infos(facts, self.num_envs)
        self._reset_seeds()
        self._reset_options()
        return self.vector_env.current_observations()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        assert self._actions is not None, "step_async() first"
        actions = np.asarray(self._actions, dtype=np.float64)  # validated as (num_envs, action_dim), never reshaped
        result = self.vector_env.step_same_step(actions)
        dones = result.terminated | result.truncated
        infos = per_env_infos(result.info, self.num_envs)
        time_limit = result.truncated & ~result.terminated
        if dones.any():
            ended = np.flatnonzero(dones)
            for i in ended:
                self.reset_infos[i] = infos[i]
                infos[i] = {key: values[i] for key, values in result.final_info.items()}
                infos[i]["terminal_observation"] = _row(result.final_obs, int(i))
        for info, flag in zip(infos, time_limit.tolist(), strict=True):
            info["TimeLimit.truncated"] = flag
        return result.obs, result.reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    # --------------------------------------------------------------- attributes
    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            return [None for _ in self._get_indices(indices)]
        value = getattr(self.vector_env, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"cannot set {attr_name!r}: the sub-envs of a batched env share their attributes")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        method = getattr(self.vector_env, method_name)
        result = method(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]


def per_env_infos(facts: dict[str, np.ndarray], num_envs: int) -> list[dict[str, Any]]:
    """``(N, ...)`` info arrays as N dicts of numpy scalars and rows (what N single envs give).

    A bool flag becomes a 0-d array per env, as the single env reports it.
    """
    columns = [
        [np.array(v) for v in values] if values.dtype == np.bool_ and values.ndim == 1 else list(values)
        for values in facts.values()
    ]
    keys = list(facts)
    return [dict(zip(keys, row, strict=True)) for row in zip(*columns, strict=True)]


def _row(obs: Any, i: int) -> Any:
    if isinstance(obs, dict):
        return {k: v[i].copy() for k, v in obs.items()}
    return obs[i].copy()


def make_sb3_vec_env(
    env_id: str, n_envs: int, seed: int | None = None, monitor: bool = True, **env_kwargs: Any
) -> VecEnv:
    """An SB3 ``VecEnv`` of ``n_envs`` robots of ``env_id`` on one batched simulator.

    With ``monitor=True`` it is wrapped in ``VecMonitor`` (episode returns and lengths, and
    ``is_success`` for SB3's success-rate logging).
    """
    register_envs()
    vector_env = gym.make_vec(env_id, num_envs=n_envs, vectorization_mode="vector_entry_point", **env_kwargs)
    venv: VecEnv = CFRSB3VecEnv(vector_env)
    if seed is not None:
        venv.seed(seed)
    if monitor:
        venv = VecMonitor(venv, info_keywords=("is_success",))
    return venv
