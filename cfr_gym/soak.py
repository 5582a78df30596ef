"""``cfr-gym soak``: long runs of random, baseline and adversarial policies, watching for anything abnormal.

For every registered id (``cfr_gym.tasks.all_env_ids()``) it runs, on the native vector env (256
robots, autoresets included), for ``steps`` env-steps each: a random policy, the task's thesis
controller (plain ids; each task spec's ``soak_runs``) and four adversarial policies that
drive the robot where no sensible policy goes:

* ``full_reverse``: full speed backwards, each sub-env at its own constant curvature;
* ``bang_bang_curvature``: full curvature switching sign every 1-8 steps, half the sub-envs
  forwards, half backwards;
* ``stop_and_go``: full speed forwards, stop, full speed backwards, stop, in blocks of 1-20 steps;
* ``opposed_wheels``: wheel mode, wheels commanded against each other at full set-point (left
  against right, front against rear, diagonals), in blocks of 1-50 steps.

Then each id's single env (``gym.make``, time limit included) runs each adversary for
``steps // 100`` steps. The adversaries run first, so a soak cut short has still driven every id
to the edges; the table prints row by row. An anomaly is a NaN or inf in an observation, reward or
info entry, an observation that ``observation_space.contains`` refuses (checked on every step,
Box and Dict spaces alike), or an exception. Reports throughput, the largest magnitudes seen and
every anomaly.
"""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401

NUMERIC_INFO = ("true_pose", "odometry_pose", "deflection", "traction_usage", "wheel_voltages", "slip_distance")
MAX_ANOMALIES = 20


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


# --------------------------------------------------------------------------- adversarial policies
#: an adversarial policy: (step count since the run began, number of sub-envs) -> actions (N, action_dim)
Adversary = Callable[[int, int], np.ndarray]


