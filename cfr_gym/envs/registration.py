"""Registration of the environment ids with Gymnasium (called by ``import cfr_gym``)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from cfr_gym.tasks import TASKS, TaskSpec, add_task


def register_task_envs(task: TaskSpec) -> None:
    """Register ``task``'s ids (plain and goal-conditioned) with Gymnasium; ids already there are kept."""
    forms: list[tuple[str, str | None, str | None]] = [(task.env_id, task.env_class, task.vector_class)]
    if task.goal_env_id is not None:
        forms.append((task.goal_env_id, task.goal_env_class, task.goal_vector_class))
    for env_id, single, vector in forms:
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=f"{task.module}:{single}",
            vector_entry_point=f"{task.module}:{vector}",
            max_episode_steps=task.max_episode_steps,
        )


def register_envs() -> None:
    """Register every id of the task registry (:mod:`cfr_gym.tasks`); idempotent."""
    for task in TASKS.values():
        register_task_envs(task)


def register_task(task: TaskSpec) -> TaskSpec:
    """Add a task from outside the package: its row in the registry and its ids with Gymnasium.

    From then on the benchmark, ``evaluate``, ``soak``, ``speed``, the docs generator and the
    checks over every id take it as they take the built-in tasks (docs/architecture.md, "Add a
    task"). A name or id already taken raises ``ValueError``.
    """
    add_task(task)
    register_task_envs(task)
    return task
