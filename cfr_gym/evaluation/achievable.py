"""The achievable limit of a parking scenario: a locally optimal minimum time under the robot's limits.

The lower bound of :mod:`cfr_gym.paths.bounded_curvature` (the shortest Dubins / Reeds-Shepp path
at ``u_max``) ignores that the robot starts and ends at rest, that its wheel loops take time to
change its speed, and that its frame bends at a finite rate: it drives every arc at ``c_max``
from its first instant. This module gives each scenario the minimum-time trajectory under those
limits (:mod:`cfr_gym.paths.minimum_time`: the model, the limits and the solver), from rest with a
straight frame to the goal at rest with a straight frame. It is **a feasible, locally optimal
time, not a bound**: another local optimum may be faster. It is never below the lower bound:
every trajectory it accepts is a path of curvature at most ``c_max`` driven at most at ``u_max``.

The limits are what the default robot does: ``dpsi/dt <= 1.5 rad/s`` is the set-point
generator's deflection rate limit (``SimConfig.deflection_rate_limit``); ``a_max = 2 m/s^2`` is
the peak acceleration the loaded wheel loops give on a full 0 -> 0.3 m/s step (measured on the
fast model: 90 % of the step in 0.18 s).

Traction is checked, not assumed: each solved trajectory's (u, c) are sent open loop to
``CFRParking-v1``'s loaded robot, and while a wheel asks more than :data:`TRACTION_TARGET` of
mu N it is solved again inside a tighter envelope, ``|u| |psi| <= e u_max psi_max`` and
``|u'| |psi| <= e a_max psi_max`` (full speed or full acceleration in a full bend is what
loads the wheels: a bend reversal at 0.3 m/s asks 1.02 mu N, a stop in a full bend up to twice
mu N), ``e`` shrinking by :data:`ENVELOPE_STEP`. The envelope is this model's, found by driving
it; a trajectory the robot's own controller tracks (closed loop) may load the wheels otherwise.

Solving takes 1-10 s per scenario; :func:`cached_achievable_time` reads the package's
cache (``achievable_times.json``, every fixed-start parking scenario of the built-in suites, both
classes; ``python -m cfr_gym.evaluation.achievable`` rebuilds it) and solves only what is missing.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.paths.bounded_curvature import check_motion_class, shortest_length
from cfr_gym.paths.minimum_time import INTERVALS, RobotLimits, goal_frame
from cfr_gym.paths.minimum_time import solve_in_envelope as solve_minimum_time

__all__ = ["INTERVALS", "RobotLimits", "goal_frame"]  # re-exported: the solver's limits and grid

CACHE_FILE = Path(__file__).with_name("achievable_times.json")
TRACTION_TARGET = 0.95
"""The most of mu N an accepted trajectory may ask of any wheel, driven open loop on the loaded robot."""
ENVELOPE_STEP = 0.9
"""Each re-solve's envelope is this times the last one's."""
ENVELOPE_TRIES = 12


@dataclass(frozen=True)
class AchievableTime:
    """The result of one solve.

    Attributes:
        time: [s] the locally optimal time from rest at the start to rest at the goal.
        lower_bound: [s] the class's shortest path over ``u_max`` (the bound it is compared with).
        motion_class: "forward" or "reversing".
        peak_traction: the largest traction usage (1 = mu N) of any wheel when the trajectory's
            (u, c) are sent open loop, 20 times a second, to ``CFRParking-v1``'s loaded robot.
        envelope: the traction envelope's factor it was solved with (1: the limits alone).
    """

    time: float
    lower_bound: float
    motion_class: str
    peak_traction: float = math.nan
    envelope: float = 1.0


def solve_in_envelope(
    local: tuple[float, float, float], limits: RobotLimits, motion_class: str, envelope: float = 1.0
) -> AchievableTrajectory:
    """:func:`cfr_gym.paths.minimum_time.solve_in_envelope` as an :class:`AchievableTrajectory` (traction unchecked)."""
    solved = solve_minimum_time(local, limits, motion_class, envelope)
    result = AchievableTime(solved.time, solved.lower_bound, solved.motion_class, envelope=solved.envelope)
    return AchievableTrajectory(result, solved.states, solved.controls)


@dataclass(frozen=True)
class AchievableTrajectory:
    """A solve's trajectory, in the goal's frame (goal at the origin, heading 0).

    Attributes:
        result: its :class:`AchievableTime`.
        states: ``(N + 1, 5)`` = (x [m], y [m], phi [rad], u [m/s], psi [rad]) at the grid's nodes.
        controls: ``(N, 2)`` = (u' [m/s^2], psi' [rad/s]), each held over its interval.
    """

    result: AchievableTime
    states: np.ndarray
    controls: np.ndarray

    @property
    def step(self) -> float:
        """[s] the grid's time step."""
        return self.result.time / self.controls.shape[0]


def solve_achievable_time(start: Any, goal: Any, limits: RobotLimits, motion_class: str) -> AchievableTime:
    """The achievable time [s] of parking from ``start`` to ``goal`` (see the module docstring and
    :func:`solve_achievable_trajectory`)."""
    return solve_achievable_trajectory(start, goal, limits, motion_class).result


