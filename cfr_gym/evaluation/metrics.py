"""Per-episode metrics, one extractor for every controller, and their aggregates.

Parking: success; final position and heading error; time to success; path length; direction
reversals; max |c| and max |dc/dt|; max traction usage; slip distance; control effort.
Path following: RMS, max and CVaR of the cross-track error after convergence; heading-error RMS;
time to converge; completion; speed-tracking error; max traction usage.
Every quantity is measured on the truth (the env's ``info``), not on what the robot believes.
"""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.runner import EpisodeRecord

CONVERGED = 0.02  # [m] cross-track error that counts as converged
REVERSAL_DEADBAND = 0.005  # [m/s] speeds inside it do not count as a direction


def _reversals(speed: np.ndarray) -> int:
    moving = speed[np.abs(speed) > REVERSAL_DEADBAND]
    return int(np.count_nonzero(np.diff(np.sign(moving)) != 0))


def common_metrics(record: EpisodeRecord) -> dict[str, float]:
    """What every task's episode reports: curvature and its rate, traction, slide, effort, reversals, duration."""
    info, dt = record.info, record.step_seconds
    curvature = info["measured_curvature"]
    voltages = info["wheel_voltages"][1:]
    return {
        "max_abs_curvature": float(np.max(np.abs(curvature))),
        "max_abs_curvature_rate": float(np.max(np.abs(np.diff(curvature))) / dt) if curvature.size > 1 else 0.0,
        "max_traction_usage": float(np.max(info["traction_usage"])),
        "slip_distance": float(info["slip_distance"][-1]),
        "chord_mismatch": float(info["chord_mismatch_distance"][-1]) if "chord_mismatch_distance" in info else math.nan,
        "control_effort": float(np.sqrt(np.mean(np.square(voltages)))) if voltages.size else 0.0,
        "reversals": float(_reversals(info["speed"] if "speed" in info else info["measured_speed"])),
        "duration": record.duration,
    }


def parking_metrics(record: EpisodeRecord) -> dict[str, float]:
    """Metrics of a CFRParking-v1 episode."""
    info = record.info
    pose = info["true_pose"]
    metrics = {
        "success": float(record.success),
        "final_position_error": float(info["position_error"][-1]),
        "final_heading_error": float(abs(info["heading_error"][-1])),
        "time_to_success": record.duration if record.success else math.nan,
        "path_length": float(np.sum(np.hypot(np.diff(pose[:, 0]), np.diff(pose[:, 1])))),
    }
    metrics.update(common_metrics(record))
    return metrics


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


def bootstrap_interval(
    values: np.ndarray, level: float = 0.95, resamples: int = 2000, seed: int = 0
) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean (NaNs dropped; NaN if none left).

    The values are sorted first: the interval does not depend on the order they come in (parallel
    episodes finish in any order).
    """
    data = np.asarray(values, dtype=np.float64)
    data = np.sort(data[np.isfinite(data)])
    if data.size == 0:
        return math.nan, math.nan
    rng = np.random.default_rng(seed)
    means = data[rng.integers(0, data.size, (resamples, data.size))].mean(axis=1)
    tail = (1.0 - level) / 2.0
    return float(np.quantile(means, tail)), float(np.quantile(means, 1.0 - tail))


def aggregate(rows: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Mean, std, count and 95 % bootstrap CI of every metric over episodes (NaNs skipped; any order: same numbers)."""
    keys = sorted({k for row in rows for k in row})
    out: dict[str, dict[str, float]] = {}
    for key in keys:
        values = np.array([row.get(key, math.nan) for row in rows], dtype=np.float64)
        finite = np.sort(values[np.isfinite(values)])  # sorted: the sums do not depend on the episodes' order
        low, high = bootstrap_interval(finite)
        out[key] = {
            "mean": float(finite.mean()) if finite.size else math.nan,
            "std": float(finite.std()) if finite.size else math.nan,
            "n": int(finite.size),
            "ci_low": low,
            "ci_high": high,
        }
    return out
