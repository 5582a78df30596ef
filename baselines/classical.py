"""Classical peers, for context: pure pursuit and Stanley path following, Aicardi et al. (1995) parking."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, FloatArray, positive, sin_over
from cfr_gym.baselines.indiveri import parking_polar
from cfr_gym.tasks.path.env import PREVIEW_DISTANCES

_PREVIEW = np.asarray(PREVIEW_DISTANCES)


class PurePursuit(BasePolicy):
    """Pure pursuit on the observation's path preview: steer onto the arc through a look-ahead point.

    The look-ahead point ``lookahead`` [m] ahead of the nearest path point is interpolated from the
    preview in the robot frame; the arc through it has ``c = 2 y / (x^2 + y^2)``, saturated at
    c_max (counted in ``saturated_steps``). Speed: the observed ``s_des``.
    """

    needs_motion_actions = True

    def __init__(self, env: Any, lookahead: float = 0.4) -> None:
        super().__init__(env)
        self.lookahead = positive("lookahead", lookahead)
        if not _PREVIEW[0] <= self.lookahead <= _PREVIEW[-1]:
            raise ValueError(
                f"lookahead must lie in [{_PREVIEW[0]:g}, {_PREVIEW[-1]:g}] m (the preview), got {lookahead!r}"
            )

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        preview = self.read(obs, "preview")
        px, py = preview[:, 0::2], preview[:, 1::2]
        x = np.array([np.interp(self.lookahead, _PREVIEW, row) for row in px])
        y = np.array([np.interp(self.lookahead, _PREVIEW, row) for row in py])
        c = 2.0 * y / np.maximum(x * x + y * y, 1e-9)
        return self.read(obs, "s_des").copy(), c


class Stanley(BasePolicy):
    """The Stanley steering law on the equivalent model, with O as the reference point.

    Steering angle ``delta = -heading_error - atan(k lateral / (u + v_soft))`` (lateral error
    positive to the left), turned into curvature through the frame length as wheelbase,
    ``c = c_path + tan(delta) / l``, saturated at c_max. Speed: the observed ``s_des``.
    """

    def __init__(self, env: Any, k: float = 1.5, v_soft: float = 0.05) -> None:
        super().__init__(env)
        self.k = positive("k", k)
        self.v_soft = positive("v_soft", v_soft)
        self.wheelbase = self.facts.robot.frame.length

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        lateral = self.read(obs, "lateral_error")
        heading = self.heading(obs, "sin_heading_error", "cos_heading_error")
        u = self.read(obs, "s_des")
        delta = np.clip(-heading - np.arctan(self.k * lateral / (np.abs(u) + self.v_soft)), -1.4, 1.4)
        c = self.read(obs, "path_curvature") + np.tan(delta) / self.wheelbase
        return u.copy(), c


class AicardiParking(BasePolicy):
    """Aicardi et al. (1995) unicycle parking: a forward-and-reverse law of the kind the thesis rejects.

    With the polar coordinates of (12):

    .. math::
        u = \\gamma \\cos(\\alpha) e, \\qquad
        \\omega = k \\alpha + \\gamma \\frac{\\cos\\alpha \\sin\\alpha}{\\alpha} (\\alpha + h \\theta)

    and ``c = omega / u``. A unicycle can turn on the spot; this robot cannot: where ``|c|`` would
    exceed c_max (slow speed, large omega) the curvature saturates and the law's guarantees lapse.
    ``u`` is saturated at ``u_max``; it reverses wherever ``cos(alpha) < 0`` (cusps).
    """

    needs_motion_actions = True

    def __init__(self, env: Any, gamma: float = 0.3, k: float = 1.0, h: float = 1.0, u_max: float = 0.3) -> None:
        super().__init__(env)
        self.gamma, self.k, self.h = positive("gamma", gamma), positive("k", k), positive("h", h)
        self.u_max = self.speed_limit(u_max)

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        e, theta, alpha = parking_polar(*self.goal_frame_pose(obs))
        u = np.clip(self.gamma * np.cos(alpha) * e, -self.u_max, self.u_max)
        omega = self.k * alpha + self.gamma * np.cos(alpha) * sin_over(alpha) * (alpha + self.h * theta)
        c = omega / np.where(np.abs(u) < 1e-6, np.copysign(1e-6, u), u)
        stop = e < 0.005
        return np.where(stop, 0.0, u), np.where(stop, 0.0, c)
