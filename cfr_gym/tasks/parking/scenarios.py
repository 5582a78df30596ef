"""The parking scenarios: the task's part of the ``thesis``, ``standard`` and ``quick`` suites."""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.scenarios import Scenario
from cfr_gym.tasks.parking import TASK


def polar_start(e0: float, theta0: float, phi0: float) -> tuple[float, float, float]:
    """Start pose (x [m], y [m], phi [rad]) with the goal (the origin) at polar (e0 [m], theta0 [rad]) from O (12)."""
    return (-e0 * math.cos(theta0), -e0 * math.sin(theta0), phi0)


def thesis_parking() -> list[Scenario]:
    """The chapter VI parking starts: 3 m out, four bearings by four headings."""
    scenarios = []
    for i, phi0 in enumerate((0.0, math.pi / 2, math.pi, 3 * math.pi / 2)):
        for j, theta0 in enumerate((math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4, 7 * math.pi / 4)):
            name = f"park-phi{2 * i}pi/4-theta{2 * j + 1}pi/4"
            scenarios.append(Scenario(name, TASK.env_id, {}, polar_start(3.0, theta0, phi0), None, 0))
    return scenarios


def standard_parking() -> list[Scenario]:
    """50 seeded parking starts, 1-3 m out, any bearing and heading (version ``SUITE_VERSION``)."""
    rng = np.random.default_rng(20031201)
    scenarios = []
    for k in range(50):
        distance, bearing, heading = (
            rng.uniform(1.0, 3.0),
            rng.uniform(-math.pi, math.pi),
            rng.uniform(-math.pi, math.pi),
        )
        start = (distance * math.cos(bearing), distance * math.sin(bearing), heading)
        scenarios.append(Scenario(f"park-{k:02d}", TASK.env_id, {}, start, None, k))
    return scenarios


def quick_parking() -> list[Scenario]:
    """Two thesis starts, for CI."""
    thesis = thesis_parking()
    return [thesis[0], thesis[6]]
