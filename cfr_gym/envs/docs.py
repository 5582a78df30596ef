"""docs/environments.md, generated from the env docstrings so the two never disagree.

    python -m cfr_gym.envs.docs > docs/environments.md

A test checks that the committed file equals what this prints. The pages loop over the task registry
(:mod:`cfr_gym.tasks`): every registered task's env, in the registry's order. The info schema is
read off live envs (their reset and step infos), so a key an env reports without a description
(here for the keys every env reports, in its ``TaskSpec.info_keys`` for the task's own) fails the
generation.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from cfr_gym.envs.env_base import REWARD_KEY_PREFIX
from cfr_gym.tasks import TASKS, TaskSpec, load

#: what each info key every env reports means, with its unit (a task's own keys: ``TaskSpec.info_keys``)
INFO_DESCRIPTIONS: dict[str, str] = {
    "is_success": "the episode's success condition holds after this step (False at a reset)",
    "true_pose": "true pose of O: x [m], y [m], phi [rad] (unwrapped)",
    "odometry_pose": "pose of O integrated from encoder counts alone [m, m, rad]",
    "deflection": "true axle deflections relative to the chord (delta_f, delta_r) [rad]",
    "measured_speed": "speed of O measured from the sensed wheel speeds [m/s]",
    "measured_curvature": "curvature measured from the sensed wheel speeds [1/m]",
    "traction_usage": "peak traction demand of the step per wheel (LF, RF, LR, RR) / (mu N); 1 = friction limit",
    "cost": (
        "the step's safety cost: 1.0 when any wheel asked more than mu N during the step (traction_usage > 1), "
        "else 0.0; summed over an episode times step_seconds, the benchmark's above mu N [s] (see Cost)"
    ),
    "slip_distance": "contact sliding since the reset, the mean over the four wheels [m]",
    "chord_mismatch_distance": (
        "the kinematic frame's along-chord mismatch and stop losses since the reset: no force, not sliding [m]"
    ),
    "wheel_slip_velocity": "slip speed of each wheel's contact (LF, RF, LR, RR), body against wheel surface [m/s]",
    "wheel_slip_distance": "slip accumulated by each wheel's contact since the reset (LF, RF, LR, RR) [m]",
    "wheel_voltages": "motor voltages of the last tick (LF, RF, LR, RR) [V]",
    "time": "simulated time since the reset [s]",
}


def _describe(raw: Any) -> str:
    value = np.asarray(raw)
    shape = "scalar" if value.ndim == 0 and not isinstance(raw, np.ndarray) else f"array {value.shape}"
    return f"{value.dtype} {shape}"


def info_schema_markdown(env_id: str, env: Any, own: dict[str, str] | None = None) -> list[str]:
    """The info table of one env: every key its reset and step infos share, with type and meaning.

    ``own``: the task's own keys and meanings (``TaskSpec.info_keys``), beside :data:`INFO_DESCRIPTIONS`.
    """
    descriptions = {**INFO_DESCRIPTIONS, **(own or {})}
    _, reset_info = env.reset(seed=0)
    step_info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[4]
    if set(reset_info) != set(step_info):
        raise AssertionError(f"{env_id}: reset and step infos differ: {sorted(set(reset_info) ^ set(step_info))}")
    terms = [k[len(REWARD_KEY_PREFIX) :] for k in step_info if k.startswith(REWARD_KEY_PREFIX)]
    rows = ["| key | type | meaning |", "|---|---|---|"]
    for key, value in step_info.items():
        if key.startswith(REWARD_KEY_PREFIX):
            continue
        if key not in descriptions:
            raise KeyError(
                f"{env_id} reports info[{key!r}], which neither INFO_DESCRIPTIONS nor its task's info_keys describe"
            )
        rows.append(f"| `{key}` | {_describe(value)} | {descriptions[key]} |")
    first = REWARD_KEY_PREFIX + terms[0]
    rows.append(
        f"| `{REWARD_KEY_PREFIX}<term>` | {_describe(step_info[first])} | the weighted reward term, one key per term: "
        + ", ".join(f"`{t}`" for t in terms)
        + " (0 at a reset); they sum to the reward |"
    )
    return [f"### {env_id}", "", *rows, ""]


SCHEMA_INTRO = """\
## The info schema

Reset and step return one key set (the vector env's info has the same keys, each an ``(N, ...)``
array with Gymnasium's ``_key`` mask); every value is an ``np.float64`` scalar or a numpy array
(``is_success``: a 0-d bool array, which ``NumpyToTorch`` converts and Gymnasium's own vector envs
batch as bool, where an ``np.bool_`` scalar would fail and batch as objects), so TorchRL,
``NumpyToTorch`` and ``check_environments_match`` take them.
Episode facts (start pose, goal, path length, s_des) repeat in every step's info. Rich objects
stay on the env: ``env.unwrapped.episode_path`` (path following; the vector env's
``current_path(i)``), ``env.unwrapped.episode_reference`` (trajectory tracking;
``current_reference(i)``).
"""


def env_class(task: TaskSpec) -> Any:
    """The task's single env class."""
    return load(f"{task.module}:{task.env_class}")


def environments_markdown() -> str:
    """The env docstrings as one markdown page (their ``##`` sections become ``###``), and the info schema."""
    parts = [
        "# The environments",
        "",
        "Generated from the env docstrings by `python -m cfr_gym.envs.docs`; `help(env.unwrapped)` shows the same.",
        "",
    ]
    for task in TASKS.values():
        doc = inspect.cleandoc(env_class(task).__doc__ or "")
        summary, _, body = doc.partition("\n")
        parts += [f"## {task.env_id}", "", summary, ("\n" + body.strip()).replace("\n## ", "\n### "), ""]
    parts += [SCHEMA_INTRO]
    for task in TASKS.values():
        parts += info_schema_markdown(task.env_id, env_class(task)(), dict(task.info_keys))
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    print(environments_markdown(), end="")
