"""The benchmark's jobs: one (scenario, policy) pair each, planned and checked first, run one episode each.

:func:`plan_jobs` builds every scenario's env and every policy against every env it will meet
before any episode runs; :func:`run_job` runs one job's episode, the very function every backend
runs (this process, the process pool of :mod:`cfr_gym.evaluation.benchmark_backends`, Ray tasks of
:mod:`cfr_gym.evaluation.ray_backend`). Nothing here names a task: what a task adds to its episodes
(a bound, a fair time limit, extra metrics) comes from its spec's episode hook
(:attr:`cfr_gym.tasks.TaskSpec.episode_hook`, :mod:`cfr_gym.evaluation.episode_hook`).
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from cfr_gym.evaluation.episode_hook import EpisodeHook
from cfr_gym.evaluation.fair import UNLIMITED_STEPS
from cfr_gym.evaluation.policies import PolicySpec
from cfr_gym.evaluation.runner import run_episode
from cfr_gym.evaluation.scenarios import Scenario
from cfr_gym.tasks import BUILT_IN, TASKS, TaskSpec, task_named

#: the most true (x, y) points of an episode's trajectory kept for the plots
TRAJECTORY_POINTS = 400
#: the physics engines a benchmark can run on (``SimConfig.engine``)
ENGINES = ("fast", "mujoco")


@dataclass(frozen=True)
class Job:
    """One episode to run: a scenario and a policy."""

    scenario: Scenario
    policy: PolicySpec

    def key(self) -> dict[str, Any]:
        """What identifies the job in ``episodes.jsonl`` (``--resume`` matches it)."""
        return {
            "scenario": self.scenario.to_dict(),
            "policy": {"label": self.policy.label, "kind": self.policy.kind, "target": self.policy.target},
        }


def user_tasks() -> tuple[TaskSpec, ...]:
    """The tasks registered in this process beyond the built-in ones (``cfr_gym.register_task``).

    A worker process (the pool's, a Ray task's) starts with the built-in tasks only: the backends hand it
    these, and it registers them (:func:`register_tasks`) before running their jobs. Their code must be
    importable there (the spawned workers inherit this process's ``sys.path``).
    """
    return tuple(spec for name, spec in TASKS.items() if name not in BUILT_IN)


def register_tasks(specs: Iterable[TaskSpec]) -> None:
    """Register each of ``specs`` (its registry row and its Gymnasium ids) where it is not yet."""
    from cfr_gym.envs.registration import register_task

    for spec in specs:
        register_task(spec)


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, so it serialises as strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, np.floating | np.integer):
        return strict_json(value.item())
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``value`` (NaN and infinities as null)."""
    return json.dumps(strict_json(value), allow_nan=False, **kwargs)


def with_engine(scenarios: list[Scenario], engine: str) -> list[Scenario]:
    """``scenarios`` as they run on ``engine``: for ``"mujoco"`` each env gets ``sim_config`` with
    ``engine="mujoco"`` (added to a ``sim_config`` dict the scenario gives); ``"fast"`` leaves them as they are."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "fast":
        return list(scenarios)
    out = []
    for scenario in scenarios:
        given = scenario.env_kwargs.get("sim_config") or {}
        if not isinstance(given, dict):
            raise ValueError(
                f"scenario {scenario.name!r}: env_kwargs['sim_config'] must be a dict to run on engine {engine!r}, "
                f"got {type(given).__name__}"
            )
        kwargs = {**scenario.env_kwargs, "sim_config": {**given, "engine": engine}}
        out.append(Scenario(scenario.name, scenario.env, kwargs, scenario.start_pose, scenario.max_seconds,
                            scenario.seed))  # fmt: skip
    return out


def _make_env(scenario: Scenario, goal_conditioned: bool = False) -> Any:
    """The scenario's env (its goal-conditioned form for a goal-conditioned policy; None if the task has
    none), without a time limit of its own: :func:`time_limit_steps` sets the episode's."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    env_id = task_named(scenario.task).goal_env_id if goal_conditioned else scenario.env
    if env_id is None:
        return None
    return gym.make(env_id, max_episode_steps=UNLIMITED_STEPS, **scenario.env_kwargs)


def time_limit_steps(scenario: Scenario, step_seconds: float, hook: EpisodeHook | None = None) -> int:
    """The episode's step limit: the scenario's ``max_seconds`` when it gives one (it wins over everything),
    else the limit the task's episode hook sets (``time_limit_seconds``: the fair limit of the policy's
    class, :mod:`cfr_gym.evaluation.fair`), else the task's registered limit."""
    if scenario.max_seconds is not None:
        return math.ceil(scenario.max_seconds / step_seconds)
    limit = None if hook is None else hook.time_limit_seconds
    if limit is not None:
        return math.ceil(limit / step_seconds)
    return task_named(scenario.task).max_episode_steps


def _reset_options(scenario: Scenario) -> dict[str, Any] | None:
    return {"start_pose": list(scenario.start_pose)} if scenario.start_pose is not None else None