def solve_achievable_trajectory(start: Any, goal: Any, limits: RobotLimits, motion_class: str) -> AchievableTrajectory:
    """The locally optimal trajectory of parking from ``start`` to ``goal`` that stays inside grip.

    Solved with the limits alone first; while the trajectory, driven open loop on the loaded
    robot, asks more than :data:`TRACTION_TARGET` of mu N of any wheel, it is solved again inside
    a tighter envelope (:data:`ENVELOPE_STEP` times the last): ``|u| |psi| <= e u_max psi_max``
    (the loaded wheels' demand grows with speed and bend together) and ``|u'| <= e a_max``.
    Raises ``ImportError`` without CasADi (``pip install "cfr-gym[plan]"``), ``RuntimeError``
    when IPOPT finds no feasible trajectory or no envelope keeps it inside grip.
    """
    motion_class = check_motion_class(motion_class)
    local = goal_frame(start, goal)
    bound = shortest_length(local, (0.0, 0.0, 0.0), 1.0 / limits.c_max, motion_class) / limits.u_max
    if bound <= 1e-9:
        raise ValueError(f"start {tuple(start)} is the goal {tuple(goal)}: there is nothing to drive")
    envelope = 1.0
    for _ in range(ENVELOPE_TRIES):
        solved = solve_in_envelope(local, limits, motion_class, envelope)
        peak = drive_peak_traction(solved, local, limits)
        if peak <= TRACTION_TARGET:
            result = AchievableTime(solved.result.time, float(bound), motion_class, peak, envelope)
            return AchievableTrajectory(result, solved.states, solved.controls)
        envelope *= ENVELOPE_STEP
    raise RuntimeError(f"no envelope kept the trajectory from {tuple(start)} ({motion_class}) inside grip")


def drive_peak_traction(trajectory: AchievableTrajectory, start: Any, limits: RobotLimits) -> float:
    """The peak traction usage when ``trajectory``'s (u, c) are sent open loop to ``CFRParking-v1`` from ``start``.

    ``start`` is in the goal's frame; (u, c) are read at the middle of each 0.05 s step, and the
    robot is held at rest for 1 s after the trajectory ends, or until the episode ends.
    """
    import gymnasium as gym

    import cfr_gym  # noqa: F401  (registers the ids)

    env = gym.make("CFRParking-v1", max_episode_steps=10**6)
    env.reset(seed=0, options={"start_pose": [float(v) for v in start]})
    step = float(env.get_wrapper_attr("step_seconds"))
    nodes = np.linspace(0.0, trajectory.result.time, trajectory.states.shape[0])
    peak = 0.0
    for t in np.arange(0.0, trajectory.result.time + 1.0, step):
        u = float(np.interp(t + 0.5 * step, nodes, trajectory.states[:, 3], right=0.0))
        psi = float(np.interp(t + 0.5 * step, nodes, trajectory.states[:, 4]))
        c = 2.0 * psi / (limits.length * math.cos(psi))
        action = np.array([u / limits.u_max, c / limits.c_max], dtype=np.float32).clip(-1.0, 1.0)
        _, _, terminated, truncated, info = env.step(action)
        peak = max(peak, float(np.max(info["traction_usage"])))
        if terminated or truncated:  # parked (or off the arena): the rest is standing still
            break
    env.close()
    return peak


def cache_key(start: Any, goal: Any, limits: RobotLimits, motion_class: str) -> str:
    """The cache's key of a scenario: start, goal, class and limits, to 1e-9."""
    numbers = [*(float(v) for v in start), *(float(v) for v in goal), *asdict(limits).values()]
    return motion_class + ":" + ",".join(f"{v:.9g}" for v in numbers)


@functools.cache
def _cache() -> dict[str, dict[str, Any]]:
    if not CACHE_FILE.exists():
        return {}
    entries: dict[str, dict[str, Any]] = json.loads(CACHE_FILE.read_text())["entries"]
    return entries


def cached_achievable_time(start: Any, goal: Any, limits: RobotLimits, motion_class: str) -> float:
    """[s] the achievable time, from the package's cache, else solved (and kept for this process).

    NaN when the scenario is not cached and CasADi is missing, or when IPOPT finds no trajectory.
    """
    key = cache_key(start, goal, limits, motion_class)
    entry = _cache().get(key)
    if entry is not None:
        return math.nan if entry["time"] is None else float(entry["time"])
    try:
        result = solve_achievable_time(start, goal, limits, motion_class)
    except (ImportError, RuntimeError):
        return math.nan
    _cache()[key] = asdict(result)
    return result.time


def build_cache() -> dict[str, Any]:
    """Solve every fixed-start parking scenario of the built-in suites, both classes (the cache's contents)."""
    from cfr_gym.evaluation.scenarios import suite, suite_names

    limits = RobotLimits()
    entries: dict[str, dict[str, Any]] = {}
    for name in suite_names():
        for scenario in suite(name):
            if scenario.task != "parking" or scenario.start_pose is None:
                continue
            goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
            for motion_class in ("forward", "reversing"):
                key = cache_key(scenario.start_pose, goal, limits, motion_class)
                if key in entries:
                    continue
                try:
                    result = asdict(solve_achievable_time(scenario.start_pose, goal, limits, motion_class))
                except RuntimeError as error:  # kept, so that the cache says which scenario has no limit
                    result = {"time": None, "motion_class": motion_class, "error": str(error)}
                entries[key] = {**result, "scenario": scenario.name}
    settings = {"intervals": INTERVALS, "traction_target": TRACTION_TARGET, "envelope_step": ENVELOPE_STEP}
    return {"limits": asdict(limits), **settings, "entries": entries}


if __name__ == "__main__":
    CACHE_FILE.write_text(json.dumps(build_cache(), indent=1, sort_keys=True) + "\n")
    print(f"wrote {CACHE_FILE}")
