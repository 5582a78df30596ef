"""Metrics of a CFRParking-v1 episode: success; final position and heading error; time to success;
path length; and the metrics every task shares (:func:`cfr_gym.evaluation.metrics.common_metrics`).

Measured on the truth (the env's ``info``). The bound, the fair time limit and the friction
metrics the benchmark adds to each parking episode are its episode hook's
(:mod:`cfr_gym.evaluation.fair`).
"""

from __future__ import annotations

import math

import numpy as np

from cfr_gym.evaluation.metrics import common_metrics
from cfr_gym.evaluation.runner import EpisodeRecord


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
