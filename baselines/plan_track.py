"""Plan-then-track parking: the shortest Dubins / Reeds-Shepp path, followed piece by piece.

At the start of an episode the policy plans, from the observed start pose to the goal, the
shortest path of turning radius ``1 / (curvature_margin * c_max)`` (OMPL's Dubins state space for
the forward class, Reeds-Shepp for the reversing class; :mod:`cfr_gym.paths.bounded_curvature`). The
path splits at its cusps into pieces of one direction. Each piece is followed by Samson's
path-following law on the Frenet errors (or the thesis's signed-polar law (66)-(76), ``law=
"signed_polar"``); a reverse piece is followed by the same law applied to the robot turned about
(heading + pi), since with ``u -> -u`` and ``c -> -c`` the equivalent-curvature model (16)-(18)
is the same car driving forward. Towards a piece's end the speed falls to a stop at its end pose
(``u <= min(sqrt(2 deceleration s_left), k_end s_left)``); at a cusp the next piece begins, at the
goal the policy stops, or plans again from where it stands if it is off its own goal test.

``curvature_margin < 1`` plans on wider arcs than the robot can drive, leaving the following law
curvature to correct errors without saturating at c_max. Three habits keep the loaded wheels
inside grip (docs/benchmark.md, "The plan-then-track peers"): a speed profile that slows on the
arcs (``traction_envelope``), a curvature command held until it changes by ``curvature_hold``
(every change of the command kicks the wheel loops), and, at each piece's start, bending the frame
at rest to the piece's curvature (``pre_bend``), so that a short piece after a cusp is not over
before the frame has bent to it. :class:`DubinsTrack` and :class:`ReedsSheppTrack` are the
registered peers at the settings chosen on the standard suite.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, fraction, non_negative, positive
from cfr_gym.baselines.signed_polar import _heading_rate, signed_polar
from cfr_gym.model.angles import wrap_angle as wrap
from cfr_gym.model.kinematics import deflection_from_curvature
from cfr_gym.paths.bounded_curvature import check_motion_class


@dataclass
class Piece:
    """One direction's stretch of the planned path, in the frame of the robot that tracks it.

    For a reverse piece the headings are the path's plus pi and the curvatures are those of that
    turned-about robot driving forward. ``s`` [m] is the arc length from the piece's start.
    """

    direction: float
    s: FloatArray
    x: FloatArray
    y: FloatArray
    phi: FloatArray  # unwrapped [rad]
    curvature: FloatArray  # [1/m]
    end: float  # [m] arc length of the piece's end pose (a run-out may follow it)
    speed: FloatArray | None = None  # [m/s] the grip-keeping speed profile along s (None: no profile)

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def project(self, x: float, y: float, s_hint: float, window: float = 0.3) -> float:
        """[m] arc length of the sample nearest (x, y) within ``window`` of ``s_hint`` (ahead or behind)."""
        a = int(np.searchsorted(self.s, s_hint - window))
        b = int(np.searchsorted(self.s, s_hint + window)) + 1
        near = np.hypot(self.x[a:b] - x, self.y[a:b] - y)
        return float(self.s[a + int(np.argmin(near))]) if near.size else float(self.s[-1])

    def speed_at(self, s: float) -> float:
        """[m/s] the speed profile at arc length ``s`` (inf where the piece has none)."""
        if self.speed is None:
            return math.inf
        return float(np.interp(min(max(s, 0.0), self.length), self.s, self.speed))

    def at(self, s: float) -> tuple[float, float, float, float]:
        """(x, y, phi, curvature) at arc length ``s`` [m] (clipped to the piece)."""
        s = min(max(s, 0.0), self.length)
        return (
            float(np.interp(s, self.s, self.x)),
            float(np.interp(s, self.s, self.y)),
            float(np.interp(s, self.s, self.phi)),
            float(np.interp(s, self.s, self.curvature)),
        )


def split_pieces(poses: FloatArray, direction: FloatArray, max_curvature: float = math.inf) -> list[Piece]:
    """The sampled path (``bounds.sample_path``) cut at its cusps into :class:`Piece` s, their curvatures
    [1/m] no larger than ``max_curvature`` (the plan's own, ``1 / radius``: a sampled quotient above it is
    rounding)."""
    cuts = np.flatnonzero(np.diff(direction) != 0) + 1
    bounds = [0, *cuts.tolist(), poses.shape[0] - 1]
    pieces = []
    for a, b in itertools.pairwise(bounds):
        if b <= a:
            continue
        seg = poses[a : b + 1]
        sign = float(direction[a])
        phi = np.unwrap(seg[:, 2] + (0.0 if sign > 0 else math.pi))
        step = np.hypot(np.diff(seg[:, 0]), np.diff(seg[:, 1]))
        s = np.concatenate([[0.0], np.cumsum(step)])
        if s[-1] < 1e-6:
            continue
        turn = np.diff(phi) / np.maximum(step, 1e-9)
        # a sample left over at a cusp or a junction can be a fraction of the spacing long, where
        # the heading's rounding makes the difference quotient meaningless (20 1/m on a 2.3 1/m arc
        # was seen): such a step takes its longer neighbour's curvature
        short = step < 0.5 * float(np.median(step))
        if np.any(~short):
            longer = np.flatnonzero(~short)
            turn = turn[longer[np.clip(np.searchsorted(longer, np.arange(turn.size)), 0, longer.size - 1)]]
        curvature = np.clip(np.concatenate([turn, turn[-1:]]), -max_curvature, max_curvature)
        pieces.append(Piece(sign, s, seg[:, 0].copy(), seg[:, 1].copy(), phi, curvature, float(s[-1])))
    return pieces


def with_runout(piece: Piece, runout: float, spacing: float = 0.01) -> Piece:
    """``piece`` extended by a straight of ``runout`` [m] along its end heading (for the reference point)."""
    extra = np.arange(spacing, runout + spacing, spacing)
    end_phi = piece.phi[-1]
    return Piece(
        piece.direction,
        np.concatenate([piece.s, piece.s[-1] + extra]),
        np.concatenate([piece.x, piece.x[-1] + extra * math.cos(end_phi)]),
        np.concatenate([piece.y, piece.y[-1] + extra * math.sin(end_phi)]),
        np.concatenate([piece.phi, np.full(extra.size, end_phi)]),
        np.concatenate([piece.curvature, np.zeros(extra.size)]),
        piece.end,
    )


PRE_BEND_SECONDS = 1.0
"""[s] the longest a pre-bend waits at rest (a full bend reversal takes 0.8 s at 1.5 rad/s)."""


def grip_speed_profile(piece: Piece, u_max: float, psi_max: float, length: float, envelope: float,
                       acceleration: float) -> FloatArray:  # fmt: skip
    """[m/s] a speed along ``piece`` that keeps its arcs inside the traction envelope.

    On the path's curvature ``c(s)`` the frame holds ``psi(c)`` (18); the profile keeps
    ``|u psi| <= envelope u_max psi_max`` (the envelope of :mod:`cfr_gym.paths.minimum_time`: full speed
    in a full bend asks the loaded wheels about mu N), and changes speed at most ``acceleration``
    [m/s^2] along the path, braking before each arc and speeding up after it (``v dv/ds <= a``,
    a backward then a forward pass).
    """
    psi = np.abs(deflection_from_curvature(piece.curvature, length))
    turning = envelope * u_max * psi_max
    speed = np.minimum(u_max, turning / np.maximum(psi, 1e-9))
    gaps = np.diff(piece.s)
    for k in range(speed.size - 2, -1, -1):
        speed[k] = min(speed[k], math.sqrt(speed[k + 1] ** 2 + 2.0 * acceleration * gaps[k]))
    for k in range(1, speed.size):
        speed[k] = min(speed[k], math.sqrt(speed[k - 1] ** 2 + 2.0 * acceleration * gaps[k - 1]))
    return speed


class PlanTrackParking(BasePolicy):
    """Plan the shortest bounded-curvature path at the start, then track it (see the module docstring).

    Args:
        env: a CFRParking-v1 env in motion mode.
        motion_class: "forward" (Dubins, cusp-free) or "reversing" (Reeds-Shepp).
        curvature_margin: plan with curvature ``curvature_margin * c_max`` (in (0, 1]).
        u_max: [m/s] speed of the reference point (default the env's u_max).
        k1, k2, k3: signed-polar gains of the following law (66)-(67); must satisfy (88).
        k_end: [1/s] the final approach's speed gain: u <= k_end * (arc length left on the piece).
        deceleration: [m/s^2] u <= sqrt(2 deceleration (arc length left)).
        lead: [m] how far ahead of the robot the reference point starts on each piece.
        epsilon: [m] the following law's guard (75).
        cusp_tolerance: [m] distance to a cusp at which the next piece begins.
        stop_radius: [m] distance to the goal within which the robot stops.
        law: "frenet" (Samson's law on the Frenet errors, the default) or "signed_polar" ((66)-(76)).
        k_d, k_h: [1/m^2], [1/m] the Frenet law's gains on the lateral and the heading error.
        preview: [s] how far ahead the Frenet law reads the path's curvature (the frame bends at a finite rate).
        goal_position, goal_heading: [m], [rad] the policy's own goal test at the path's end; off it,
            it plans again from where it stands, at most ``max_replans`` times.
        runway: [m] a straight the plan ends on, onto the goal.
        traction_envelope: ``e`` in (0, 1], or None for none: the speed along the plan keeps
            ``|u psi| <= e u_max psi_max`` on its arcs and changes at most ``deceleration`` along the
            path (:func:`grip_speed_profile`).
        curvature_hold: [1/m] a new curvature command closer than this to the last one is not sent:
            the last one is held. The set-point generator bends the frame at its full rate towards
            every new command, and each small change kicks the wheel loops (docs/benchmark.md).
        pre_bend: at the start of each piece (and of each plan), stand and bend the frame to the
            piece's first curvature before driving it (for at most ``PRE_BEND_SECONDS``).
        bend_tolerance: the pre-bend ends when the measured curvature is within
            ``bend_tolerance * c_max`` of the piece's.
    """

    def __init__(
        self,
        env: Any,
        motion_class: str = "forward",
        curvature_margin: float = 0.9,
        u_max: float | None = None,
        k1: float = 0.5,
        k2: float = 1.2,
        k3: float = 3.0,
        k_end: float = 2.0,
        deceleration: float = 0.5,
        lead: float = 0.2,
        epsilon: float = 0.05,
        cusp_tolerance: float = 0.03,
        stop_radius: float = 0.005,
        law: str = "frenet",
        k_d: float = 64.0,
        k_h: float = 16.0,
        preview: float = 0.3,
        goal_position: float = 0.01,
        goal_heading: float = math.radians(5.0),
        max_replans: int = 2,
        runway: float = 0.0,
        traction_envelope: float | None = None,
        curvature_hold: float = 0.0,
        pre_bend: bool = False,
        bend_tolerance: float = 0.1,
    ) -> None:
        super().__init__(env)
        self.motion_class = check_motion_class(motion_class)
        self.curvature_margin = fraction("curvature_margin", curvature_margin)
        self.u_max = self.speed_limit(self.facts.scaling.u_max if u_max is None else u_max)
        self.k1, self.k2, self.k3 = positive("k1", k1), positive("k2", k2), positive("k3", k3)
        if not 2.0 * self.k1 < self.k2 < self.k1 * (1.0 + self.k3):
            raise ValueError(f"gains break condition (88): k2 = {k2:g} must lie in (2 k1, k1 (1 + k3))")
        self.k_end = positive("k_end", k_end)
        self.deceleration = positive("deceleration", deceleration)
        self.lead = positive("lead", lead)
        self.epsilon = positive("epsilon", epsilon)
        self.cusp_tolerance = positive("cusp_tolerance", cusp_tolerance)
        self.stop_radius = positive("stop_radius", stop_radius)
        if law not in ("frenet", "signed_polar"):
            raise ValueError(f"law must be 'frenet' or 'signed_polar', got {law!r}")
        self.law = law
        self.k_d, self.k_h = positive("k_d", k_d), positive("k_h", k_h)
        self.goal_position = positive("goal_position", goal_position)
        self.goal_heading = positive("goal_heading", goal_heading)
        if isinstance(max_replans, bool) or not isinstance(max_replans, int) or max_replans < 0:
            raise ValueError(f"max_replans must be an integer >= 0, got {max_replans!r}")
        self.max_replans = max_replans
        self.runway = float(runway)
        if not (0.0 <= self.runway <= 2.0):
            raise ValueError(f"runway must lie in [0, 2] m, got {runway!r}")
        self.preview = float(preview)
        if not (0.0 <= self.preview < 5.0):
            raise ValueError(f"preview must lie in [0, 5) s, got {preview!r}")
        self.traction_envelope = None if traction_envelope is None else fraction("traction_envelope", traction_envelope)
        self.curvature_hold = non_negative("curvature_hold", curvature_hold)  # [1/m]
        self.held_c = np.zeros(0)
        if not isinstance(pre_bend, bool | np.bool_):
            raise ValueError(f"pre_bend must be True or False, got {pre_bend!r}")
        self.pre_bend = bool(pre_bend)
        self.bend_tolerance = fraction("bend_tolerance", bend_tolerance)
        self.bending = np.zeros(0, dtype=bool)
        self.bend_steps = np.zeros(0, dtype=int)
        self.plans: list[list[Piece]] = []
        self.piece = np.zeros(0, dtype=int)
        self.s_ref = np.zeros(0)
        self.s_proj = np.zeros(0)
        self.stopped = np.zeros(0, dtype=bool)
        #: [m] length of each env's planned path (at curvature_margin * c_max)
        self.planned_length = np.zeros(0)
        #: how often each env planned again after arriving off target
        self.replans = np.zeros(0, dtype=int)
        self.last_plan_length = 0.0

    @property
    def plan_radius(self) -> float:
        """[m] the turning radius the plan uses."""
        return 1.0 / (self.curvature_margin * self.c_max)

    def _allocate(self, n: int) -> None:
        self.plans = [[] for _ in range(n)]
        self.piece = np.zeros(n, dtype=int)
        self.s_ref = np.zeros(n)
        self.s_proj = np.zeros(n)
        self.stopped = np.zeros(n, dtype=bool)
        self.planned_length = np.zeros(n)
        self.replans = np.zeros(n, dtype=int)
        self.held_c = np.full(n, np.nan)
        self.bending = np.zeros(n, dtype=bool)
        self.bend_steps = np.zeros(n, dtype=int)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        x, y, phi = self.goal_frame_pose(obs)
        for i in np.flatnonzero(mask):
            self.replans[i] = 0
            self._plan(int(i), float(x[i]), float(y[i]), float(phi[i]))
            self.planned_length[i] = self.last_plan_length

    def _plan(self, i: int, x: float, y: float, phi: float) -> None:
        """Plan env ``i``'s path from (x, y, phi) in the goal frame: the shortest path to the start of a
        straight ``runway`` onto the goal (driven forward, or in reverse where that is shorter), then the runway."""
        from cfr_gym.paths.bounded_curvature import sample_path, shortest_length

        start = (x, y, phi)
        signs = (1.0,) if self.motion_class == "forward" else (1.0, -1.0)
        sign = min(
            signs,
            key=lambda s: shortest_length(start, (-s * self.runway, 0.0, 0.0), self.plan_radius, self.motion_class),
        )
        path = sample_path(start, (-sign * self.runway, 0.0, 0.0), self.plan_radius, self.motion_class, 0.01)
        poses, direction = path.poses, path.direction
        if self.runway > 0.0:
            steps = np.linspace(-sign * self.runway, 0.0, max(2, round(self.runway / 0.01) + 1))[1:]
            runway = np.column_stack([steps, np.zeros_like(steps), np.zeros_like(steps)])
            poses = np.vstack([poses, runway])
            direction = np.concatenate([direction[:-1], [sign], np.full(steps.size, sign)])
        pieces = split_pieces(poses, direction, 1.0 / self.plan_radius)
        self.plans[i] = [with_runout(p, self.lead + 0.05) for p in pieces]
        if self.traction_envelope is not None:
            frame = self.facts.robot.frame
            for piece in self.plans[i]:
                piece.speed = grip_speed_profile(
                    piece, self.u_max, frame.psi_max, frame.length, self.traction_envelope, self.deceleration
                )
        self.last_plan_length = float(path.arc[-1]) + self.runway
        self.stopped[i] = not self.plans[i]
        self._enter_piece(i, 0)

    def _enter_piece(self, i: int, k: int) -> None:
        """Env ``i`` starts piece ``k`` of its plan: its reference ``lead`` ahead, bending first if ``pre_bend``."""
        self.piece[i] = k
        self.s_ref[i] = min(self.lead, self.plans[i][k].length) if self.plans[i] else 0.0
        self.s_proj[i] = 0.0
        self.bending[i] = self.pre_bend
        self.bend_steps[i] = 0

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        x, y, phi = self.goal_frame_pose(obs)
        seen_c = self.read(obs, "curvature")
        u = np.zeros(self.num_envs)
        c = np.zeros(self.num_envs)
        for i in range(self.num_envs):
            if not self.stopped[i]:
                u[i], c[i] = self._track(i, float(x[i]), float(y[i]), float(phi[i]), float(seen_c[i]))
                sent = min(max(c[i], -self.c_max), self.c_max)  # the hold compares what the env will see
                if abs(sent - self.held_c[i]) < self.curvature_hold:
                    c[i] = sent = self.held_c[i]
                self.held_c[i] = sent
        return u, c

    def _track(self, i: int, x: float, y: float, phi: float, seen_c: float) -> tuple[float, float]:
        """(u [m/s], c [1/m]) for env ``i`` at (x, y, phi) in the goal frame; ``seen_c`` [1/m] is the
        observed curvature."""
        pieces = self.plans[i]
        piece = pieces[self.piece[i]]
        last = self.piece[i] == len(pieces) - 1
        heading = phi if piece.direction > 0 else phi + math.pi  # the turned-about robot on reverse pieces
        # the reference point stays at least `lead` ahead of the robot's projection, so |e| >= lead
        # and the law (its 1/e terms) stays regular; past the piece's end it runs on along the run-out
        self.s_proj[i] = piece.project(x, y, float(self.s_proj[i]))
        remaining = piece.end - float(self.s_proj[i])
        if remaining <= (self.stop_radius if last else self.cusp_tolerance):
            if last:
                # on target (the policy's own tolerance), or out of re-plans: stop; else plan again
                # from here (a short manoeuvre with reversing, a loop without)
                on_target = math.hypot(x, y) <= self.goal_position and abs(float(wrap(phi))) <= self.goal_heading
                if on_target or self.replans[i] >= self.max_replans:
                    self.stopped[i] = True
                    return 0.0, 0.0
                self.replans[i] += 1
                self._plan(i, x, y, phi)
                return self._track(i, x, y, phi, seen_c)
            self._enter_piece(i, int(self.piece[i]) + 1)
            return self._track(i, x, y, phi, seen_c)
        if self.bending[i]:
            # bend the frame at rest to the piece's first curvature before driving it: the frame
            # bends at a finite rate, and a short piece after a cusp is over before a moving robot
            # has bent from the last piece's arc to its own. The wait is bounded: the curvature
            # observed is odometry's, quantised, and a bend it never sees must not stall the robot
            target = piece.direction * piece.at(min(self.lead, piece.end))[3]
            off = abs(seen_c - target) > self.bend_tolerance * self.c_max
            if off and self.bend_steps[i] * self.dt < PRE_BEND_SECONDS:
                self.bend_steps[i] += 1
                return 0.0, target
            self.bending[i] = False
            self.bend_steps[i] = 0
        # stop at the piece's end: at most the speed from which `deceleration` stops within the
        # remaining arc, and at most k_end times it (an exponential final approach); and the profile
        cap = min(
            math.sqrt(2.0 * self.deceleration * remaining),
            self.k_end * remaining,
            piece.speed_at(float(self.s_proj[i])),
        )
        if self.law == "frenet":
            u_v, c_v = self._frenet(piece, x, y, heading, float(self.s_proj[i]))
            return piece.direction * min(u_v, cap), piece.direction * c_v
        self.s_ref[i] = min(max(self.s_ref[i], self.s_proj[i] + self.lead), piece.length)
        px, py, pphi, pc = piece.at(float(self.s_ref[i]))
        ch, sh = math.cos(pphi), math.sin(pphi)
        dx, dy = x - px, y - py
        e, theta, alpha = (
            float(v[0])
            for v in signed_polar(np.array([ch * dx + sh * dy]), np.array([-sh * dx + ch * dy]), wrap(heading - pphi))
        )
        u_v, c_v, s_dot = self._follow(e, theta, alpha, pc)
        self.s_ref[i] = min(self.s_ref[i] + s_dot * self.dt, piece.length)
        return piece.direction * min(u_v, cap), piece.direction * c_v  # the same curvature at any speed

    def _frenet(self, piece: Piece, x: float, y: float, heading: float, s: float) -> tuple[float, float]:
        """(u, c) of Samson's path-following law on the Frenet errors at the projection ``s`` [m].

        ``c = c_s cos(h) / (1 - d c_s) - k_d d sin(h)/h - k_h h`` with lateral error ``d`` [m] and
        heading error ``h`` [rad]: in arc length, ``d'' + k_h d' + k_d d = 0`` near the path.
        """
        px, py, pphi, _ = piece.at(s)
        # curvature feedforward previewed `preview` s ahead: the frame bends at a finite rate
        pc = piece.at(min(s + self.preview * self.u_max, piece.end))[3]
        d = -math.sin(pphi) * (x - px) + math.cos(pphi) * (y - py)
        h = float(wrap(heading - pphi))
        sinc = math.sin(h) / h if abs(h) > 1e-9 else 1.0
        denominator = max(1.0 - d * pc, 0.2)
        c = pc * math.cos(h) / denominator - self.k_d * d * sinc - self.k_h * h
        return self.u_max, c

    def _follow(self, e: float, theta: float, alpha: float, c_path: float) -> tuple[float, float, float]:
        """(u, c, s') of the signed-polar following law (66), (67), (70) with k4 = 0, (75), (76)."""
        cos_alpha = math.cos(alpha)
        if abs(cos_alpha) < 0.05:
            cos_alpha = math.copysign(0.05, cos_alpha)
        # the reference point may not outrun the robot: keep (66)'s u within u_max
        s_fastest = max((self.u_max * abs(cos_alpha) + self.k1 * e) / math.cos(theta), 0.0)
        s_dot = min(self.u_max, s_fastest)
        inside = abs(e) <= self.epsilon
        e_eval = math.copysign(self.epsilon, e if e != 0.0 else -1.0) if inside else e
        u = s_dot if inside else (s_dot * math.cos(theta) - self.k1 * e) / cos_alpha
        c2 = float(_heading_rate(np.array([e_eval]), np.array([theta]), np.array([alpha]), np.array([u]),
                                 np.array([s_dot]), self.k2, self.k3)[0])  # fmt: skip
        safe_u = u if abs(u) > 1e-6 else 1e-6
        return u, (c2 + s_dot * c_path) / safe_u, s_dot


GRIP_KEEPING = {"curvature_margin": 0.8, "k_d": 32.0, "k_h": 12.0, "k_end": 4.0, "curvature_hold": 0.3}
"""The settings the two registered trackers share (docs/benchmark.md, "The plan-then-track peers")."""


class DubinsTrack(PlanTrackParking):
    """:class:`PlanTrackParking` in the forward class: the Dubins path, no cusps, at its grip-keeping settings."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="forward", **{**GRIP_KEEPING, "traction_envelope": 0.8, **kwargs})


class ReedsSheppTrack(PlanTrackParking):
    """:class:`PlanTrackParking` in the reversing class: the Reeds-Shepp path, reversing on its reverse pieces,
    bending at rest before each piece, at its grip-keeping settings."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(
            env, motion_class="reversing", **{**GRIP_KEEPING, "pre_bend": True, "bend_tolerance": 0.2, **kwargs}
        )
