"""Minimum-time parking trajectories of the equivalent-curvature model under the robot's limits.

.. math::
    x' = u \\cos\\phi, \\quad y' = u \\sin\\phi, \\quad \\phi' = u\\, c(\\psi), \\quad
    c(\\psi) = \\frac{2\\psi}{l \\cos\\psi} \\ (16), (18), \\quad u' = a, \\quad \\psi' = w,

    |u| \\le u_{max} \\ (u \\ge 0 \\text{ forward}), \\quad |\\psi| \\le \\psi_{max}, \\quad
    |a| \\le e\\, a_{max}, \\quad |w| \\le \\dot\\psi_{max}, \\quad
    |u \\psi| \\le e\\, u_{max} \\psi_{max}, \\quad |a \\psi| \\le e\\, a_{max} \\psi_{max} \\ (e < 1),

from the start at rest with a straight frame to the goal at rest with a straight frame (goal at
the origin, heading 0), by direct multiple shooting (RK4, CasADi and IPOPT), warm-started from
the class's shortest path (:mod:`cfr_gym.paths.bounded_curvature`). ``e`` in (0, 1] is a traction
envelope: full speed or full acceleration in a full bend is what loads the robot's wheels.
Every accepted trajectory is a path of curvature at most ``c_max`` driven at most at ``u_max``,
so its time is never below the class's lower bound; it is locally optimal, not a bound.

Used by :mod:`cfr_gym.evaluation.achievable` (the achievable limit of a scenario, with the
envelope tightened until the loaded robot stays inside grip) and by the plan-then-track peer
:class:`cfr_gym.baselines.minimum_time_track.MinimumTimeTrack`.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cfr_gym.paths.bounded_curvature import check_motion_class, sample_path, shortest_length

INTERVALS = 80
"""Shooting intervals of the time grid (the time step is ``T / INTERVALS``)."""


@dataclass(frozen=True)
class RobotLimits:
    """The limits a minimum-time trajectory respects.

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
        return cls.of_robot(unwrapped.action_scaling.u_max, unwrapped.robot_params.frame)

    @classmethod
    def of_robot(cls, u_max: float, frame: Any) -> RobotLimits:
        """The limits of a robot with speed bound ``u_max`` [m/s] and frame parameters ``frame``."""
        return cls(float(u_max), float(frame.length), float(frame.psi_max))


@dataclass(frozen=True)
class MinimumTimeTrajectory:
    """One solve, in the goal's frame (goal at the origin, heading 0).

    Attributes:
        time: [s] the trajectory's duration, rest to rest.
        lower_bound: [s] the class's shortest path over ``u_max``.
        motion_class: "forward" or "reversing".
        envelope: the traction envelope's factor it was solved with (1: the limits alone).
        states: ``(N + 1, 5)`` = (x [m], y [m], phi [rad], u [m/s], psi [rad]) at the grid's nodes.
        controls: ``(N, 2)`` = (u' [m/s^2], psi' [rad/s]), each held over its interval.
    """

    time: float
    lower_bound: float
    motion_class: str
    envelope: float
    states: np.ndarray
    controls: np.ndarray

    @property
    def step(self) -> float:
        """[s] the grid's time step."""
        return self.time / self.controls.shape[0]

    @property
    def node_times(self) -> np.ndarray:
        """[s] the time of each node, ``(N + 1,)``."""
        return np.linspace(0.0, self.time, self.states.shape[0])

    def curvature(self, length: float) -> np.ndarray:
        """[1/m] the equivalent curvature (16) at each node, for a frame of length ``length`` [m]."""
        psi = self.states[:, 4]
        return 2.0 * psi / (length * np.cos(psi))


def goal_frame(start: Any, goal: Any) -> tuple[float, float, float]:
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


def model_rate(z: Any, v: Any, length: float) -> Any:
    """The model's time derivative (CasADi or NumPy): state ``z`` = (x [m], y [m], phi [rad], u [m/s],
    psi [rad]), control ``v`` = (u' [m/s^2], psi' [rad/s]), frame length ``length`` [m]; (16), (18)."""
    import casadi as ca

    curvature = 2.0 * z[4] / (length * ca.cos(z[4]))
    return ca.vertcat(z[3] * ca.cos(z[2]), z[3] * ca.sin(z[2]), z[3] * curvature, v[0], v[1])


def rk4_step(z: Any, v: Any, step: Any, length: float) -> Any:
    """The state after ``step`` [s] with the control ``v`` held: one RK4 step of :func:`model_rate`."""
    k1 = model_rate(z, v, length)
    k2 = model_rate(z + 0.5 * step * k1, v, length)
    k3 = model_rate(z + 0.5 * step * k2, v, length)
    k4 = model_rate(z + step * k3, v, length)
    return z + step / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def initial_guess(
    start: tuple[float, float, float], limits: RobotLimits, motion_class: str, intervals: int = INTERVALS
) -> tuple[np.ndarray, np.ndarray, float]:
    """States ``(5, intervals + 1)``, controls ``(2, intervals)`` and time [s] along the class's shortest
    path from ``start`` (goal frame) to the goal: the solver's warm start."""
    path = sample_path(start, (0.0, 0.0, 0.0), 1.0 / limits.c_max, motion_class, 0.005)
    arc, poses = path.arc, path.poses
    length = max(float(arc[-1]), 1e-6)
    nodes = np.linspace(0.0, length, intervals + 1)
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
    return states, np.zeros((2, intervals)), time


def solve_in_envelope(
    local: tuple[float, float, float], limits: RobotLimits, motion_class: str, envelope: float = 1.0
) -> MinimumTimeTrajectory:
    """The minimum-time trajectory from ``local`` (the start in the goal's frame) to the goal inside the
    traction envelope ``envelope`` in (0, 1] (1: the limits alone; see the module docstring).

    Raises ``ImportError`` without CasADi (``pip install "cfr-gym[plan]"``), ``ValueError`` for a
    start on the goal and ``RuntimeError`` when IPOPT finds no feasible trajectory.
    """
    import casadi as ca

    motion_class = check_motion_class(motion_class)
    if not (0.0 < envelope <= 1.0):
        raise ValueError(f"envelope must lie in (0, 1], got {envelope!r}")
    bound = shortest_length(local, (0.0, 0.0, 0.0), 1.0 / limits.c_max, motion_class) / limits.u_max
    if bound <= 1e-9:
        raise ValueError(f"start {tuple(local)} is the goal: there is nothing to drive")
    guess_x, guess_u, guess_t = initial_guess(local, limits, motion_class)

    opti = ca.Opti()
    states = opti.variable(5, INTERVALS + 1)
    controls = opti.variable(2, INTERVALS)
    total = opti.variable()
    dt = total / INTERVALS

    for k in range(INTERVALS):
        opti.subject_to(states[:, k + 1] == rk4_step(states[:, k], controls[:, k], dt, limits.length))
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
    return MinimumTimeTrajectory(
        float(solution.value(total)), float(bound), motion_class, envelope,
        np.asarray(solution.value(states)).T, np.asarray(solution.value(controls)).T,
    )  # fmt: skip
