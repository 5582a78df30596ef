"""Figure helpers for the notebooks and docs: time series of an episode and the thesis-style plots.

Plotting is presentation only: every number comes from the simulator, the envs and the policies.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from cfr_gym.evaluation.runner import EpisodeRecord


def parking_series(record: EpisodeRecord, u_max: float, c_max: float) -> dict[str, np.ndarray]:
    """Time [s], commanded and measured u [m/s] and c [1/m], and the polar states e, theta, alpha (12) of the truth."""
    from cfr_gym.baselines.indiveri import parking_polar

    pose = record.info["true_pose"]
    e, theta, alpha = parking_polar(pose[:, 0], pose[:, 1], pose[:, 2])
    t = np.arange(pose.shape[0]) * record.step_seconds
    return {
        "t": t,
        "u_command": np.concatenate([[0.0], record.actions[:, 0] * u_max]),
        "c_command": np.concatenate([[0.0], record.actions[:, 1] * c_max]),
        "u": record.info["measured_speed"],
        "c": record.info["measured_curvature"],
        "e": e,
        "theta": theta,
        "alpha": alpha,
    }


def plot_parking_run(record: EpisodeRecord, u_max: float, c_max: float, title: str = "") -> Any:
    """Figure 19/21 style: the path, u and c against time (commanded and measured), and e, theta, alpha."""
    import matplotlib.pyplot as plt

    series = parking_series(record, u_max, c_max)
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    pose = record.info["true_pose"]
    axes[0].plot(pose[:, 0], pose[:, 1])
    axes[0].plot([0], [0], "g*", ms=12)
    axes[0].set_aspect("equal", adjustable="datalim")
    axes[0].set(xlabel="x [m]", ylabel="y [m]", title=title or "path of O")
    axes[1].plot(series["t"], series["u_command"], label="u_a command [m/s]")
    axes[1].plot(series["t"], series["u"], "--", label="u measured")
    axes[1].plot(series["t"], series["c_command"], label="c_a command [1/m]")
    axes[1].plot(series["t"], series["c"], "--", label="c measured")
    axes[1].set(xlabel="t [s]", title="speed and curvature")
    axes[1].legend(fontsize=8)
    for key in ("e", "theta", "alpha"):
        axes[2].plot(series["t"], series[key], label=key)
    axes[2].set(xlabel="t [s]", title="polar states (12)")
    axes[2].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def plot_paths(records: dict[str, EpisodeRecord], goal: bool = True, path_xy: np.ndarray | None = None) -> Any:
    """Several episodes' paths of O on one set of axes (figures 17-18, 26-29 style)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    if path_xy is not None:
        ax.plot(path_xy[:, 0], path_xy[:, 1], color="0.7", lw=5, alpha=0.6, label="path")
    for label, record in records.items():
        pose = record.info["true_pose"]
        ax.plot(pose[:, 0], pose[:, 1], label=label)
        ax.plot(pose[0, 0], pose[0, 1], "ko", ms=3)
    if goal:
        ax.plot([0], [0], "g*", ms=14)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set(xlabel="x [m]", ylabel="y [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
    return fig
