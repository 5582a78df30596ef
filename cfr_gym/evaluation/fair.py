"""What makes the parking comparison fair: motion classes, the bound of each class, the fair time limit.

* A policy's **motion class** is what its action set permits: ``"forward"`` (u >= 0, cusp-free:
  the thesis's condition 2) or ``"reversing"``. The reference policies declare theirs
  (``cfr_gym.baselines.MOTION_CLASS``); any other policy is forward when its action space has
  ``low[0] >= 0`` (e.g. trained on ``CFRParking-v1(forward_only=True)``), else reversing.
* Each episode is compared with the bound of its class (:mod:`cfr_gym.paths.bounded_curvature`):
  ``time_ratio = time to goal / minimum time``, ``length_ratio = path length / shortest length``,
  ``score = minimum time / time to goal`` (0 on failure, see :mod:`cfr_gym.evaluation.statistics`).
* Beside the bound, the scenario's **achievable limit** (:mod:`cfr_gym.evaluation.achievable`): a
  locally optimal time with the robot's speed, acceleration and bending-rate limits, from rest to
  rest; ``time_over_achievable = time to goal / achievable time``. It is a reference, not a bound.
* The episode runs to the fair time limit of the scenario for its class, not a fixed 60 s.
* Friction: ``time_above_friction`` [s] is the time any wheel asked more than mu N (traction
  usage > 1), ``longest_above_friction`` [s] its longest unbroken stretch. The envs report the
  same per step as ``info["cost"]`` (:func:`cfr_gym.envs.env_base.traction_cost`): the episode's
  summed cost times the step length is ``time_above_friction``, so the benchmark has no separate
  cost column.

The benchmark reaches all of this through the parking task's episode hook,
:func:`parking_episode_hook` (the spec's ``episode_hook``; :mod:`cfr_gym.evaluation.episode_hook`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from cfr_gym.envs.env_base import traction_cost
from cfr_gym.evaluation.episode_hook import EpisodeHook
from cfr_gym.evaluation.runner import EpisodeRecord
from cfr_gym.evaluation.statistics import normalised_score
from cfr_gym.paths.bounded_curvature import ParkingBound, env_parking_bound

#: no time limit of the env's own: the benchmark passes the fair limit to the runner instead
UNLIMITED_STEPS = 10**7


def motion_class_of(spec: Any, policy: Any = None, env: Any = None) -> str:
    """ "forward" or "reversing" for a benchmark policy spec (see the module docstring)."""
    if getattr(spec, "kind", None) == "baseline":
        from cfr_gym.baselines import MOTION_CLASS

        if spec.target in MOTION_CLASS:
            return MOTION_CLASS[spec.target]
    space = getattr(policy, "action_space", None)
    if space is None and env is not None:
        space = env.action_space
    low = getattr(space, "low", None)
    return "forward" if low is not None and float(np.asarray(low).reshape(-1)[0]) >= 0.0 else "reversing"


def parking_bound_of(scenario: Any, env: Any, motion_class: str) -> ParkingBound | None:
    """The bound of a parking scenario with a fixed start (None for a random start, or without OMPL)."""
    if scenario.start_pose is None:
        return None
    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    try:
        return env_parking_bound(env, scenario.start_pose, goal, motion_class)
    except ImportError:  # the optional extra [plan] is not installed: no ratio-to-bound columns
        return None


def _longest_run(mask: np.ndarray) -> int:
    best = run = 0
    for flag in mask:
        run = run + 1 if flag else 0
        best = max(best, run)
    return best


def friction_metrics(record: EpisodeRecord) -> dict[str, float]:
    """``time_above_friction`` and ``longest_above_friction`` [s] of an episode."""
    usage = record.info["traction_usage"][1:]
    above = traction_cost(usage) > 0.0 if usage.size else np.zeros(0, dtype=bool)
    return {
        "time_above_friction": float(np.count_nonzero(above) * record.step_seconds),
        "longest_above_friction": float(_longest_run(above) * record.step_seconds),
    }


def start_in_success_region(env: Any, start: Any, goal: Any) -> bool:
    """Whether a parking start already meets the env's success tolerances of position and heading (at rest).

    Such a start succeeds at once, whatever the policy: it has no score (see
    :mod:`cfr_gym.evaluation.statistics`).
    """
    settings = getattr(getattr(env.unwrapped, "_task", None), "settings", None)
    if settings is None or start is None:
        return False
    heading = math.remainder(float(start[2]) - float(goal[2]), math.tau)
    distance = math.hypot(float(start[0]) - float(goal[0]), float(start[1]) - float(goal[1]))
    return distance <= settings.success_position and abs(heading) <= settings.success_heading


def bound_metrics(metrics: dict[str, float], bound: ParkingBound | None, in_goal: bool = False) -> dict[str, float]:
    """The ratio-to-bound metrics of a parking episode's ``metrics`` (NaN without a bound).

    ``in_goal``: the start lies inside the success region (:func:`start_in_success_region`): the
    episode is marked ``start_in_success_region`` = 1 and has no time ratio and no score.
    """
    if in_goal:
        marked = {k: math.nan for k in ("time_ratio", "length_ratio", "score")}
        if bound is not None:
            marked.update(bound_time=bound.time, bound_length=bound.length, time_limit=bound.time_limit)
        return {**marked, "start_in_success_region": 1.0}
    if bound is None:
        return {k: math.nan for k in ("bound_time", "bound_length", "time_ratio", "length_ratio", "score")}
    success = bool(metrics["success"])
    achieved = metrics["time_to_success"]
    return {
        "bound_time": bound.time,
        "bound_length": bound.length,
        "time_limit": bound.time_limit,
        "time_ratio": achieved / bound.time if success and bound.time > 0 else math.nan,
        "length_ratio": metrics["path_length"] / bound.length if bound.length > 0 else math.nan,
        "score": normalised_score(success, achieved if success else math.inf, bound.time),
    }


def bound_path_xy(scenario: Any, bound: ParkingBound, points: int = 200) -> list[list[float]]:
    """The bound's shortest path (x, y) [m], for the trajectory plots."""
    from cfr_gym.paths.bounded_curvature import sample_path

    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    path = sample_path(scenario.start_pose, goal, bound.radius, bound.motion_class, max(bound.length / points, 1e-3))
    return path.poses[:, :2].tolist()


