"""One episode runner for every controller: an SB3 model, a baseline, or a user's own object.

Anything with SB3's ``predict(observation, state=None, episode_start=None, deterministic=True)``
runs here. Policies that take the reset ``info`` (the reference policies: a path, the start) get
it through ``reset(info)`` when they have that method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from cfr_gym.paths import Path
from cfr_gym.tasks import TASKS

FloatArray = NDArray[np.float64]


class Policy(Protocol):
    """What the runner needs of a controller (SB3's protocol)."""

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[np.ndarray, Any]: ...


#: the per-step info entries every task reports that an episode records (the simulator's readings)
COMMON_RECORDED = (
    "true_pose", "odometry_pose", "deflection", "measured_speed", "measured_curvature", "traction_usage",
    "slip_distance", "chord_mismatch_distance", "wheel_voltages", "time", "cost",
)  # fmt: skip


def recorded_keys() -> tuple[str, ...]:
    """The info entries an episode records when its env reports them: the common readings and every
    registered task's own keys (``TaskSpec.info_keys``)."""
    own = (key for task in TASKS.values() for key, _ in task.info_keys)
    return tuple(dict.fromkeys((*COMMON_RECORDED, *own)))


@dataclass
class EpisodeRecord:
    """Everything one episode produced, one row per step (the reset is row 0 where it applies).

    Attributes:
        actions: ``(T, A)`` actions sent.
        rewards: ``(T,)``.
        observations: ``(T + 1, D)`` observations, the reset's first (of a ``Dict`` observation, its
            ``"observation"`` entry).
        info: per-step arrays of the :func:`recorded_keys` info entries the env reported (``T + 1`` rows).
        reset_info: the reset info.
        path: the episode's path (``env.unwrapped.episode_path``) for path following, else None.
        terminated, truncated, success: how the episode ended.
        step_seconds: [s] per step.
    """

    actions: FloatArray
    rewards: FloatArray
    observations: FloatArray
    info: dict[str, FloatArray]
    reset_info: dict[str, Any]
    terminated: bool
    truncated: bool
    success: bool
    step_seconds: float
    final_info: dict[str, Any] = field(default_factory=dict)
    path: Path | None = None

    @property
    def steps(self) -> int:
        """Number of steps."""
        return int(self.actions.shape[0])

    @property
    def duration(self) -> float:
        """[s] episode length."""
        return self.steps * self.step_seconds


class _Rows:
    """Rows of one shape appended into a float64 array that doubles when full.

    An episode's recording then costs its numbers (8 bytes each, at most twice over while it
    grows), not a Python object per entry per step: a long episode at a high control rate fits.
    """

    def __init__(self) -> None:
        self.data: FloatArray | None = None
        self.count = 0

    def append(self, value: Any) -> None:
        row = np.asarray(value, dtype=np.float64)
        if self.data is None:
            self.data = np.empty((64, *row.shape))
        elif self.count == self.data.shape[0]:
            grown = np.empty((2 * self.count, *self.data.shape[1:]))
            grown[: self.count] = self.data
            self.data = grown
        self.data[self.count] = row  # a row of another shape raises, as np.array of the rows would
        self.count += 1

    def array(self) -> FloatArray:
        """The rows as one array (``(0,)`` when there are none)."""
        return np.array([]) if self.data is None else self.data[: self.count]


def _observation_row(obs: Any) -> FloatArray:
    """A Box observation, or a goal-conditioned Dict observation's ``"observation"`` entry."""
    return np.asarray(obs["observation"] if isinstance(obs, dict) else obs, dtype=np.float64)


def run_episode(
    env: gym.Env,
    policy: Policy,
    seed: int | None = None,
    options: dict[str, Any] | None = None,
    max_steps: int | None = None,
    deterministic: bool = True,
) -> EpisodeRecord:
    """Run one episode of ``policy`` on ``env`` and record it.

    Args:
        env: a Gymnasium env (time limit from its registration, or ``max_steps``).
        policy: anything with SB3's ``predict``.
        seed: reset seed.
        options: reset options (e.g. ``{"start_pose": [x, y, phi]}``).
        max_steps: stop after this many steps even if the env has not (then ``truncated``).
        deterministic: passed to ``predict``.
    """
    obs, info = env.reset(seed=seed, options=options)
    reset_info = dict(info)
    path = getattr(env.unwrapped, "episode_path", None)
    if hasattr(policy, "reset"):
        policy.reset(info)
    observations, actions, rewards = _Rows(), _Rows(), _Rows()
    observations.append(_observation_row(obs))
    rows = {k: _Rows() for k in recorded_keys() if k in info}
    for key, values in rows.items():
        values.append(info[key])
    terminated = truncated = False
    episode_start = np.ones(1, dtype=bool)
    state = None  # a recurrent policy's state (SB3's RecurrentPPO returns it), handed back at every step
    step = 0
    while not (terminated or truncated):
        action, state = policy.predict(obs, state=state, episode_start=episode_start, deterministic=deterministic)
        episode_start = np.zeros(1, dtype=bool)
        obs, reward, terminated, truncated, info = env.step(action)
        observations.append(_observation_row(obs))
        actions.append(action)
        rewards.append(float(reward))
        for key, values in rows.items():
            values.append(info[key])
        step += 1
        if max_steps is not None and step >= max_steps and not terminated:
            truncated = True
    return EpisodeRecord(
        actions=actions.array(),
        rewards=rewards.array(),
        observations=observations.array(),
        info={k: v.array() for k, v in rows.items()},
        reset_info=reset_info,
        terminated=bool(terminated),
        truncated=bool(truncated),
        success=bool(info.get("is_success", False)),
        step_seconds=float(cast(Any, env.unwrapped).step_seconds),  # a cfr-gym env's
        final_info=info,
        path=path,
    )
