"""What a task is: one :class:`TaskSpec`, everything the package knows about the task.

A task lives in its own folder, ``cfr_gym/tasks/<name>/``: its ``__init__`` defines the spec
(``TASK = TaskSpec(...)``), which names the task's code by import path (``"module:object"``) and
loads it on use, so the spec imports nothing from cfr-gym and every layer may read the registry
(:mod:`cfr_gym.tasks`). The benchmark, robustness, plots, docs generator, CLI choices, soak,
speed and the conformance tests loop over the registry and never name a task.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: a summary column: metric key, heading, scale applied to the mean, format
Column = tuple[str, str, float, str]


def load(target: str) -> Any:
    """The object ``"package.module:name"`` names (imported on first use)."""
    module, separator, name = target.partition(":")
    if not separator or not module or not name:
        raise ValueError(f"an import path must read 'module:name', got {target!r}")
    return getattr(importlib.import_module(module), name)


@dataclass(frozen=True)
class TaskSpec:
    """One task and everything the package knows about it.

    Attributes:
        name: short name used in scenario suites, tables and results ("parking", "path").
        title: heading of its tables.
        env_id: its Gymnasium id.
        goal_env_id: the goal-conditioned (HER) form's id, or None.
        module: the env module; ``<module>:<class>`` entry points below.
        env_class, vector_class: the single and native vector env classes.
        goal_env_class, goal_vector_class: the same for the goal-conditioned form.
        max_episode_steps: the registered time limit [steps at the default 20 Hz].
        metrics: ``module:function`` computing an episode's metrics from its record.
        columns: the benchmark summary's columns (every metric: the results folder's ``summary.md``).
        compact_columns: the metric keys, among ``columns``, of the table ``cfr-gym benchmark`` prints,
            in its order: those policies are compared on first.
        thesis_policies: the thesis's laws for this task (benchmark defaults, baseline names).
        render_policy: the policy ``cfr-gym render`` shows by default.
        soak_runs: what ``cfr-gym soak`` runs on it: (policy, env keyword arguments) pairs.
        info_keys: the task's own info keys and what each means, with its unit (the keys every
            task reports, the simulator's readings, are described in :mod:`cfr_gym.envs.docs`);
            the episode runner records these and the docs generator describes them.
        policies: the task's own reference policies, ``(name, "module:Class")`` pairs (policies
            the whole package shares live in :mod:`cfr_gym.baselines`).
        suites: the task's part of each scenario suite, ``(suite, "module:function")`` pairs; the
            function returns a list of :class:`cfr_gym.evaluation.scenarios.Scenario`.
        robustness_columns: the headline columns of ``cfr-gym robustness`` (default: the first two
            of ``columns``).
        episode_hook: ``module:function`` ``(scenario, env, policy_spec, policy) -> EpisodeHook``, what
            the benchmark adds to each episode of this task (a bound, a fair time limit, extra
            metrics); None: nothing.
        class_column: whether the benchmark's tables show each policy's motion class.
        score_title: heading of the benchmark's normalised-score section, when the task has a score.
        pareto: the panels of the review's Pareto plot, ``(x metric, y metric, x label, y label)`` each
            (per policy, the medians); none: no plot.
        speed_kwargs: env keyword arguments ``cfr-gym speed`` measures the task with.
        first_version: the lowest version its ids ever had (a family born later starts later).
    """

    name: str
    title: str
    env_id: str
    goal_env_id: str | None
    module: str
    env_class: str
    vector_class: str
    goal_env_class: str | None
    goal_vector_class: str | None
    max_episode_steps: int
    metrics: str
    columns: tuple[Column, ...]
    compact_columns: tuple[str, ...]
    thesis_policies: tuple[str, ...]
    render_policy: str
    soak_runs: tuple[tuple[str, tuple[tuple[str, Any], ...]], ...] = ()
    info_keys: tuple[tuple[str, str], ...] = ()
    policies: tuple[tuple[str, str], ...] = ()
    suites: tuple[tuple[str, str], ...] = ()
    robustness_columns: tuple[Column, ...] = ()
    episode_hook: str | None = None
    class_column: bool = False
    score_title: str | None = None
    pareto: tuple[tuple[str, str, str, str], ...] = ()
    speed_kwargs: tuple[tuple[str, Any], ...] = ()
    first_version: int = 0

    def __post_init__(self) -> None:
        keys = {column[0] for column in self.columns}
        missing = [key for key in self.compact_columns if key not in keys]
        if missing:
            raise ValueError(f"task {self.name!r}: compact_columns {missing} are not among its columns")

    @property
    def env_ids(self) -> tuple[str, ...]:
        """Its ids, the plain form first."""
        return (self.env_id,) if self.goal_env_id is None else (self.env_id, self.goal_env_id)

    def metrics_function(self) -> Callable[[Any], dict[str, float]]:
        """The function ``EpisodeRecord -> {metric: value}`` of this task."""
        return load(self.metrics)

    @property
    def headline_columns(self) -> tuple[Column, ...]:
        """The columns ``cfr-gym robustness`` shows: ``robustness_columns``, else the first two columns."""
        return self.robustness_columns or self.columns[:2]

    def suite_scenarios(self, suite: str) -> list[Any]:
        """The task's scenarios of ``suite`` (empty when the task has no part in it)."""
        return [scenario for name, target in self.suites if name == suite for scenario in load(target)()]

    def policy_classes(self) -> dict[str, Any]:
        """The task's own reference policies by name (their classes, imported now)."""
        return {name: load(target) for name, target in self.policies}

    def make_episode_hook(self, scenario: Any, env: Any, policy_spec: Any, policy: Any) -> Any:
        """The benchmark's per-episode hook for this task, or None when it has none."""
        return None if self.episode_hook is None else load(self.episode_hook)(scenario, env, policy_spec, policy)


#: what each version of the ids runs. The ids are versioned with the physics (Gymnasium's
#: convention: a change that changes results changes the version), so results published under one
#: id compare only with results under the same id. ``-v0`` served two physics, unversioned.
ID_VERSIONS: dict[int, str] = {
    0: "physics v1 (rolling wheels) and v2 (friction-limited contact)",
    1: "physics v3 (loaded wheels, holding brakes, contact slide as slip)",
}


def split_version(env_id: str) -> tuple[str, int | None]:
    """``("CFRParking", 1)`` from ``"CFRParking-v1"``; ``(env_id, None)`` without a version."""
    family, separator, version = env_id.rpartition("-v")
    return (family, int(version)) if separator and version.isdigit() else (env_id, None)
