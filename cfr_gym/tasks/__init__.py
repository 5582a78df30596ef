"""The task registry: every task by name, read by registration, the benchmark, the CLI and the agents.

Each task is a folder, ``cfr_gym/tasks/<name>/``, whose ``__init__`` defines ``TASK`` (a
:class:`~cfr_gym.tasks.spec.TaskSpec`); the built-in tasks are listed by folder name in
:data:`BUILT_IN` (adding a task there is its one registration line). A task from outside the
package registers with :func:`cfr_gym.register_task` (its ids with Gymnasium and its row here).
This package imports nothing else from cfr-gym, so every layer may read it.
"""

from __future__ import annotations

import importlib

from cfr_gym.tasks.spec import ID_VERSIONS, Column, TaskSpec, load, split_version

#: the built-in tasks, by folder name, in table order
BUILT_IN = ("parking", "path", "trajectory")

#: every task by name, in table order
TASKS: dict[str, TaskSpec] = {}


def add_task(task: TaskSpec) -> TaskSpec:
    """Add ``task`` to the registry (its Gymnasium ids: :func:`cfr_gym.register_task`); returns it.

    A name or id already taken by another task raises ``ValueError``; adding the same spec again
    does nothing.
    """
    if not isinstance(task, TaskSpec):
        raise TypeError(f"task must be a cfr_gym.tasks.TaskSpec, got {type(task).__name__}")
    if TASKS.get(task.name) == task:
        return task
    if task.name in TASKS:
        raise ValueError(f"a task named {task.name!r} is already registered")
    taken = set(task.env_ids) & set(all_env_ids())
    if taken:
        raise ValueError(f"task {task.name!r}: ids {sorted(taken)} are already registered")
    TASKS[task.name] = task
    return task


def remove_task(name: str) -> None:
    """Take task ``name`` out of the registry (its Gymnasium ids stay; for tests of out-of-tree tasks)."""
    TASKS.pop(name, None)


def all_env_ids() -> tuple[str, ...]:
    """Every registered id, task by task."""
    return tuple(env_id for task in TASKS.values() for env_id in task.env_ids)


def current_env_id(env_id: str) -> str | None:
    """This release's id of ``env_id``'s family (``"CFRParking-v1"`` for ``"CFRParking-v0"``), else None."""
    family, _ = split_version(env_id)
    for known in all_env_ids():
        if split_version(known)[0] == family:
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
    version = split_version(env_id)[1]
    first = task_of(current).first_version
    if version is not None and version < first:
        return (
            f"there is no {env_id!r}: the {split_version(current)[0]} ids start at v{first} "
            f"({ID_VERSIONS.get(first, 'this physics')}); use {current!r}"
        )
    ran = ID_VERSIONS.get(version if version is not None else -1, "an unknown physics")
    now = ID_VERSIONS[split_version(current)[1] or 0]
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


for _name in BUILT_IN:
    add_task(importlib.import_module(f"cfr_gym.tasks.{_name}").TASK)

PARKING = TASKS["parking"]
PATH_FOLLOWING = TASKS["path"]

__all__ = [
    "BUILT_IN",
    "ID_VERSIONS",
    "PARKING",
    "PATH_FOLLOWING",
    "TASKS",
    "Column",
    "TaskSpec",
    "add_task",
    "all_env_ids",
    "current_env_id",
    "load",
    "older_id_message",
    "remove_task",
    "task_named",
    "task_of",
]
