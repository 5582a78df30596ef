"""Registration of the environment ids with Gymnasium (called by ``import cfr_gym``)."""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from cfr_gym.tasks import TASKS


def register_envs() -> None:
    """Register every id of the task table (:mod:`cfr_gym.tasks`); idempotent."""
    for task in TASKS.values():
        forms = [(task.env_id, task.env_class, task.vector_class)]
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
