"""docs/environments.md, generated from the env docstrings so the two never disagree.

    python -m cfr_gym.envs.docs > docs/environments.md

A test checks that the committed file equals what this prints. The info schema is read off
live envs (their reset and step infos), so a key an env reports without a description here
fails the generation.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

from cfr_gym.envs.env_base import REWARD_KEY_PREFIX
from cfr_gym.envs.parking import CFRParkingEnv
from cfr_gym.envs.path_follow import CFRPathFollowEnv

#: what each info key means, with its unit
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
    "start_pose": "the episode's start pose (x [m], y [m], phi [rad])",
    "goal_pose": "the goal pose (x [m], y [m], phi [rad])",
    "position_error": "true distance from O to the goal [m]",
    "heading_error": "true heading error, wrapped to [-pi, pi) [rad]",
    "speed": "true speed of O [m/s]",
    "odometry_error": "distance between the odometry and the true position [m]",
    "lateral_error": "true signed distance to the path point, positive left of the path [m]",
    "along_error": "arc length of the path point minus that of the reference point s_ref [m]",
    "s": "arc length of the true nearest path point [m]",
    "s_ref": "arc length of the reference point moving at s_des from s_start [m]",
    "path_length": "length of the episode's path [m] (the path itself: env.unwrapped.episode_path)",
    "s_start": "arc length the episode started at [m]",
    "s_des": "the episode's desired speed [m/s]",
}


def _describe(raw: Any) -> str:
    value = np.asarray(raw)
    shape = "scalar" if value.ndim == 0 and not isinstance(raw, np.ndarray) else f"array {value.shape}"
    return f"{value.dtype} {shape}"


def info_schema_markdown(env_id: str, env: Any) -> list[str]:
    """The info table of one env: every key its reset and step infos share, with type and meaning."""
    _, reset_info = env.reset(seed=0)
    step_info = env.step(np.zeros(env.action_space.shape, dtype=np.float32))[4]
    if set(reset_info) != set(step_info):
        raise AssertionError(f"{env_id}: reset and step infos differ: {sorted(set(reset_info) ^ set(step_info))}")
    terms = [k[len(REWARD_KEY_PREFIX) :] for k in step_info if k.startswith(REWARD_KEY_PREFIX)]
    rows = ["| key | type | meaning |", "|---|---|---|"]
    for key, value in step_info.items():
        if key.startswith(REWARD_KEY_PREFIX):
            continue
        if key not in INFO_DESCRIPTIONS:
            raise KeyError(f"{env_id} reports info[{key!r}], which INFO_DESCRIPTIONS does not describe")
        rows.append(f"| `{key}` | {_describe(value)} | {INFO_DESCRIPTIONS[key]} |")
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
``current_path(i)``).
"""


def environments_markdown() -> str:
    """The env docstrings as one markdown page (their ``##`` sections become ``###``), and the info schema."""
    parts = [
        "# The environments",
        "",
        "Generated from the env docstrings by `python -m cfr_gym.envs.docs`; `help(env.unwrapped)` shows the same.",
        "",
    ]
    for env_id, cls in (("CFRParking-v1", CFRParkingEnv), ("CFRPathFollow-v1", CFRPathFollowEnv)):
        doc = inspect.cleandoc(cls.__doc__ or "")
        summary, _, body = doc.partition("\n")
        parts += [f"## {env_id}", "", summary, ("\n" + body.strip()).replace("\n## ", "\n### "), ""]
    parts += [SCHEMA_INTRO]
    for env_id, cls in (("CFRParking-v1", CFRParkingEnv), ("CFRPathFollow-v1", CFRPathFollowEnv)):
        parts += info_schema_markdown(env_id, cls())
    return "\n".join(parts).rstrip() + "\n"


if __name__ == "__main__":
    print(environments_markdown(), end="")
