"""Per-episode metrics every task shares, and their aggregates.

:func:`common_metrics`: max |c| and max |dc/dt|, max traction usage, slip distance, chord
mismatch, control effort, direction reversals, duration; :func:`aggregate` and
:func:`bootstrap_interval` over episodes. Each task's own metrics live in its folder
(``cfr_gym/tasks/<name>/metrics.py``, named by its spec's ``metrics``) and add these.
Every quantity is measured on the truth (the env's ``info``), not on what the robot believes.
"""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.runner import EpisodeRecord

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