def _same_layout(space: Any, env_space: Any) -> bool:
    """Whether a policy's observation space has the env's layout (Box: shape; Dict: keys and shapes)."""
    spaces, env_spaces = getattr(space, "spaces", None), getattr(env_space, "spaces", None)
    if spaces is None or env_spaces is None:
        return spaces is None and env_spaces is None and tuple(space.shape) == tuple(env_space.shape)
    return set(spaces) == set(env_spaces) and all(spaces[k].shape == env_spaces[k].shape for k in spaces)


def _fits(policy: Any, env: Any) -> bool:
    space = getattr(policy, "observation_space", None)
    return space is None or _same_layout(space, env.observation_space)


def solve_time_of(policy: Any) -> dict[str, float]:
    """A policy's median and longest solve time per step [ms] when it records them (``solve_seconds``, the MPC)."""
    seconds = getattr(policy, "solve_seconds", None)
    if not seconds:
        return {}
    return {"solve_ms": 1000.0 * float(np.median(seconds)), "solve_ms_max": 1000.0 * float(np.max(seconds))}


def run_job(job: Job) -> dict[str, Any] | None:
    """One episode of one policy on one scenario; None if the policy does not fit the env.

    The episode's line: ``scenario``, ``task``, ``policy``, ``metrics`` (the task's, then its episode
    hook's, then the policy's solve time), ``steps``, ``wall_seconds``, ``trajectory``, then
    ``path_xy`` / ``goal_pose`` / ``seed_run`` where they apply, then the hook's ``extra``.
    """
    scenario = job.scenario
    task = task_named(scenario.task)
    env = _make_env(scenario, job.policy.goal_conditioned)
    if env is None:
        return None
    policy = job.policy.build(env)
    if not _fits(policy, env):
        return None
    started = time.perf_counter()
    hook: EpisodeHook | None = task.make_episode_hook(scenario, env, job.policy, policy)
    steps = time_limit_steps(scenario, env.unwrapped.step_seconds, hook)
    record = run_episode(env, policy, seed=scenario.seed, options=_reset_options(scenario), max_steps=steps)
    metrics = task.metrics_function()(record)
    if hook is not None:
        metrics.update(hook.metrics(record, metrics))
    metrics.update(solve_time_of(policy))
    pose = record.info["true_pose"]
    keep = np.linspace(0, pose.shape[0] - 1, min(TRAJECTORY_POINTS, pose.shape[0])).astype(int)
    extra: dict[str, Any] = {}
    if record.path is not None:
        path = record.path
        extra["path_xy"] = np.column_stack([path.x, path.y])[:: max(1, path.x.size // 400)].tolist()
    if "goal_pose" in record.reset_info:
        extra["goal_pose"] = [float(v) for v in record.reset_info["goal_pose"]]
    if job.policy.seed_run is not None:
        extra["seed_run"] = job.policy.seed_run  # one training seed of a shipped agent pooled under its label
    return {
        "scenario": scenario.name,
        "task": scenario.task,
        "policy": job.policy.label,
        "metrics": metrics,
        "steps": record.steps,
        "wall_seconds": time.perf_counter() - started,
        "trajectory": pose[keep, :2].tolist(),
        **extra,
        **({} if hook is None else hook.extra),
    }


def plan_jobs(scenarios: list[Scenario], policies: list[PolicySpec]) -> list[Job]:
    """Every (scenario, policy) pair that fits, checked before any episode runs.

    Each scenario's env is built with its ``env_kwargs`` and reset with its seed and start, and
    every policy is built against every env it will meet; anything refused raises ``ValueError``
    naming the scenario or policy. An SB3 model whose observation space differs from a
    scenario's is left out of that scenario (as a parking policy is left out of a path scenario).
    An empty plan raises ``ValueError``.
    """
    if not scenarios:
        raise ValueError("no scenarios to run")
    if not policies:
        raise ValueError("no policies to run")
    jobs = []
    built: dict[tuple[str, str, str], bool] = {}
    for scenario in scenarios:
        wanted = [p for p in policies if scenario.task in p.tasks]
        if not wanted:
            continue
        try:
            env = _make_env(scenario)
            env.reset(seed=scenario.seed, options=_reset_options(scenario))
        except Exception as exc:  # any refusal of the env or its start names the scenario
            raise ValueError(
                f"scenario {scenario.name!r} ({scenario.env}, env_kwargs {scenario.env_kwargs}): {exc}"
            ) from exc
        env_key = dumps([scenario.env, scenario.env_kwargs], sort_keys=True)
        for spec in wanted:
            key = (spec.label, spec.target, env_key)
            if key not in built:
                try:
                    policy_env = _make_env(scenario, True) if spec.goal_conditioned else env
                    built[key] = policy_env is not None and _fits(spec.build(policy_env), policy_env)
                except Exception as exc:  # a policy that cannot serve this env
                    raise ValueError(f"policy {spec.label!r} on scenario {scenario.name!r}: {exc}") from exc
            if built[key]:
                jobs.append(Job(scenario, spec))
        env.close()
    if not jobs:
        names = sorted({p.label for p in policies})
        tasks = sorted({s.task for s in scenarios})
        raise ValueError(f"no episode to run: policies {names} fit none of the scenarios (tasks {tasks})")
    return jobs
