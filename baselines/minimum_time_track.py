"""Plan the minimum-time trajectory the robot can drive, then track it in time.

At the start of an episode the policy solves, from the observed start pose to the goal, the
minimum-time trajectory of :mod:`cfr_gym.paths.minimum_time`: the equivalent-curvature model
with the frame's deflection as a state, so the plan bends no faster than the set-point generator
does (1.5 rad/s), changes speed no faster than the wheel loops (2 m/s^2), stops at the goal with
the frame straight and, inside the traction envelope ``envelope``, never asks full speed or full
acceleration in a full bend. Unlike a Dubins or Reeds-Shepp path it has no curvature jumps the
frame cannot follow, and it is timed: a reference pose x_r(t), y_r(t), phi_r(t) with its
feedforward u_r(t), c_r(t).

The plan is tracked with Kanayama's Lyapunov law (Kanayama, Kimura, Miyazaki and Noguchi, ICRA
1990; :class:`cfr_gym.tasks.trajectory.policies.LyapunovTracker` is the same law on the tracking
env), in curvature form. With (e_x, e_y) the reference position in the robot frame and
e_phi = phi_r - phi:

.. math::
    u = u_r \\cos e_\\phi + k_x e_x, \\qquad
    c = \\frac{u_r c_r + u_r (k_y e_y + k_\\phi \\sin e_\\phi)}{u}

A reverse stretch (u_r < 0) is tracked by the same law applied to the robot turned about
(heading + pi, u -> -u, c -> -c: the equivalent-curvature model (16)-(18) is the same car driving
forward). After the plan's end the reference rests at the goal. In the forward class the speed
command is held at ``u >= 0`` (the class's action set), and a robot ahead of its reference
moves the plan's clock on to where it is instead of backing up to it. The policy needs CasADi (the
``plan`` extra); a plan takes about 1-3 s of CPU at the start of each episode.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, fraction, positive
from cfr_gym.paths.bounded_curvature import check_motion_class
from cfr_gym.paths.minimum_time import RobotLimits, solve_in_envelope


class MinimumTimeTrack(BasePolicy):
    """Plan the minimum-time trajectory at the start, then track it (see the module docstring).

    Args:
        env: a CFRParking-v1 env in motion mode.
        motion_class: "forward" (u >= 0) or "reversing".
        envelope: the plan's traction envelope in (0, 1] (:mod:`cfr_gym.paths.minimum_time`).
        k_x: [1/s] along-track gain.
        k_y: [1/m^2] cross-track gain.
        k_phi: [1/m] heading gain.
        min_speed: [m/s] below it the curvature takes its low-speed form c_r + k_y e_y + k_phi sin e_phi.
    """

    def __init__(
        self,
        env: Any,
        motion_class: str = "forward",
        envelope: float = 0.6,
        k_x: float = 1.5,
        k_y: float = 40.0,
        k_phi: float = 10.0,
        min_speed: float = 0.02,
    ) -> None:
        super().__init__(env)
        self.motion_class = check_motion_class(motion_class)
        self.envelope = fraction("envelope", envelope)
        self.k_x, self.k_y, self.k_phi = positive("k_x", k_x), positive("k_y", k_y), positive("k_phi", k_phi)
        self.min_speed = positive("min_speed", min_speed)
        self.limits = RobotLimits.of_robot(self.facts.scaling.u_max, self.facts.robot.frame)
        self.plans: list[tuple[FloatArray, ...] | None] = []
        self.clock = np.zeros(0)
        #: [s] each env's planned duration (NaN: no plan was found, and the robot stands still)
        self.planned_time = np.zeros(0)

    def _allocate(self, n: int) -> None:
        self.plans = [None] * n
        self.clock = np.zeros(n)
        self.planned_time = np.full(n, math.nan)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        x, y, phi = self.goal_frame_pose(obs)
        for i in np.flatnonzero(mask):
            self.clock[i] = 0.0
            plan = self._plan((float(x[i]), float(y[i]), float(phi[i])))
            self.plans[i] = plan
            self.planned_time[i] = math.nan if plan is None else float(plan[0][-1])

    def _plan(self, start: tuple[float, float, float]) -> tuple[FloatArray, ...] | None:
        """(t, x, y, phi, u, c) at the plan's nodes, or None (at the goal already, or no plan found)."""
        envelope = self.envelope
        for _ in range(3):  # IPOPT may fail from a poor start; a tighter envelope is a different problem
            try:
                plan = solve_in_envelope(start, self.limits, self.motion_class, envelope)
            except ValueError:  # the start is the goal
                return None
            except RuntimeError:
                envelope *= 0.7
                continue
            s = plan.states
            return plan.node_times, s[:, 0], s[:, 1], s[:, 2], s[:, 3], plan.curvature(self.limits.length)
        return None

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        x, y, phi = self.goal_frame_pose(obs)
        u = np.zeros(self.num_envs)
        c = np.zeros(self.num_envs)
        for i in range(self.num_envs):
            plan = self.plans[i]
            if plan is None:
                continue
            pose = (float(x[i]), float(y[i]), float(phi[i]))
            if self.motion_class == "forward":
                self.clock[i] = self._catch_up(plan, float(self.clock[i]), pose)
            u[i], c[i] = self._track(plan, float(self.clock[i]), *pose)
            self.clock[i] += self.dt
        low = 0.0 if self.motion_class == "forward" else -self.limits.u_max  # the forward class never backs up
        return np.clip(u, low, self.limits.u_max), np.clip(c, -self.c_max, self.c_max)

    @staticmethod
    def _catch_up(plan: tuple[FloatArray, ...], t: float, pose: tuple[float, float, float]) -> float:
        """[s] the plan's clock moved on to where the robot is, if the robot is ahead of its reference.

        A forward robot cannot back up to a reference behind it; the reference comes to it instead
        (two Newton steps on the along-track error e_x = 0), never past the plan's end.
        """
        times, xs, ys, _, us = plan[:5]
        x, y, phi = pose
        for _ in range(2):
            x_r, y_r = float(np.interp(t, times, xs)), float(np.interp(t, times, ys))
            e_x = math.cos(phi) * (x_r - x) + math.sin(phi) * (y_r - y)
            u_r = float(np.interp(t, times, us, right=0.0))
            if e_x >= 0.0 or u_r < 1e-3:
                break
            t = min(t - e_x / u_r, float(times[-1]))
        return t

    def _track(self, plan: tuple[FloatArray, ...], t: float, x: float, y: float, phi: float) -> tuple[float, float]:
        """Kanayama's law on the reference at time ``t`` [s] (see the module docstring)."""
        times, xs, ys, phis, us, cs = plan
        x_r, y_r, phi_r = (float(np.interp(t, times, values)) for values in (xs, ys, phis))
        u_r = float(np.interp(t, times, us, right=0.0))
        c_r = float(np.interp(t, times, cs, right=0.0))
        sign = -1.0 if u_r < 0.0 else 1.0
        # the turned-about robot on a reverse stretch: heading + pi, speed and curvature negated
        turn = 0.0 if sign > 0.0 else math.pi
        heading, u_r, c_r = phi + turn, sign * u_r, sign * c_r
        dx, dy = x_r - x, y_r - y
        e_x = math.cos(heading) * dx + math.sin(heading) * dy
        e_y = -math.sin(heading) * dx + math.cos(heading) * dy
        e_phi = math.remainder(phi_r + turn - heading, math.tau)
        speed = u_r * math.cos(e_phi) + self.k_x * e_x
        correction = self.k_y * e_y + self.k_phi * math.sin(e_phi)
        if abs(speed) < self.min_speed:
            curvature = c_r + correction
        else:
            curvature = (u_r * c_r + u_r * correction) / speed
        return sign * speed, sign * curvature


class MinimumTimeTrackReversing(MinimumTimeTrack):
    """:class:`MinimumTimeTrack` in the reversing class."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="reversing", **kwargs)