def full_reverse(t: int, n: int) -> np.ndarray:
    """Full speed backwards; sub-env ``i`` at its own constant curvature, from -c_max to +c_max."""
    curvature = np.linspace(-1.0, 1.0, n) if n > 1 else np.array([(t // 400) % 3 - 1.0])
    return np.column_stack([-np.ones(n), curvature])


def bang_bang_curvature(t: int, n: int) -> np.ndarray:
    """Full curvature switching sign every 1-8 steps; even sub-envs forwards, odd ones backwards."""
    index = np.arange(n) + (t // 400 if n == 1 else 0)
    period = 1 + index % 8
    curvature = np.where((t // period) % 2 == 0, 1.0, -1.0)
    speed = np.where(index % 2 == 0, 1.0, -1.0)
    return np.column_stack([speed, curvature])


def stop_and_go(t: int, n: int) -> np.ndarray:
    """Forwards at full speed, stop, backwards at full speed, stop, in blocks of 1-20 steps."""
    index = np.arange(n) + (t // 400 if n == 1 else 0)
    block = 1 + index % 20
    speed = np.array([1.0, 0.0, -1.0, 0.0])[(t // block) % 4]
    curvature = np.linspace(-1.0, 1.0, 7)[index % 7]
    return np.column_stack([speed, curvature])


#: wheel patterns (LF, RF, LR, RR): left against right, front against rear, the diagonals
_OPPOSED = np.array(
    [[1, -1, 1, -1], [-1, 1, -1, 1], [1, 1, -1, -1], [-1, -1, 1, 1], [1, -1, -1, 1], [-1, 1, 1, -1]], dtype=float
)


def opposed_wheels(t: int, n: int) -> np.ndarray:
    """Wheel mode: full set-points against each other, the pattern changing every 1-50 steps."""
    index = np.arange(n)
    block = 1 + index % 50
    return _OPPOSED[(index + t // block) % len(_OPPOSED)]


#: name -> (policy, env keyword arguments it needs)
ADVERSARIES: dict[str, tuple[Adversary, dict[str, Any]]] = {
    "full_reverse": (full_reverse, {}),
    "bang_bang_curvature": (bang_bang_curvature, {}),
    "stop_and_go": (stop_and_go, {}),
    "opposed_wheels": (opposed_wheels, {"action_mode": "wheels"}),
}


# --------------------------------------------------------------------------- watching
def _max_abs(obs: Any) -> float:
    if isinstance(obs, dict):
        return max(_max_abs(v) for v in obs.values())
    return float(np.max(np.abs(obs)))


def _finite(obs: Any) -> bool:
    if isinstance(obs, dict):
        return all(_finite(v) for v in obs.values())
    return bool(np.all(np.isfinite(obs)))


def _outside(obs: Any, space: gym.Space) -> str:
    """Where ``obs`` leaves ``space`` (for the report), e.g. ``"[3] = 2.51 not in [-2, 2]"``."""
    if isinstance(space, gym.spaces.Dict):
        return "; ".join(
            f"{key}: {_outside(obs[key], sub)}" for key, sub in space.spaces.items() if obs[key] not in sub
        )
    if not isinstance(space, gym.spaces.Box):
        return repr(obs)
    arr = np.asarray(obs)
    if arr.shape != space.shape or arr.dtype != space.dtype:
        return f"shape {arr.shape} dtype {arr.dtype}, space {space.shape} {space.dtype}"
    bad = np.flatnonzero((arr < space.low) | (arr > space.high))
    if bad.size == 0:
        return "refused by contains()"
    k = int(bad[0])
    return f"[{k}] = {float(arr.flat[k]):.6g} not in [{float(space.low.flat[k]):.6g}, {float(space.high.flat[k]):.6g}]"


def _watch(
    result: SoakResult, obs: Any, reward: Any, info: dict[str, Any], space: gym.Space, single: gym.Space
) -> None:
    """Check one step's output: ``space`` is the observation's (batched) space, ``single`` one robot's."""
    reward = np.asarray(reward, dtype=np.float64)
    if not _finite(obs):
        result.anomalies.append(f"non-finite observation at step {result.steps}")
    elif not space.contains(obs):
        rows = (
            [obs]
            if space is single
            else [{k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i] for i in range(len(reward))]
        )
        where = next((f"robot {i} {_outside(row, single)}" for i, row in enumerate(rows) if row not in single), "")
        result.anomalies.append(f"observation outside its space at step {result.steps}: {where}")
    if not np.all(np.isfinite(reward)):
        result.anomalies.append(f"non-finite reward at step {result.steps}")
    result.max_abs_observation = max(result.max_abs_observation, _max_abs(obs))
    result.max_abs_reward = max(result.max_abs_reward, float(np.max(np.abs(reward))))
    for key in NUMERIC_INFO:
        if key in info:
            values = np.asarray(info[key], dtype=np.float64)
            if not np.all(np.isfinite(values)):
                result.anomalies.append(f"non-finite info[{key!r}] at step {result.steps}")
            result.max_abs_info[key] = max(result.max_abs_info.get(key, 0.0), float(np.max(np.abs(values))))


# --------------------------------------------------------------------------- runs
def soak(env_id: str, policy_name: str, steps: int, num_envs: int = 256, seed: int = 0, **kwargs: Any) -> SoakResult:
    """``policy_name`` ("random", a baseline or an adversary) on the native vector env, autoresets included."""
    from cfr_gym.baselines import reference_policies

    adversary, needs = ADVERSARIES.get(policy_name, (None, {}))
    kwargs = {**kwargs, **needs}
    settings = "".join(f", {k}={v!r}" for k, v in kwargs.items())
    result = SoakResult(f"{env_id} vector env N={num_envs}{settings}, {policy_name}")
    started = time.perf_counter()
    try:
        envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
        space, single = envs.observation_space, envs.single_observation_space
        rng = np.random.default_rng(seed)
        policy = None if policy_name == "random" or adversary is not None else reference_policies()[policy_name](envs)
        obs, _ = envs.reset(seed=seed)
        fresh = np.ones(num_envs, dtype=bool)
        ended = np.zeros(num_envs, dtype=bool)
        t = 0
        while result.steps < steps:
            if adversary is not None:
                actions = adversary(t, num_envs).astype(np.float32)
            elif policy is None:
                actions = rng.uniform(-1.0, 1.0, envs.action_space.shape).astype(np.float32)
            else:
                actions, _ = policy.predict(obs, episode_start=fresh)
            obs, reward, terminated, truncated, info = envs.step(actions)
            t += 1
            # NEXT_STEP autoreset: the sub-envs that ended last step were reset by this one
            fresh, ended = ended, terminated | truncated
            result.steps += num_envs
            result.episodes += int(np.count_nonzero(ended))
            _watch(result, obs, reward, info, space, single)
            if len(result.anomalies) > MAX_ANOMALIES:
                break
    except Exception:  # an exception is an anomaly to report, not a crash of the soak
        result.anomalies.append(traceback.format_exc(limit=3))
    result.seconds = time.perf_counter() - started
    return result


def soak_single(env_id: str, steps: int, seed: int = 0, **kwargs: Any) -> list[SoakResult]:
    """The adversaries on ``env_id``'s single env (``gym.make``, time limit included), one run each."""
    results = []
    for name, (adversary, needs) in ADVERSARIES.items():
        settings = "".join(f", {k}={v!r}" for k, v in {**kwargs, **needs}.items())
        result = SoakResult(f"{env_id} single env{settings}, {name}")
        started = time.perf_counter()
        try:
            env = gym.make(env_id, **kwargs, **needs)
            obs, _ = env.reset(seed=seed)
            episode, t = 0, 0
            while result.steps < steps:
                obs, reward, terminated, truncated, info = env.step(adversary(t, 1)[0].astype(np.float32))
                t += 1
                result.steps += 1
                _watch(result, obs, reward, info, env.observation_space, env.observation_space)
                if terminated or truncated:
                    episode += 1
                    result.episodes += 1
                    obs, _ = env.reset(seed=seed + episode)
                if len(result.anomalies) > MAX_ANOMALIES:
                    break
            env.close()
        except Exception:
            result.anomalies.append(traceback.format_exc(limit=3))
        result.seconds = time.perf_counter() - started
        results.append(result)
    return results


def soak_plan(steps: int) -> list[tuple[str, str, int, dict[str, Any]]]:
    """What the whole soak runs: ``(env id, policy or "single", steps, env keyword arguments)``.

    Every registered id gets the adversaries and the random policy (with the keyword arguments of
    its task's random soak run, e.g. ``path="random"``), its plain id the task's baseline runs, and
    its single env the adversaries for ``steps // 100`` steps. The adversaries come first, id by id,
    so a soak cut short has still driven every id to the edges.
    """
    from cfr_gym.tasks import all_env_ids, task_of

    def random_kwargs(env_id: str) -> dict[str, Any]:
        return dict(dict(task_of(env_id).soak_runs).get("random", ()))

    ids = all_env_ids()
    plan = [(env_id, name, steps, random_kwargs(env_id)) for name in ADVERSARIES for env_id in ids]
    plan += [(env_id, "single", max(1, steps // 100), random_kwargs(env_id)) for env_id in ids]
    plan += [(env_id, "random", steps, random_kwargs(env_id)) for env_id in ids]
    for env_id in ids:
        task = task_of(env_id)
        if env_id == task.env_id:
            plan += [(env_id, policy, steps, dict(kwargs)) for policy, kwargs in task.soak_runs if policy != "random"]
    return plan


def run_soak(steps: int, seed: int = 0, on_result: Callable[[SoakResult], None] | None = None) -> list[SoakResult]:
    """The whole soak (see :func:`soak_plan`); ``on_result`` sees each result as it is done."""
    results: list[SoakResult] = []
    for env_id, policy, n, kwargs in soak_plan(steps):
        done = (
            soak_single(env_id, n, seed=seed, **kwargs)
            if policy == "single"
            else [soak(env_id, policy, n, seed=seed, **kwargs)]
        )
        for result in done:
            if on_result is not None:
                on_result(result)
        results += done
    return results


def soak_report(results: list[SoakResult]) -> dict[str, Any]:
    """The results as one JSON-able object."""
    return {
        "results": [{**asdict(r), "rate": r.rate} for r in results],
        "anomalies": sum(len(r.anomalies) for r in results),
    }


SOAK_HEADER = (
    "| run | env-steps | episodes | env-steps/s | max abs obs | max abs reward | anomalies |\n"
    "|---|---:|---:|---:|---:|---:|---:|"
)


def soak_row(r: SoakResult) -> str:
    """One result as a row of the soak table (under :data:`SOAK_HEADER`)."""
    return (
        f"| {r.name} | {r.steps:,} | {r.episodes:,} | {r.rate:,.0f} | {r.max_abs_observation:.3g} "
        f"| {r.max_abs_reward:.3g} | {len(r.anomalies)} |"
    )


def soak_anomalies(results: list[SoakResult]) -> list[str]:
    """Every anomaly, one line each, named by its run."""
    return [f"- {r.name}: {a}" for r in results for a in r.anomalies]
