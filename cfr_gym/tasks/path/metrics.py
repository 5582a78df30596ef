"""Metrics of a CFRPathFollow-v1 episode: RMS, max and CVaR of the cross-track error after
convergence; heading-error RMS; time to converge; completion; speed-tracking error; and the
metrics every task shares (:func:`cfr_gym.evaluation.metrics.common_metrics`).

Measured on the truth (the env's ``info``).
"""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.metrics import common_metrics
from cfr_gym.evaluation.runner import EpisodeRecord

CONVERGED = 0.02  # [m] cross-track error that counts as converged


def converged_rms(record: EpisodeRecord, settle: float = 2.0) -> tuple[float, float, float]:
    """(time to converge [s], RMS and max |cross-track error| [m] from ``settle`` [s] after it).

    Converged = the first step with |lateral error| below 2 cm; inf and NaN when it never is,
    NaN when the episode ends within ``settle`` of it. The benchmark's path metrics and the
    chapter VI report both use this one definition.
    """
    lateral = np.abs(record.info["lateral_error"][1:])
    first, start = _convergence(lateral, settle, record.step_seconds)
    if first is None:
        return math.inf, math.nan, math.nan
    tail = lateral[start:]
    if tail.size == 0:
        return first * record.step_seconds, math.nan, math.nan
    return first * record.step_seconds, float(np.sqrt(np.mean(tail**2))), float(tail.max())


def _convergence(lateral: np.ndarray, settle: float, dt: float) -> tuple[int | None, int]:
    """(first step with |lateral| < 2 cm or None, the step ``settle`` [s] later, or the end if never)."""
    inside = np.flatnonzero(lateral < CONVERGED)
    if inside.size == 0:
        return None, lateral.size
    return int(inside[0]), int(inside[0] + settle / dt)


def path_metrics(record: EpisodeRecord, s_des: float | None = None, settle: float = 2.0) -> dict[str, float]:
    """Metrics of a CFRPathFollow-v1 episode; "after convergence" = from ``settle`` s after |lateral| < 2 cm.

    ``s_des`` [m/s] defaults to the episode's, from its reset info.
    """
    info, dt = record.info, record.step_seconds
    if s_des is None:
        s_des = float(record.reset_info["s_des"])
    lateral = np.abs(info["lateral_error"][1:])
    heading = np.abs(info["heading_error"][1:])
    speed = info["measured_speed"][1:]
    first, start = _convergence(lateral, settle, dt)
    tail = lateral[start:]
    worst = np.sort(tail)[-max(1, tail.size // 10) :] if tail.size else np.array([math.nan])
    length = float(record.reset_info["path_length"]) if "path_length" in record.reset_info else math.nan
    metrics = {
        "success": float(record.success),
        # the fraction of the path driven along it: a start part-way along does not count the part skipped
        "completion": float(np.clip((info["s"][-1] - info["s"][0]) / length, 0.0, 1.0))
        if length == length
        else math.nan,
        "time_to_converge": float(first * dt) if first is not None else math.nan,
        "rms_cross_track": float(np.sqrt(np.mean(tail**2))) if tail.size else math.nan,
        "max_cross_track": float(tail.max()) if tail.size else math.nan,
        "cvar90_cross_track": float(np.mean(worst)),
        "rms_heading_error": float(np.sqrt(np.mean(heading[start:] ** 2))) if tail.size else math.nan,
        "speed_tracking_error": float(np.sqrt(np.mean((speed[start:] - s_des) ** 2))) if tail.size else math.nan,
    }
    metrics.update(common_metrics(record))
    return metrics
