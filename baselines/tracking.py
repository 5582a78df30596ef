"""Trajectory tracking with the dynamic extension (45): follow any given (u_t(t), c_t(t))."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from cfr_gym.baselines.base import BasePolicy, DynamicExtension, FloatArray

Trajectory = Callable[[float], tuple[float, float]]


class TrajectoryTracker(BasePolicy):
    """Track a speed and curvature trajectory, e.g. teleoperation commands, through (45).

    .. math:: u_a' = u_t' + k_u (u_t - u_a), \\qquad c_a' = c_t' + k_c (c_t - c_a)

    from the robot's measured (u, c) at the start of the episode, so the commands are continuous
    even when the trajectory starts elsewhere, and converge to it exponentially.

    Args:
        env: any cfr-gym env in motion mode (the measured u and c are read from the observation
            entries ``speed`` and ``curvature`` every cfr-gym task has).
        trajectory: ``t [s] -> (u_t [m/s], c_t [1/m])``, t counted from the episode start.
        k_u, k_c: extension gains [1/s] (thesis: 0.75, 0.25).
    """

    def __init__(
        self,
        env: Any,
        trajectory: Trajectory,
        k_u: float = 0.75,
        k_c: float = 0.25,
    ) -> None:
        super().__init__(env)
        if not callable(trajectory):
            raise ValueError("trajectory must be a callable t -> (u, c)")
        self.trajectory = trajectory
        self.extension = DynamicExtension(k_u, k_c)
        self.elapsed = np.zeros(0)

    def _allocate(self, n: int) -> None:
        self.extension.allocate(n)
        self.elapsed = np.zeros(n)

    def _targets(self) -> tuple[FloatArray, FloatArray]:
        pairs = np.array([self.trajectory(float(t)) for t in self.elapsed], dtype=np.float64).reshape(-1, 2)
        return pairs[:, 0], pairs[:, 1]

    def _start(self, obs: FloatArray, mask: NDArray[np.bool_]) -> None:
        self.elapsed[mask] = 0.0
        u_t, c_t = self._targets()
        self.extension.start(mask, u_t, c_t, self.read(obs, "speed"), self.read(obs, "curvature"))

    def _act(self, obs: FloatArray, fresh: NDArray[np.bool_]) -> tuple[FloatArray, FloatArray]:
        self.elapsed = np.where(fresh, 0.0, self.elapsed + self.dt)
        u_t, c_t = self._targets()
        return self.extension.step(u_t, c_t, self.dt, fresh)
