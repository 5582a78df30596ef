"""Indiveri-style point stabilisation of the thesis, (22)-(44), with every guard it describes."""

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

#: the dead-zone region of chapter VI in the goal frame: x in [-0.05, 0] m, |y| <= 0.025 m
REGION = (-0.05, 0.0, 0.025)


def parking_polar(x: FloatArray, y: FloatArray, phi: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Polar coordinates of the goal seen from the robot (12): ``e`` [m], ``theta``, ``alpha`` [rad].

    ``e = sqrt(x^2 + y^2)``, ``theta = atan2(-y, -x)``, ``alpha = theta - phi`` (wrapped); the
    pose ``(x, y, phi)`` is in the goal frame.
    """
    e = np.hypot(x, y)
    theta = np.arctan2(-y, -x)
    return e, theta, wrap(theta - phi)


def lyapunov_22(theta: FloatArray, alpha: FloatArray, k2: float) -> FloatArray:
    """``V = (alpha^2 + k2 theta^2) / 2`` (22)."""
    return 0.5 * (np.square(alpha) + k2 * np.square(theta))


def check_gains_35(k1: float, k2: float, k3: float) -> str | None:
    """The reason gains break (35) (``k1 > 0, k2 > 1, 2 < k3 < k2 + 1``), or None if they satisfy it."""
    if not k1 > 0:
        return f"k1 = {k1:g} must be > 0"
    if not k2 > 1:
        return f"k2 = {k2:g} must be > 1"
    if not 2 < k3 < k2 + 1:
        return f"k3 = {k3:g} must lie in (2, k2 + 1) = (2, {k2 + 1:g})"
    return None


class IndiveriParking(BasePolicy):
    """Indiveri-style parking law of the thesis with its dynamic extension (a reference policy).

    Polar coordinates (12) of the goal, from the observation (odometry in the goal frame); then

    .. math::
        u_d = \\mathrm{sat}(k_1 e, u_{max})\\ (23), (34), \\qquad
        c_d = \\frac{\\sin\\alpha}{e} + k_2 \\theta \\frac{\\sin\\alpha}{e \\alpha} + k_3 \\frac{\\alpha}{e}\\ (26)

    so that ``V = (alpha^2 + k2 theta^2)/2`` (22) has ``V' = -(u/e) k3 alpha^2`` (27). The commands
    sent are the dynamic extension (42)-(43) of ``(u_d, c_d)``, started from the measured (u, c).

    Guards, as on the robot (chapter VI), each an option on by default:

    * ``region``: inside the 5 cm x 5 cm square left of the goal (x in [-0.05, 0] m, |y| <= 0.025 m)
      ``c_d = 0``: the robot stops steering and only closes e.
    * ``stopping rule`` (implied by the thesis, made explicit here): once in the region the robot
      never leaves it: it holds ``c_d = 0`` and stops (commands set to zero) on reaching the
      region's edge ``x = 0`` or when ``u_d`` falls below the cut-off. Without it a robot that
      enters with a small heading error creeps past the goal, leaves the region, and the ``1/e``
      curvature throws it into a loop.
    * ``cutoff`` [m/s] (default 0.003): below this desired speed the outputs are zero (the thesis's
      cure for the machine-precision breakdown of ``c_d`` as e -> 0).

    The curvature command is saturated at the robot's ``c_max`` (the env refuses more); the
    count of saturated steps is :attr:`saturated_steps`. Gains breaking (35) raise ``ValueError``
    (``on_bad_gains="warn"`` warns instead). ``u_max`` may not exceed the env's.

    Args:
        env: the env (``CFRParking-v1``, motion actions) whose published facts it uses.
        k1, k2, k3, k_u, k_c, u_max: gains (thesis: 0.3, 2, 2.9, 0.75, 0.25, 0.3 m/s).
        region: use the dead-zone region and the stopping rule.
        cutoff: [m/s] low-speed cut-off; 0 disables it.
        dynamic_extension: send (u_a, c_a) of (42)-(43); False sends (u_d, c_d) directly.
        on_bad_gains: "raise" or "warn".
        steer_point: "O" (the law as the thesis writes it) or "Q" (the unicycle point, see
            :class:`~cfr_gym.baselines.base.SteeredPoint`); default Q under the chord feedforward, else O.
    """

    def __init__(
        self,
        env: Any,
        k1: float = 0.3,
        k2: float = 2.0,
        k3: float = 2.9,
        k_u: float = 0.75,
        k_c: float = 0.25,
        u_max: float = 0.3,
        region: bool = True,
        cutoff: float = 0.003,
        dynamic_extension: bool = True,
        on_bad_gains: str = "raise",
        steer_point: str | None = None,
    ) -> None:
        super().__init__(env)
        self.steer_point = resolve_steer_point(steer_point, self.facts.chord_feedforward)
        self.steered = SteeredPoint(self.steer_point, self.facts.chord_feedforward, self.facts.robot.frame.length)
        if on_bad_gains not in ("raise", "warn"):
            raise ValueError(f"on_bad_gains must be 'raise' or 'warn', got {on_bad_gains!r}")
        self.k1, self.k2, self.k3 = positive("k1", k1), positive("k2", k2), positive("k3", k3)
        reason = check_gains_35(self.k1, self.k2, self.k3)
        if reason is not None:
            message = f"gains break condition (35) (k1 > 0, k2 > 1, 2 < k3 < k2 + 1): {reason}"
            if on_bad_gains == "raise":
                raise ValueError(message)
            warnings.warn(message, stacklevel=2)
        self.u_max = self.speed_limit(u_max)
        if not (isinstance(cutoff, int | float) and cutoff >= 0):
            raise ValueError(f"cutoff must be a speed >= 0 m/s, got {cutoff!r}")
        self.region, self.cutoff, self.use_extension = bool(region), float(cutoff), bool(dynamic_extension)
        self.extension = DynamicExtension(k_u, k_c)
        self.in_region = np.zeros(0, dtype=bool)
        self.stopped = np.zeros(0, dtype=bool)

    def _allocate(self, n: int) -> None:
        self.extension.allocate(n)
        self.in_region = np.zeros(n, dtype=bool)
        self.stopped = np.zeros(n, dtype=bool)

    def desired(self, obs: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(u_d, c_d, e)`` of (34) and (26) from goal-frame observations, before the guards."""
        x, y, phi = self.goal_frame_pose(obs)
        x, y = self.steered.position(x, y, phi, self.read(obs, "curvature"))
        e, theta, alpha = parking_polar(x, y, phi)
        u_d = np.minimum(self.k1 * e, self.u_max)
        safe_e = np.maximum(e, 1e-9)
        c_d = (np.sin(alpha) + self.k2 * theta * sin_over(alpha) + self.k3 * alpha) / safe_e
        u_d, c_d = self.steered.commands_for_o(u_d, c_d)
        return np.minimum(u_d, self.u_max), c_d, e

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        self.in_region[mask] = False
        self.stopped[mask] = False
        u_d, c_d = self._guarded(obs)
        self.extension.start(mask, u_d, c_d, self.read(obs, "speed"), self.read(obs, "curvature"))

    def _guarded(self, obs: FloatArray) -> tuple[FloatArray, FloatArray]:
        u_d, c_d, _ = self.desired(obs)
        x, y = self.read(obs, "x"), self.read(obs, "y")
        if self.region:
            low, high, half = REGION
            self.in_region |= (x >= low) & (x <= high) & (np.abs(y) <= half)
            c_d = np.where(self.in_region, 0.0, c_d)
            self.stopped |= self.in_region & ((x >= high) | (u_d < self.cutoff))
        self.stopped |= u_d < self.cutoff
        u_d = np.where(self.stopped, 0.0, u_d)
        c_d = np.where(self.stopped, 0.0, c_d)
        return u_d, c_d

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u_d, c_d = self._guarded(obs)
        if not self.use_extension:
            return u_d, c_d
        u_a, c_a = self.extension.step(u_d, c_d, self.dt, fresh)
        self.extension.hold(self.stopped, np.zeros_like(u_a), np.zeros_like(c_a))
        return self.extension.u, self.extension.c
