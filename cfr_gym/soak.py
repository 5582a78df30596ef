"""``cfr-gym soak``: long runs of random and baseline policies, watching for anything abnormal.

Runs, for each env (CFRParking-v0, CFRPathFollow-v0): a random policy and the thesis controller,
each on the native vector env (256 robots, autoresets included), for ``steps`` env-steps each. An
anomaly is a NaN or inf in an observation, reward or info entry, an observation outside its
space, or an exception. Reports throughput, the largest magnitudes seen and every anomaly.
"""

from __future__ import annotations

import math
import time
import traceback
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401

NUMERIC_INFO = ("true_pose", "odometry_pose", "deflection", "traction_usage", "wheel_voltages", "slip_distance")


@dataclass
class SoakResult:
    """One soak run.

    Attributes:
        name: what ran.
        steps: env-steps completed.
        seconds: wall time [s].
        episodes: episodes ended.
        max_abs_observation, max_abs_reward: largest magnitudes seen.
        max_abs_info: largest magnitude per numeric info entry.
        anomalies: descriptions (empty when all was well).
    """

    name: str
    steps: int = 0
    seconds: float = 0.0
    episodes: int = 0
    max_abs_observation: float = 0.0
    max_abs_reward: float = 0.0
    max_abs_info: dict[str, float] = field(default_factory=dict)
    anomalies: list[str] = field(default_factory=list)

    @property
    def rate(self) -> float:
        """env-steps/s."""
        return self.steps / self.seconds if self.seconds > 0 else math.nan


def _watch(result: SoakResult, obs: np.ndarray, reward: Any, info: dict[str, Any], space: gym.spaces.Box) -> None:
    obs = np.asarray(obs)
    reward = np.asarray(reward, dtype=np.float64)
    if not np.all(np.isfinite(obs)):
        result.anomalies.append(f"non-finite observation at step {result.steps}")
    elif np.any(obs < space.low) or np.any(obs > space.high):
        result.anomalies.append(f"observation outside its space at step {result.steps}")
    if not np.all(np.isfinite(reward)):
        result.anomalies.append(f"non-finite reward at step {result.steps}")
    result.max_abs_observation = max(result.max_abs_observation, float(np.max(np.abs(obs))))
    result.max_abs_reward = max(result.max_abs_reward, float(np.max(np.abs(reward))))
    for key in NUMERIC_INFO:
        if key in info:
            values = np.asarray(info[key], dtype=np.float64)
            if not np.all(np.isfinite(values)):
                result.anomalies.append(f"non-finite info[{key!r}] at step {result.steps}")
            result.max_abs_info[key] = max(result.max_abs_info.get(key, 0.0), float(np.max(np.abs(values))))


def soak(env_id: str, policy_name: str, steps: int, num_envs: int = 256, seed: int = 0, **kwargs: Any) -> SoakResult:
    """``policy_name`` ("random" or a baseline) on the native vector env, autoresets included."""
    from cfr_gym.baselines import POLICIES

    result = SoakResult(f"{env_id} vector env N={num_envs}, {policy_name}")
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
    space = envs.unwrapped.single_observation_space
    rng = np.random.default_rng(seed)
    started = time.perf_counter()
    try:
        policy = None if policy_name == "random" else POLICIES[policy_name](envs)
        obs, _ = envs.reset(seed=seed)
        fresh = np.ones(num_envs, dtype=bool)
        ended = np.zeros(num_envs, dtype=bool)
        while result.steps < steps:
            if policy is None:
                actions = rng.uniform(-1.0, 1.0, envs.action_space.shape).astype(np.float32)
            else:
                actions, _ = policy.predict(obs, episode_start=fresh)
            obs, reward, terminated, truncated, info = envs.step(actions)
            # NEXT_STEP autoreset: the sub-envs that ended last step were reset by this one
            fresh, ended = ended, terminated | truncated
            result.steps += num_envs
            result.episodes += int(np.count_nonzero(ended))
            _watch(result, obs, reward, info, space)
            if len(result.anomalies) > 20:
                break
    except Exception:  # an exception is an anomaly to report, not a crash of the soak
        result.anomalies.append(traceback.format_exc(limit=3))
    result.seconds = time.perf_counter() - started
    return result


def run_soak(steps: int, seed: int = 0) -> list[SoakResult]:
    """The whole soak: random actions and the thesis controllers, on both envs' vector envs."""
    from cfr_gym.tasks import TASKS

    return [
        soak(task.env_id, policy, steps, seed=seed, **dict(kwargs))
        for task in TASKS.values()
        for policy, kwargs in task.soak_runs
    ]


def soak_report(results: list[SoakResult]) -> dict[str, Any]:
    """The results as one JSON-able object."""
    return {
        "results": [{**asdict(r), "rate": r.rate} for r in results],
        "anomalies": sum(len(r.anomalies) for r in results),
    }


def format_soak(results: list[SoakResult]) -> str:
    """The results as a markdown table, then any anomalies."""
    lines = [
        "| run | env-steps | episodes | env-steps/s | max abs obs | max abs reward | anomalies |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for r in results:
        lines.append(
            f"| {r.name} | {r.steps:,} | {r.episodes:,} | {r.rate:,.0f} | {r.max_abs_observation:.3g} "
            f"| {r.max_abs_reward:.3g} | {len(r.anomalies)} |"
        )
    for r in results:
        lines += [f"- {r.name}: {a}" for a in r.anomalies]
    return "\n".join(lines)
