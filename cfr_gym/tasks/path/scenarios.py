"""The path-following scenarios: the task's part of the ``thesis``, ``standard`` and ``quick`` suites."""

from __future__ import annotations

from typing import Any

from cfr_gym.evaluation.scenarios import Scenario
from cfr_gym.paths import make_path
from cfr_gym.tasks.path import TASK


def thesis_paths() -> list[Scenario]:
    """The chapter VI paths: line, sine and the 1 m circle at 0.1 m/s."""
    return [
        Scenario(f"path-{path}", TASK.env_id, {"path": path, "s_des": 0.1}, None, 120.0, 0)
        for path in ("line", "sine", "circle")
    ]


def standard_paths() -> list[Scenario]:
    """The paths (line, sine, circle, random) at three speeds and three offsets (version ``SUITE_VERSION``)."""
    scenarios = []
    for path in ("line", "sine", "circle", "random"):
        geometry = None if path == "random" else make_path(path)
        for s_des in (0.05, 0.1, 0.2):
            for k, offset in enumerate((0.0, 0.15, -0.3)):
                kwargs: dict[str, Any] = {"path": path, "s_des": s_des}
                if geometry is None:  # a new path each seed: the offset is the bound of the drawn start
                    kwargs["start_lateral"] = max(abs(offset), 0.01)
                    start: tuple[float, float, float] | None = None
                else:
                    x, y, phi = geometry.pose_from_errors(0.0, offset, 0.0)
                    start = (float(x), float(y), float(phi))
                length = 6.3 if geometry is None else geometry.length
                seconds = 1.5 * length / s_des + 10.0
                name = f"path-{path}-{s_des:.2f}-offset{offset:+.2f}"
                scenarios.append(Scenario(name, TASK.env_id, kwargs, start, seconds, 100 + k))
    return scenarios


def quick_paths() -> list[Scenario]:
    """The thesis's line and circle, for CI."""
    thesis = thesis_paths()
    return [thesis[0], thesis[2]]
