"""The table of tasks: one row per task, read by registration, the benchmark, the CLI and the agents.

Adding a task is its env module (``cfr_gym/envs/<task>.py``: the task object, the single and
vector env classes) plus one :class:`TaskSpec` row here. This module imports nothing from
cfr-gym, so every layer may read it; what lives in higher layers (the metrics function) is named
by its import path and loaded on use.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

#: a summary column: metric key, heading, scale applied to the mean, format
Column = tuple[str, str, float, str]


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

    @property
    def env_ids(self) -> tuple[str, ...]:
        """Its ids, the plain form first."""
        return (self.env_id,) if self.goal_env_id is None else (self.env_id, self.goal_env_id)

    def metrics_function(self) -> Callable[[Any], dict[str, float]]:
        """The function ``EpisodeRecord -> {metric: value}`` of this task."""
        module, _, function = self.metrics.partition(":")
        return getattr(importlib.import_module(module), function)  # type: ignore[no-any-return]


PARKING = TaskSpec(
    name="parking",
    title="Parking",
    env_id="CFRParking-v1",
    goal_env_id="CFRParkingGoal-v1",
    module="cfr_gym.envs.parking",
    env_class="CFRParkingEnv",
    vector_class="CFRParkingVectorEnv",
    goal_env_class="CFRParkingGoalEnv",
    goal_vector_class="CFRParkingGoalVectorEnv",
    max_episode_steps=1200,  # 60 s at the default 20 Hz
    metrics="cfr_gym.evaluation.metrics:parking_metrics",
    columns=(
        ("success", "success rate", 1.0, "{:.2f}"),
        ("final_position_error", "final error [cm]", 100.0, "{:.2f}"),
        ("final_heading_error", "final heading [deg]", 180.0 / math.pi, "{:.1f}"),
        ("time_to_success", "time to goal [s]", 1.0, "{:.1f}"),
        ("path_length", "path [m]", 1.0, "{:.2f}"),
        ("reversals", "reversals", 1.0, "{:.1f}"),
        ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
        # against the bound of the policy's motion class (cfr_gym.evaluation.fair)
        ("time_ratio", "time / bound", 1.0, "{:.2f}"),
        ("length_ratio", "path / bound", 1.0, "{:.2f}"),
        ("score", "score", 1.0, "{:.2f}"),
        ("slip_distance", "contact slide [mm]", 1000.0, "{:.1f}"),
        ("time_above_friction", "above mu N [s]", 1.0, "{:.1f}"),
        ("longest_above_friction", "longest [s]", 1.0, "{:.1f}"),
        ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
    ),
    compact_columns=("success", "final_position_error", "time_ratio", "time_above_friction", "score"),
    thesis_policies=("indiveri", "signed_polar_parking"),
    render_policy="indiveri",
    soak_runs=(("random", ()), ("indiveri", ())),
)

PATH_FOLLOWING = TaskSpec(
    name="path",
    title="Path following",
    env_id="CFRPathFollow-v1",
    goal_env_id=None,
    module="cfr_gym.envs.path_follow",
    env_class="CFRPathFollowEnv",
    vector_class="CFRPathFollowVectorEnv",
    goal_env_class=None,
    goal_vector_class=None,
    max_episode_steps=2400,  # 120 s at the default 20 Hz; the env also truncates on its own time budget
    metrics="cfr_gym.evaluation.metrics:path_metrics",
    columns=(
        ("success", "completed", 1.0, "{:.2f}"),
        ("rms_cross_track", "RMS cross-track [mm]", 1000.0, "{:.2f}"),
        ("max_cross_track", "max [mm]", 1000.0, "{:.2f}"),
        ("cvar90_cross_track", "CVaR90 [mm]", 1000.0, "{:.2f}"),
        ("time_to_converge", "converge [s]", 1.0, "{:.1f}"),
        ("speed_tracking_error", "speed error [m/s]", 1.0, "{:.3f}"),
        ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
        ("slip_distance", "contact slide [mm]", 1000.0, "{:.1f}"),
        ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
    ),
    compact_columns=("success", "rms_cross_track", "max_cross_track", "slip_distance"),
    thesis_policies=("signed_polar",),
    render_policy="signed_polar",
    soak_runs=(("random", (("path", "random"),)), ("signed_polar", (("path", "circle"),))),
)

#: every task by name, in table order
TASKS: dict[str, TaskSpec] = {task.name: task for task in (PARKING, PATH_FOLLOWING)}


def all_env_ids() -> tuple[str, ...]:
    """Every registered id, task by task."""
    return tuple(env_id for task in TASKS.values() for env_id in task.env_ids)


#: what each version of the ids runs. The ids are versioned with the physics (Gymnasium's
#: convention: a change that changes results changes the version), so results published under one
#: id compare only with results under the same id. ``-v0`` served two physics, unversioned.
ID_VERSIONS: dict[int, str] = {
    0: "physics v1 (rolling wheels) and v2 (friction-limited contact)",
    1: "physics v3 (loaded wheels, holding brakes, contact slide as slip)",
}


def _split_version(env_id: str) -> tuple[str, int | None]:
    """``("CFRParking", 1)`` from ``"CFRParking-v1"``; ``(env_id, None)`` without a version."""
    family, separator, version = env_id.rpartition("-v")
    return (family, int(version)) if separator and version.isdigit() else (env_id, None)


def current_env_id(env_id: str) -> str | None:
    """This release's id of ``env_id``'s family (``"CFRParking-v1"`` for ``"CFRParking-v0"``), else None."""
    family, _ = _split_version(env_id)
    for known in all_env_ids():
        if _split_version(known)[0] == family:
            return known
    return None


def task_of(env_id: str, *, older_versions: bool = False) -> TaskSpec:
    """The task of ``env_id`` (plain or goal-conditioned).

    An older version of an id (``CFRParking-v0``) raises ``ValueError`` naming this release's id and
    what each ran, unless ``older_versions`` (a trained policy's record of the id it was trained on);
    an unknown id raises ``ValueError`` listing the known.
    """
    for task in TASKS.values():
        if env_id in task.env_ids:
            return task
    current = current_env_id(env_id)
    if current is not None:
        if older_versions:
            return task_of(current)
        raise ValueError(older_id_message(env_id, current))
    raise ValueError(f"unknown env id {env_id!r}; cfr-gym's ids are {list(all_env_ids())}")


def older_id_message(env_id: str, current: str) -> str:
    """Why ``env_id`` is refused and which id replaces it."""
    version = _split_version(env_id)[1]
    ran = ID_VERSIONS.get(version if version is not None else -1, "an unknown physics")
    now = ID_VERSIONS[_split_version(current)[1] or 0]
    return (
        f"{env_id!r} is an older version of {current!r}: {env_id} ran {ran}, {current} runs {now}; "
        f"results under the two ids are not comparable (see CHANGELOG.md); use {current!r}"
    )


def task_named(name: str) -> TaskSpec:
    """The task called ``name``; an unknown name raises ``ValueError`` listing the known."""
    try:
        return TASKS[name]
    except KeyError:
        raise ValueError(f"unknown task {name!r}; tasks: {list(TASKS)}") from None