@dataclass
class ParkingEpisodeHook(EpisodeHook):
    """A parking episode's motion class and bound (``extra``: ``motion_class``, and ``bound_xy`` with a
    bound), its fair time limit, and its friction and ratio-to-bound metrics (:meth:`metrics`).

    Attributes:
        bound: the bound of the policy's class (None for a random start, or without OMPL).
        env: the episode's env (its success tolerances: :func:`start_in_success_region`).
        start, goal: the scenario's start pose (None: random) and goal pose.
    """

    bound: ParkingBound | None = None
    env: Any = None
    start: Any = None
    goal: Any = (0.0, 0.0, 0.0)

    def metrics(self, record: EpisodeRecord, metrics: dict[str, float]) -> dict[str, float]:
        """``friction_metrics``, ``bound_metrics``, then ``achievable_metrics`` of the episode (in that order)."""
        added = friction_metrics(record)
        in_goal = start_in_success_region(self.env, self.start, self.goal)
        added.update(bound_metrics({**metrics, **added}, self.bound, in_goal))
        if self.bound is not None and not in_goal:
            added.update(achievable_metrics(metrics, self.env, self.start, self.goal, self.bound.motion_class))
        return added


def achievable_metrics(
    metrics: dict[str, float], env: Any, start: Any, goal: Any, motion_class: str
) -> dict[str, float]:
    """``achievable_time`` [s], the scenario's achievable limit (:mod:`cfr_gym.evaluation.achievable`), and
    ``time_over_achievable``, the time to goal over it (NaN on failure, or without the limit)."""
    from cfr_gym.evaluation.achievable import RobotLimits, cached_achievable_time

    achievable = cached_achievable_time(start, goal, RobotLimits.of_env(env), motion_class)
    success = bool(metrics["success"])
    ratio = metrics["time_to_success"] / achievable if success and achievable > 0 else math.nan
    return {"achievable_time": achievable, "time_over_achievable": ratio}


def parking_episode_hook(scenario: Any, env: Any, policy_spec: Any, policy: Any) -> ParkingEpisodeHook:
    """The parking task's benchmark hook (its spec's ``episode_hook``): see :class:`ParkingEpisodeHook`."""
    motion_class = motion_class_of(policy_spec, policy, env)
    bound = parking_bound_of(scenario, env, motion_class)
    extra: dict[str, Any] = {"motion_class": motion_class}
    if bound is not None:
        extra["bound_xy"] = bound_path_xy(scenario, bound)
    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    limit = None if bound is None else bound.time_limit
    return ParkingEpisodeHook(extra=extra, time_limit_seconds=limit, bound=bound, env=env,
                              start=scenario.start_pose, goal=goal)  # fmt: skip
