"""Signed-polar (Tayebi-style) laws of the thesis: point stabilisation (78)-(88), path following (46)-(76)."""

from __future__ import annotations

import warnings
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import (
    BasePolicy,
    DynamicExtension,
    FloatArray,
    SteeredPoint,
    positive,
    resolve_steer_point,
    sin_over,
)
from cfr_gym.model.angles import wrap_angle as wrap
from cfr_gym.paths import Path

VARIANTS = ("thesis",)
#: [m/s] the fastest desired path speed the path follower serves with its default gains and guard:
#: line, sine and the 1 m circle complete at 0.22 m/s; at 0.24 m/s the sine and the circle stall
#: (at 0.3 m/s the line too), see :class:`SignedPolarPathFollower`
MAX_PATH_SPEED = 0.22


def signed_polar(
    x_err: FloatArray, y_err: FloatArray, phi_err: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Signed polar coordinates (53)-(57) of a posture error in the reference frame.

    ``e`` [m] is negative in the left half plane (X < 0: behind the reference point), positive in
    the right; ``theta = atan(Y / X)`` in [-pi/2, pi/2] [rad]; ``alpha = theta - phi_err`` (wrapped).
    So ``X = e cos(theta)`` and ``Y = e sin(theta)``.
    """
    sign = np.where(x_err < 0.0, -1.0, 1.0)
    e = sign * np.hypot(x_err, y_err)
    theta = np.arctan2(sign * y_err, sign * x_err)
    return e, theta, wrap(theta - phi_err)


def lyapunov_63(e: FloatArray, theta: FloatArray, alpha: FloatArray, k3: float) -> FloatArray:
    """``V = (e^2 + alpha^2 + k3 theta^2) / 2`` (63)."""
    return 0.5 * (np.square(e) + np.square(alpha) + k3 * np.square(theta))


def check_gains_88(k1: float, k2: float, k3: float) -> str | None:
    """The reason gains break (88) (``2 k1 < k2 < k1 (1 + k3)``), or None if they satisfy it."""
    if not 2.0 * k1 < k2 < k1 * (1.0 + k3):
        return f"k2 = {k2:g} must lie in (2 k1, k1 (1 + k3)) = ({2 * k1:g}, {k1 * (1 + k3):g})"
    return None


def _gain_check(reason: str | None, on_bad_gains: str) -> None:
    if on_bad_gains not in ("raise", "warn"):
        raise ValueError(f"on_bad_gains must be 'raise' or 'warn', got {on_bad_gains!r}")
    if reason is None:
        return
    message = f"gains break condition (88): {reason}"
    if on_bad_gains == "raise":
        raise ValueError(message)
    warnings.warn(message, stacklevel=3)


def _heading_rate(
    e: FloatArray, theta: FloatArray, alpha: FloatArray, u: FloatArray, s_dot: FloatArray, k2: float, k3: float
) -> FloatArray:
    """``c2 = k2 alpha + (-u sin(alpha) + s' sin(theta)) / e - k3 theta u sin(alpha) / (e alpha)`` (67), (80)."""
    return k2 * alpha + (-u * np.sin(alpha) + s_dot * np.sin(theta) - k3 * theta * u * sin_over(alpha)) / e


def frame_rotation_term(theta: FloatArray, alpha: FloatArray, phi_s_rate: FloatArray, k3: float) -> FloatArray:
    """The term ``-(alpha + k3 theta) phi_s'`` the thesis's derivation of (69) leaves out of V'.

    The reference frame turns at ``phi_s' = s' c_path``; theta is measured in it, so the exact
    theta' carries ``-phi_s'``, which reaches V' through both ``alpha alpha'`` and ``k3 theta theta'``.
    Zero on straight paths.
    """
    return -(alpha + k3 * theta) * phi_s_rate


class SignedPolarParking(BasePolicy):
    """Point stabilisation with the signed-polar law, (78)-(88), and the dynamic extension.

    In the goal frame (``s' = 0``, ``phi_s = 0``, ``k4 = 0``):

    .. math::
        u = \\mathrm{sat}\\Big(\\frac{-k_1 e}{\\cos\\alpha}, u_{max}\\Big), \\quad
        \\phi' = k_2 \\alpha - \\frac{u \\sin\\alpha}{e} - k_3 \\theta \\frac{u \\sin\\alpha}{e \\alpha},
        \\quad c = \\phi' / u

    giving ``V' = -k1 e^2 - k2 alpha^2`` for ``V = (e^2 + alpha^2 + k3 theta^2)/2`` (63), (78)
    (saturating u keeps the sign of every term). ``e`` decays as exp(-k1 t) without crossing 0,
    so a start behind the goal (x < 0 in the goal frame, e(0) < 0) parks driving forward and a
    start in front of it parks in reverse; ``allow_reverse=False`` refuses such a start with a
    ``ValueError``. Within ``|e| <= epsilon`` (guard (75)) the commands are zero: parked.

    Gains breaking (88), ``2 k1 < k2 < k1 (1 + k3)``, raise ``ValueError`` (or warn).
    ``steer_point`` is "O" (the law as written) or "Q" (the unicycle point,
    :class:`~cfr_gym.baselines.base.SteeredPoint`); default Q under the chord feedforward, else O.
    """

    def __init__(
        self,
        env: Any,
        k1: float = 0.3,
        k2: float = 1.0,
        k3: float = 6.0,
        k_u: float = 0.75,
        k_c: float = 0.25,
        u_max: float = 0.3,
        epsilon: float = 0.005,
        allow_reverse: bool = True,
        dynamic_extension: bool = True,
        on_bad_gains: str = "raise",
        steer_point: str | None = None,
    ) -> None:
        super().__init__(env)
        self.steer_point = resolve_steer_point(steer_point, self.facts.chord_feedforward)
        self.steered = SteeredPoint(self.steer_point, self.facts.chord_feedforward, self.facts.robot.frame.length)
        self.k1, self.k2, self.k3 = positive("k1", k1), positive("k2", k2), positive("k3", k3)
        _gain_check(check_gains_88(self.k1, self.k2, self.k3), on_bad_gains)
        self.u_max = self.speed_limit(u_max)
        self.epsilon = positive("epsilon", epsilon)
        self.allow_reverse = bool(allow_reverse)
        self.use_extension = bool(dynamic_extension)
        self.extension = DynamicExtension(k_u, k_c)
        self.stopped = np.zeros(0, dtype=bool)

    def _allocate(self, n: int) -> None:
        self.extension.allocate(n)
        self.stopped = np.zeros(n, dtype=bool)

    def polar(self, obs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(e, theta, alpha)`` of the goal-frame observation, of the steered point (``steer_point``)."""
        x, y = self.read(obs, "x"), self.read(obs, "y")
        phi = self.heading(obs, "sin_heading", "cos_heading")
        x, y = self.steered.position(x, y, phi, self.read(obs, "curvature"))
        return signed_polar(x, y, phi)

    def desired(self, obs: FloatArray) -> tuple[FloatArray, FloatArray]:
        """``(u_d, c_d)`` of the law, before the extension."""
        e, theta, alpha = self.polar(obs)
        self.stopped |= np.abs(e) <= self.epsilon
        safe_e = np.where(np.abs(e) < 1e-9, -1e-9, e)
        cos_alpha = np.cos(alpha)
        cos_alpha = np.where(np.abs(cos_alpha) < 1e-6, 1e-6, cos_alpha)
        u = np.clip(-self.k1 * safe_e / cos_alpha, -self.u_max, self.u_max)
        rate = _heading_rate(safe_e, theta, alpha, u, np.zeros_like(u), self.k2, self.k3)
        safe_u = np.where(np.abs(u) < 1e-9, 1e-9, u)
        u, c = self.steered.commands_for_o(u, rate / safe_u)
        u = np.clip(u, -self.u_max, self.u_max)
        return np.where(self.stopped, 0.0, u), np.where(self.stopped, 0.0, c)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        self.stopped[mask] = False
        ahead = mask & (self.read(obs, "x") > 0.0)
        if not self.allow_reverse and np.any(ahead):
            x = float(self.read(obs, "x")[np.flatnonzero(ahead)[0]])
            raise ValueError(
                "SignedPolarParking drives forward only from a start behind the goal (x < 0 in the goal frame); "
                f"this start has x = {x:.3f} m. Use allow_reverse=True to park it in reverse."
            )
        u_d, c_d = self.desired(obs)
        self.extension.start(mask, u_d, c_d, self.read(obs, "speed"), self.read(obs, "curvature"))

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u_d, c_d = self.desired(obs)
        if not self.use_extension:
            return u_d, c_d
        self.extension.step(u_d, c_d, self.dt, fresh)
        self.extension.hold(self.stopped, np.zeros(self.num_envs), np.zeros(self.num_envs))
        return self.extension.u, self.extension.c


class SignedPolarPathFollower(BasePolicy):
    """Path following with the signed-polar law of the thesis, (46)-(76), and the dynamic extension.

    The policy keeps its own reference point at arc length ``s`` on the path, moving at (70)
    ``s' = s_des - k4 e theta / sin(theta)``. In the reference frame at ``s`` the posture error
    has signed polar coordinates ``(e, theta, alpha)`` (53)-(57); then (66), (67), (76):

    .. math::
        u = \\frac{s' \\cos\\theta - k_1 e}{\\cos\\alpha}, \\quad
        c_2 = k_2 \\alpha + \\frac{-u \\sin\\alpha + s' \\sin\\theta}{e}
              - k_3 \\theta \\frac{u \\sin\\alpha}{e \\alpha}, \\quad
        c = \\frac{c_2 + s' c_{path}}{u}

    With the thesis's state equations, ``V = (e^2 + alpha^2 + k3 theta^2)/2`` (63) has (71)
    ``V' = -k1 e^2 - k2 alpha^2 - k3 k4 theta^2 + k3 s_des theta sin(theta) / e``. The exact error
    dynamics of a reference frame that turns at ``phi_s' = s' c_path`` add
    ``-(alpha + k3 theta) phi_s'`` to V', which the thesis's derivation (it has no ``phi_s'`` in
    theta') neglects: exact on straight paths only.

    This is the law as published. No corrected variant ships: the neglected term's
    ``theta`` part cannot be cancelled through the heading channel without a ``1/alpha``
    singularity, and cancelling its ``alpha`` part alone (dropping the ``s' c_path`` feedforward)
    tracked the 1 m circle eight times worse (2.3 mm vs 0.3 mm RMS) without making V' <= 0; see
    docs/baselines.md for the measurements. :func:`frame_rotation_term` gives the neglected term.

    The reference point is also kept from outrunning the robot: ``s'`` is limited so that (66)'s
    ``u`` stays within the env's u_max, keeping ``e' = -k1 e`` feasible (without it, a saturated
    robot falls behind, (70) speeds the reference point up, and it never catches up).

    Start-up: the reference point starts ``lead`` ahead of the robot's projection (at least
    ``min_lead`` and twice the lateral offset), so ``e(0) < 0`` and ``|theta(0)| <= atan(1/2)``: the
    law is singular beside the reference point. Guard (75): within ``|e| <= epsilon`` take
    ``c1 = 0`` (u = s') and evaluate the ``1/e`` terms at ``|e| = epsilon`` so they stay bounded.

    Inside the guard ``s' = s_des``: (70)'s ``-k4 e`` with e held near ``-epsilon`` by ``u = s'``
    would run the reference point, and the robot, ``k4 epsilon`` too fast (0.12 m/s for 0.1 m/s).

    Speeds above ``max_s_des`` (default :data:`MAX_PATH_SPEED` = 0.22 m/s) are refused at the
    episode's start with a ``ValueError``. The reason: inside the guard the ``1/e`` terms of (67) are
    evaluated at ``|e| = epsilon``, so their gain on alpha grows as ``u / epsilon``; at 0.24 m/s and
    more, a bend (or the end of the path) drives the curvature command past c_max, alpha runs
    towards ±pi/2, the outrun limit ``(u_max |cos alpha| + k1 e) / cos theta`` reaches 0, and with
    ``s' = 0`` the guard's ``u = s'`` is 0: robot and reference point stop for good (a fixed point,
    not a slow start; measured on physics v2). On the loaded robot (physics v3), steering Q with
    the ``(1 - hc)`` compensation, that stall no longer reproduces on the thesis circle and sine at
    0.25 and 0.28 m/s; the refusal is kept until the random paths are re-checked above 0.22 m/s.
    Pass a larger ``max_s_des`` to run it anyway.

    The path of each episode comes from the env's published ``current_path(i)`` (or its fixed
    ``path``). ``steer_point`` is "O" (the law as written) or "Q" (the unicycle point,
    :class:`~cfr_gym.baselines.base.SteeredPoint`); default Q under the chord feedforward, else O.
    """

    def __init__(
        self,
        env: Any,
        k1: float = 0.5,
        k2: float = 1.2,
        k3: float = 3.0,
        k4: float = 0.2,
        k_u: float = 0.75,
        k_c: float = 0.25,
        epsilon: float = 0.1,
        min_lead: float = 0.3,
        s_des: float | None = None,
        max_s_des: float = MAX_PATH_SPEED,
        variant: str = "thesis",
        dynamic_extension: bool = True,
        on_bad_gains: str = "raise",
        steer_point: str | None = None,
    ) -> None:
        super().__init__(env)
        self.steer_point = resolve_steer_point(steer_point, self.facts.chord_feedforward)
        self.steered = SteeredPoint(self.steer_point, self.facts.chord_feedforward, self.facts.robot.frame.length)
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        self.k1, self.k2, self.k3, self.k4 = (
            positive(n, v) for n, v in (("k1", k1), ("k2", k2), ("k3", k3), ("k4", k4))
        )
        _gain_check(check_gains_88(self.k1, self.k2, self.k3), on_bad_gains)
        self.epsilon = positive("epsilon", epsilon)
        self.min_lead = positive("min_lead", min_lead)
        self.s_des_override = None if s_des is None else positive("s_des", s_des)
        self.max_s_des = positive("max_s_des", max_s_des)
        self.variant = variant
        self.use_extension = bool(dynamic_extension)
        self.extension = DynamicExtension(k_u, k_c)
        self.s_ref = np.zeros(0)
        self.paths: list[Path | None] = []
        #: the last step's (e, theta, alpha) and (s', phi_s') per env, for analysis
        self.last_polar = (np.zeros(0), np.zeros(0), np.zeros(0))
        self.last_rates = (np.zeros(0), np.zeros(0))

    def _allocate(self, n: int) -> None:
        self.extension.allocate(n)
        self.s_ref = np.zeros(n)
        self.paths = [None] * n

    def _path_of(self, index: int) -> Path:
        if self.facts.current_path is not None:
            return self.facts.current_path(index)
        if self.facts.path is not None:
            return self.facts.path
        raise ValueError(
            "SignedPolarPathFollower needs the episode's path: the env publishes neither current_path(i) nor a "
            "fixed path"
        )

    def _episode_paths(self) -> list[Path]:
        """Each env's path, set by ``_start`` at the env's first reset (before the law reads it)."""
        paths = [path for path in self.paths if path is not None]
        if len(paths) != len(self.paths):
            raise RuntimeError("SignedPolarPathFollower: an env's path was read before its episode started")
        return paths

    def _pose(self, obs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The odometry pose recovered from the observation and the path (see CFRPathFollow-v1)."""
        xs, ys, phis = (np.empty(self.num_envs) for _ in range(3))
        arc, lateral = self.read(obs, "arc_length"), self.read(obs, "lateral_error")
        heading = self.heading(obs, "sin_heading_error", "cos_heading_error")
        for i, path in enumerate(self._episode_paths()):
            s = float(np.clip(arc[i], 0.0, path.length))
            xs[i], ys[i], phis[i] = path.pose_from_errors(s, float(lateral[i]), float(heading[i]))
        return xs, ys, phis

    def _s_des(self, obs: FloatArray) -> FloatArray:
        return (
            np.full(self.num_envs, self.s_des_override) if self.s_des_override is not None else self.read(obs, "s_des")
        )

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        fast = mask & (self._s_des(obs) > self.max_s_des + 1e-9)
        if np.any(fast):
            s_des = float(self._s_des(obs)[np.flatnonzero(fast)[0]])
            raise ValueError(
                f"SignedPolarPathFollower serves s_des up to max_s_des = {self.max_s_des:g} m/s, got {s_des:g} m/s: "
                "faster, the guard's 1/epsilon terms drive the curvature past c_max and robot and reference "
                "point stop for good (see the class docstring)"
            )
        arc, lateral = self.read(obs, "arc_length"), self.read(obs, "lateral_error")
        for i in np.flatnonzero(mask):
            path = self.paths[i] = self._path_of(int(i))
            lead = max(self.min_lead, abs(float(lateral[i])))
            self.s_ref[i] = min(float(arc[i]) + lead, path.length)
        u_d, c_d = self._law(obs, advance=False)
        self.extension.start(mask, u_d, c_d, self.read(obs, "speed"), self.read(obs, "curvature"))

    def reference_speed(self, e: FloatArray, theta: FloatArray, s_des: FloatArray) -> FloatArray:
        """``s' = s_des - k4 e theta / sin(theta)`` [m/s] (70)."""
        return s_des - self.k4 * e / sin_over(theta)  # theta / sin(theta) = 1 / sinc(theta)

    def _law(self, obs: FloatArray, advance: bool) -> tuple[FloatArray, FloatArray]:
        x, y, phi = self._pose(obs)
        x, y = self.steered.position(x, y, phi, self.read(obs, "curvature"))
        s_des = self._s_des(obs)
        paths = self._episode_paths()
        pose_s = np.array([p.pose_at(float(np.clip(s, 0.0, p.length))) for p, s in zip(paths, self.s_ref, strict=True)])
        c_path = np.array(
            [p.curvature_at(float(np.clip(s, 0.0, p.length))) for p, s in zip(paths, self.s_ref, strict=True)]
        )
        ch, sh = np.cos(pose_s[:, 2]), np.sin(pose_s[:, 2])
        dx, dy = x - pose_s[:, 0], y - pose_s[:, 1]
        e, theta, alpha = signed_polar(ch * dx + sh * dy, -sh * dx + ch * dy, wrap(phi - pose_s[:, 2]))
        self.last_polar = (e, theta, alpha)
        cos_alpha = np.cos(alpha)
        cos_alpha = np.where(np.abs(cos_alpha) < 0.05, np.copysign(0.05, cos_alpha), cos_alpha)
        # the reference point may not outrun the robot: keep u of (66) within u_max, so e' = -k1 e holds
        s_fastest = np.maximum((self.facts.scaling.u_max * np.abs(cos_alpha) + self.k1 * e) / np.cos(theta), 0.0)
        inside = np.abs(e) <= self.epsilon
        # inside the guard (75) u = s' holds e near -epsilon, so (70)'s -k4 e would run the reference
        # point (and the robot with it) k4 epsilon too fast for good (20 % at 0.1 m/s): take s' = s_des
        s_law = np.where(inside, s_des, self.reference_speed(e, theta, s_des))
        s_dot = np.clip(s_law, 0.0, s_fastest)
        e_eval = np.where(inside, np.where(e < 0, -self.epsilon, self.epsilon), e)
        u = np.where(inside, s_dot, (s_dot * np.cos(theta) - self.k1 * e) / cos_alpha)  # (66), (75)
        c2 = _heading_rate(e_eval, theta, alpha, u, s_dot, self.k2, self.k3)
        self.last_rates = (s_dot, s_dot * c_path)
        safe_u = np.where(np.abs(u) < 1e-6, 1e-6, u)
        u, c = self.steered.commands_for_o(u, (c2 + s_dot * c_path) / safe_u)  # (76)
        if advance:
            lengths = np.array([p.length for p in paths])
            self.s_ref = np.clip(self.s_ref + s_dot * self.dt, 0.0, lengths)
        return u, c

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u_d, c_d = self._law(obs, advance=True)
        if not self.use_extension:
            return u_d, c_d
        return self.extension.step(u_d, c_d, self.dt, fresh)
