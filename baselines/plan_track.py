"""Plan-then-track parking: the shortest Dubins / Reeds-Shepp path, followed piece by piece.

At the start of an episode the policy plans, from the observed start pose to the goal, the
shortest path of turning radius ``1 / (curvature_margin * c_max)`` (OMPL's Dubins state space for
the forward class, Reeds-Shepp for the reversing class; :mod:`cfr_gym.paths.bounded_curvature`). The
path splits at its cusps into pieces of one direction. Each piece is tracked with the
signed-polar path-following law of the thesis, (46)-(76), with its reference point moving at up
to ``u_max``; a reverse piece is tracked by the same law applied to the robot turned about
(heading + pi), since with ``u -> -u`` and ``c -> -c`` the equivalent-curvature model (16)-(18)
is the same car driving forward. At the end of a piece the signed-polar parking law (78)
brings O onto the piece's end pose: to within ``cusp_tolerance`` at a cusp (then the next piece
begins) and to a stop within ``epsilon`` at the goal.

``curvature_margin < 1`` plans on slightly wider arcs than the robot can drive, leaving the
tracking law curvature to correct errors without saturating at c_max.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, fraction, positive
from cfr_gym.baselines.signed_polar import _heading_rate, signed_polar
from cfr_gym.model.angles import wrap_angle as wrap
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

    @property
    def length(self) -> float:
        return float(self.s[-1])

    def project(self, x: float, y: float, s_hint: float, window: float = 0.3) -> float:
        """[m] arc length of the sample nearest (x, y) within ``window`` of ``s_hint`` (ahead or behind)."""
        a = int(np.searchsorted(self.s, s_hint - window))
        b = int(np.searchsorted(self.s, s_hint + window)) + 1
        near = np.hypot(self.x[a:b] - x, self.y[a:b] - y)
        return float(self.s[a + int(np.argmin(near))]) if near.size else float(self.s[-1])

    def at(self, s: float) -> tuple[float, float, float, float]:
        """(x, y, phi, curvature) at arc length ``s`` [m] (clipped to the piece)."""
        s = min(max(s, 0.0), self.length)
        return (
            float(np.interp(s, self.s, self.x)),
            float(np.interp(s, self.s, self.y)),
            float(np.interp(s, self.s, self.phi)),
            float(np.interp(s, self.s, self.curvature)),
        )


def split_pieces(poses: FloatArray, direction: FloatArray) -> list[Piece]:
    """The sampled path (``bounds.sample_path``) cut at its cusps into :class:`Piece` s."""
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
        curvature = np.concatenate([turn, turn[-1:]])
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
        self.plans[i] = [with_runout(p, self.lead + 0.05) for p in split_pieces(poses, direction)]
        self.last_plan_length = float(path.arc[-1]) + self.runway
        self.piece[i] = 0
        self.s_ref[i] = min(self.lead, self.plans[i][0].length) if self.plans[i] else 0.0
        self.s_proj[i] = 0.0
        self.stopped[i] = not self.plans[i]

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        x, y, phi = self.goal_frame_pose(obs)
        u = np.zeros(self.num_envs)
        c = np.zeros(self.num_envs)
        for i in range(self.num_envs):
            if not self.stopped[i]:
                u[i], c[i] = self._track(i, float(x[i]), float(y[i]), float(phi[i]))
        return u, c

    def _track(self, i: int, x: float, y: float, phi: float) -> tuple[float, float]:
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
                return self._track(i, x, y, phi)
            self.piece[i] += 1
            self.s_ref[i] = min(self.lead, pieces[self.piece[i]].length)
            self.s_proj[i] = 0.0
            return self._track(i, x, y, phi)
        if self.law == "frenet":
            u_v, c_v = self._frenet(piece, x, y, heading, float(self.s_proj[i]))
            cap = min(math.sqrt(2.0 * self.deceleration * remaining), self.k_end * remaining)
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
        # stop at the piece's end: at most the speed from which `deceleration` stops within the
        # remaining arc, and at most k_end times it (an exponential final approach)
        cap = min(math.sqrt(2.0 * self.deceleration * remaining), self.k_end * remaining)
        if u_v > cap:
            c_v *= 1.0  # the same curvature: the path geometry does not change with speed
            u_v = cap
        self.s_ref[i] = min(self.s_ref[i] + s_dot * self.dt, piece.length)
        return piece.direction * u_v, piece.direction * c_v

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


class DubinsTrack(PlanTrackParking):
    """:class:`PlanTrackParking` in the forward class: the Dubins path, no cusps."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="forward", **kwargs)


class ReedsSheppTrack(PlanTrackParking):
    """:class:`PlanTrackParking` in the reversing class: the Reeds-Shepp path, reversing on its reverse pieces."""

    def __init__(self, env: Any, **kwargs: Any) -> None:
        super().__init__(env, motion_class="reversing", **kwargs)
