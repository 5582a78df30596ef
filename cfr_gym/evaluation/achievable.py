"""The achievable limit of a parking scenario: a locally optimal minimum time under the robot's limits.

The lower bound of :mod:`cfr_gym.paths.bounded_curvature` (the shortest Dubins / Reeds-Shepp path
at ``u_max``) ignores that the robot starts and ends at rest, that its wheel loops take time to
change its speed, and that its frame bends at a finite rate: it drives every arc at ``c_max``
from its first instant. This module solves, offline, the minimum-time problem with those limits,

.. math::
    x' = u \\cos\\phi, \\quad y' = u \\sin\\phi, \\quad \\phi' = u\\, c(\\psi), \\quad
    c(\\psi) = \\frac{2\\psi}{l \\cos\\psi} \\ (16), (18), \\quad u' = a, \\quad \\psi' = w,

    |u| \\le u_{max} \\ (u \\ge 0 \\text{ forward}), \\quad |\\psi| \\le \\psi_{max}, \\quad
    |a| \\le a_{max}, \\quad |w| \\le \\dot\\psi_{max},

from the start at rest with a straight frame to the goal pose at rest with a straight frame, by
direct multiple shooting (RK4, CasADi and IPOPT), warm-started from the class's shortest path.
It is **a feasible, locally optimal time, not a bound**: another local optimum may be faster. It
is never below the lower bound: every trajectory it accepts is a path of curvature at most
``c_max`` driven at most at ``u_max``.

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

from cfr_gym.paths.bounded_curvature import check_motion_class, sample_path, shortest_length

CACHE_FILE = Path(__file__).with_name("achievable_times.json")
INTERVALS = 80
"""Shooting intervals of the time grid (the time step is ``T / INTERVALS``)."""
TRACTION_TARGET = 0.95
"""The most of mu N an accepted trajectory may ask of any wheel, driven open loop on the loaded robot."""
ENVELOPE_STEP = 0.9
"""Each re-solve's envelope is this times the last one's."""
ENVELOPE_TRIES = 12


@dataclass(frozen=True)
class RobotLimits:
    """The limits the achievable time respects.

    Attributes:
        u_max: [m/s] the speed bound (the env's action scaling).
        length: [m] the frame strip's length ``l`` (16).
        psi_max: [rad] the largest commanded deflection (so ``c_max = 2 psi_max / (l cos psi_max)``).
        psi_rate: [rad/s] the fastest change of the deflection.
        accel: [m/s^2] the largest change of speed per second.
    """

    u_max: float = 0.3
    length: float = 0.5
    psi_max: float = 0.6
    psi_rate: float = 1.5  # SimConfig.deflection_rate_limit's default (a test holds them equal)
    accel: float = 2.0

    def __post_init__(self) -> None:
        for name, value in asdict(self).items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not (0.0 < value < math.inf):
                raise ValueError(f"RobotLimits.{name} must be a finite number > 0, got {value!r}")
        if self.psi_max >= math.pi / 2:
            raise ValueError(f"RobotLimits.psi_max must lie in (0, pi/2) rad, got {self.psi_max!r}")

    @property
    def c_max(self) -> float:
        """[1/m] the largest equivalent curvature (16), at ``psi_max``."""
        return 2.0 * self.psi_max / (self.length * math.cos(self.psi_max))

    @classmethod
    def of_env(cls, env: Any) -> RobotLimits:
        """The limits of a parking env: its published action scaling and robot parameters.

        The deflection rate and the acceleration are the default firmware's and loops' (the env
        does not publish its simulator settings).
        """
        unwrapped = env.unwrapped if hasattr(env, "unwrapped") else env
        frame = unwrapped.robot_params.frame
        return cls(float(unwrapped.action_scaling.u_max), float(frame.length), float(frame.psi_max))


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


def _goal_frame(start: Any, goal: Any) -> tuple[float, float, float]:
    """The start pose seen from the goal (the goal at the origin, heading 0)."""
    sx, sy, sphi = (float(v) for v in start)
    gx, gy, gphi = (float(v) for v in goal)
    c, s = math.cos(gphi), math.sin(gphi)
    dx, dy = sx - gx, sy - gy
    return c * dx + s * dy, -s * dx + c * dy, math.remainder(sphi - gphi, math.tau)


def _psi_of_curvature(c: np.ndarray, length: float, psi_max: float) -> np.ndarray:
    """Deflection [rad] with ``2 psi / (l cos psi) = c``, by Newton (18), clipped to ``psi_max``."""
    y = np.abs(c) * 0.5 * length
    psi = np.minimum(y, psi_max)
    for _ in range(30):
        psi = psi - (psi - y * np.cos(psi)) / (1.0 + y * np.sin(psi))
    return np.sign(c) * np.minimum(psi, psi_max)


def _initial_guess(
    start: tuple[float, float, float], limits: RobotLimits, motion_class: str
) -> tuple[np.ndarray, np.ndarray, float]:
    """States ``(5, N + 1)``, controls ``(2, N)`` and time [s] along the class's shortest path."""
    path = sample_path(start, (0.0, 0.0, 0.0), 1.0 / limits.c_max, motion_class, 0.005)
    arc, poses = path.arc, path.poses
    length = max(float(arc[-1]), 1e-6)
    nodes = np.linspace(0.0, length, INTERVALS + 1)
    heading = np.unwrap(poses[:, 2])
    x, y, phi = (np.interp(nodes, arc, column) for column in (poses[:, 0], poses[:, 1], heading))
    direction = np.interp(nodes, arc, path.direction)
    step = np.gradient(phi, nodes, edge_order=1)
    curvature = direction * step  # the curvature the robot drives: phi' = u c with u = direction * speed
    speed = 0.8 * limits.u_max * direction
    speed[0] = speed[-1] = 0.0
    psi = _psi_of_curvature(curvature, limits.length, limits.psi_max)
    psi[0] = 0.0
    states = np.vstack([x, y, phi, speed, psi])
    time = 1.3 * length / limits.u_max + 1.0
    return states, np.zeros((2, INTERVALS)), time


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
    local = _goal_frame(start, goal)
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


def solve_in_envelope(
    local: tuple[float, float, float], limits: RobotLimits, motion_class: str, envelope: float = 1.0
) -> AchievableTrajectory:
    """One IPOPT solve from ``local`` (the start in the goal's frame) inside the traction envelope
    ``envelope`` in (0, 1] (see :func:`solve_achievable_trajectory`; 1: the limits alone), traction unchecked."""
    import casadi as ca

    if not (0.0 < envelope <= 1.0):
        raise ValueError(f"envelope must lie in (0, 1], got {envelope!r}")
    bound = shortest_length(local, (0.0, 0.0, 0.0), 1.0 / limits.c_max, motion_class) / limits.u_max
    guess_x, guess_u, guess_t = _initial_guess(local, limits, motion_class)

    opti = ca.Opti()
    states = opti.variable(5, INTERVALS + 1)
    controls = opti.variable(2, INTERVALS)
    total = opti.variable()
    dt = total / INTERVALS

    def rate(z: Any, v: Any) -> Any:
        curvature = 2.0 * z[4] / (limits.length * ca.cos(z[4]))
        return ca.vertcat(z[3] * ca.cos(z[2]), z[3] * ca.sin(z[2]), z[3] * curvature, v[0], v[1])

    for k in range(INTERVALS):
        z, v = states[:, k], controls[:, k]
        k1 = rate(z, v)
        k2 = rate(z + 0.5 * dt * k1, v)
        k3 = rate(z + 0.5 * dt * k2, v)
        k4 = rate(z + dt * k3, v)
        opti.subject_to(states[:, k + 1] == z + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4))
    final_heading = float(guess_x[2, -1])  # the winding the shortest path ends with (0 or a whole turn)
    opti.subject_to(states[:, 0] == ca.DM([local[0], local[1], local[2], 0.0, 0.0]))
    # at rest with the frame straight, as it started: stopping in a full bend asks the braked wheels
    # up to twice mu N on the loaded robot
    opti.subject_to(states[:, INTERVALS] == ca.DM([0.0, 0.0, round(final_heading / math.tau) * math.tau, 0.0, 0.0]))
    low_speed = 0.0 if motion_class == "forward" else -limits.u_max
    opti.subject_to(opti.bounded(low_speed, states[3, :], limits.u_max))
    opti.subject_to(opti.bounded(-limits.psi_max, states[4, :], limits.psi_max))
    opti.subject_to(opti.bounded(-envelope * limits.accel, controls[0, :], envelope * limits.accel))
    opti.subject_to(opti.bounded(-limits.psi_rate, controls[1, :], limits.psi_rate))
    if envelope < 1.0:  # the traction envelope: neither full speed nor full acceleration in a full bend
        turning = envelope * limits.u_max * limits.psi_max
        opti.subject_to(opti.bounded(-turning, states[3, :] * states[4, :], turning))
        pushing = envelope * limits.accel * limits.psi_max
        opti.subject_to(opti.bounded(-pushing, controls[0, :] * states[4, :INTERVALS], pushing))
    opti.subject_to(opti.bounded(0.1 * bound, total, 20.0 * bound + 20.0))
    opti.minimize(total)
    opti.set_initial(states, guess_x)
    opti.set_initial(controls, guess_u)
    opti.set_initial(total, guess_t)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "max_iter": 3000, "tol": 1e-9, "sb": "yes"})
    try:
        solution = opti.solve()
    except RuntimeError as error:
        raise RuntimeError(
            f"no feasible trajectory found from {local} in the goal frame ({motion_class}): {error}"
        ) from None
    result = AchievableTime(float(solution.value(total)), float(bound), motion_class, envelope=envelope)
    return AchievableTrajectory(result, np.asarray(solution.value(states)).T, np.asarray(solution.value(controls)).T)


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
