"""The trajectory-tracking scenarios: the ``trajectory`` suite and its ``quick`` part."""

from __future__ import annotations

from cfr_gym.evaluation.scenarios import Scenario
from cfr_gym.tasks.trajectory import TASK

#: [s] the limit of every scenario: the longest built-in reference (the figure eight, 85.8 s) and a margin
SCENARIO_SECONDS = 100.0


def trajectory_suite() -> list[Scenario]:
    """The line, the circle and the figure eight from three starts each (on it, 5 cm left, 5 cm right and
    turned), and eight seeded random references from drawn starts."""
    scenarios = []
    starts = {"on": (0.0, 0.0, 0.0), "left": (0.0, 0.05, 0.1), "right": (0.0, -0.05, -0.1)}
    for reference in ("line", "circle", "figure_eight"):
        for where, start in starts.items():
            name = f"track-{reference}-{where}"
            scenarios.append(Scenario(name, TASK.env_id, {"reference": reference}, start, SCENARIO_SECONDS, 0))
    for k in range(8):
        scenarios.append(
            Scenario(f"track-random-{k}", TASK.env_id, {"reference": "random"}, None, SCENARIO_SECONDS, 300 + k)
        )
    return scenarios


def quick_trajectories() -> list[Scenario]:
    """The circle from 5 cm left, for CI."""
    return [s for s in trajectory_suite() if s.name == "track-circle-left"]
