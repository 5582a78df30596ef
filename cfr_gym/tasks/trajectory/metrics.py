"""Metrics of a CFRTrajectoryTrack-v1 episode, measured on the true pose (the env's ``info``).

Converged = settled: the time to converge is the first step from which the position error stays
below :data:`CONVERGED` (2 cm) to the end of the episode (a start on the reference that drifts
off has not converged). The RMS and maximum errors count from that step. An episode that never
settles reports its time to converge as NaN and its errors over its second half (so a tracker
that never arrives is still ranked by how far off it stays). Success is the env's own test
(within 5 cm of the reference when it ends, never lost), as for every task. The speed and
curvature tracking errors [m/s, 1/m] compare what the robot measures with the reference's
feedforward over the whole episode: tracking (u_t, c_t) is what the thesis's (45) is built for.
"""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.fair import friction_metrics
from cfr_gym.evaluation.metrics import common_metrics
from cfr_gym.evaluation.runner import EpisodeRecord

CONVERGED = 0.02  # [m] position error that counts as converged


def tracking_window(position_error: np.ndarray, step_seconds: float) -> tuple[float, int]:
    """(time to converge [s] or NaN, the first step the errors count from) of an episode's step errors [m]."""
    outside = np.flatnonzero(position_error >= CONVERGED)
    if position_error.size == 0 or (outside.size and outside[-1] == position_error.size - 1):
        return math.nan, position_error.size // 2
    first = int(outside[-1]) + 1 if outside.size else 0
    return float(first * step_seconds), first


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(values**2))) if values.size else math.nan


def trajectory_metrics(record: EpisodeRecord) -> dict[str, float]:
    """Metrics of a CFRTrajectoryTrack-v1 episode (see the module docstring)."""
    info, dt = record.info, record.step_seconds
    error = info["position_error"][1:]
    heading = np.abs(info["heading_error"][1:])
    converge, start = tracking_window(error, dt)
    tail, heading_tail = error[start:], heading[start:]
    metrics = {
        "success": float(record.success),
        "time_to_converge": converge,
        "rms_position_error": float(np.sqrt(np.mean(tail**2))) if tail.size else math.nan,
        "max_position_error": float(tail.max()) if tail.size else math.nan,
        "rms_heading_error": float(np.sqrt(np.mean(heading_tail**2))) if heading_tail.size else math.nan,
        "final_position_error": float(error[-1]) if error.size else math.nan,
        # what the thesis's (45) promises to track: the feedforward u_r, c_r (RMS of the measured
        # minus the reference, over the whole episode)
        "speed_tracking_error": _rms(info["measured_speed"][1:] - info["reference_speed"][1:]),
        "curvature_tracking_error": _rms(info["measured_curvature"][1:] - info["reference_curvature"][1:]),
    }
    metrics.update(common_metrics(record))
    metrics.update(friction_metrics(record))
    return metrics
