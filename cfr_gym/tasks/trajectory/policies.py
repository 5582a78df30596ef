"""The reference policies of trajectory tracking: the thesis's (45) and a Lyapunov tracking law.

Both read only the observation (the reference's feedforward and the tracking error in the
robot frame), as any agent does.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, DynamicExtension, FloatArray, positive


class FeedforwardTracker(BasePolicy):
    """The thesis's trajectory tracking, (45): the dynamic extension driven by the reference's feedforward.

    .. math:: u_a' = u_t' + k_u (u_t - u_a), \\qquad c_a' = c_t' + k_c (c_t - c_a)

    with (u_t, c_t) = (u_r(t), c_r(t)) read from the observation, from the robot's measured (u, c)
    at the episode start. This is the thesis's case as it states it ("tracking a specified velocity
    and curvature trajectory"): there is no position feedback, so an initial offset stays and
    whatever the wheel loops, the frame and traction lose against the kinematic model accumulates.

    Args:
        env: a cfr-gym trajectory env in motion mode.
        k_u, k_c: extension gains [1/s] (thesis: 0.75, 0.25).
    """

    def __init__(self, env: Any, k_u: float = 0.75, k_c: float = 0.25) -> None:
        super().__init__(env)
        self.extension = DynamicExtension(k_u, k_c)

    def _allocate(self, n: int) -> None:
        self.extension.allocate(n)

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        u_t, c_t = self.read(obs, "reference_speed"), self.read(obs, "reference_curvature")
        self.extension.start(mask, u_t, c_t, self.read(obs, "speed"), self.read(obs, "curvature"))

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        u_t, c_t = self.read(obs, "reference_speed"), self.read(obs, "reference_curvature")
        return self.extension.step(u_t, c_t, self.dt, fresh)


class LyapunovTracker(BasePolicy):
    """Kanayama's Lyapunov tracking law (Kanayama, Kimura, Miyazaki and Noguchi, ICRA 1990) in curvature form.

    With (e_x, e_y) the reference position in the robot frame and e_phi = phi_r - phi:

    .. math::
        u = u_r \\cos e_\\phi + k_x e_x, \\qquad
        \\omega = u_r c_r + u_r (k_y e_y + k_\\phi \\sin e_\\phi), \\qquad c = \\omega / u

    V = (e_x^2 + e_y^2)/2 + (1 - cos e_phi)/k_y has V' <= 0 for a unicycle (the equivalent-curvature
    model of O, (16)-(21)); the curvature is taken as omega / u where |u| >= ``min_speed`` and as its
    limit c_r + k_y e_y + k_phi sin(e_phi) below (the robot at rest, where the reference starts).
    Commands are held within u_max and c_max.

    Args:
        env: a cfr-gym trajectory env in motion mode.
        k_x: [1/s] along-track gain.
        k_y: [1/m^2] cross-track gain.
        k_phi: [1/m] heading gain. The defaults damp the cross-track error critically at 0.15 m/s
            with a natural frequency of 0.5 rad/s (k_y u_r^2 = 0.27, k_phi u_r = 0.9 1/s).
        min_speed: [m/s] below it the curvature takes its low-speed form.
    """

    def __init__(
        self, env: Any, k_x: float = 0.8, k_y: float = 12.0, k_phi: float = 6.0, min_speed: float = 0.02
    ) -> None:
        super().__init__(env)
        self.k_x = positive("k_x", k_x)
        self.k_y = positive("k_y", k_y)
        self.k_phi = positive("k_phi", k_phi)
        self.min_speed = positive("min_speed", min_speed)

    def _allocate(self, n: int) -> None:
        pass

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        pass

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        e_x, e_y = self.read(obs, "along_error"), self.read(obs, "cross_error")
        e_phi = -self.heading(obs, "sin_heading_error", "cos_heading_error")  # the entries give phi - phi_r
        u_r, c_r = self.read(obs, "reference_speed"), self.read(obs, "reference_curvature")
        u = u_r * np.cos(e_phi) + self.k_x * e_x
        correction = self.k_y * e_y + self.k_phi * np.sin(e_phi)
        slow = np.abs(u) < self.min_speed
        c = np.where(slow, c_r + correction, (u_r * c_r + u_r * correction) / np.where(slow, 1.0, u))
        u_max = self.facts.scaling.u_max
        return np.clip(u, -u_max, u_max), np.clip(c, -self.c_max, self.c_max)
