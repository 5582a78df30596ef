"""Plots read at a glance: Pareto fronts per task, rliable performance profiles, bound overlays.

* ``pareto_parking.png``: per policy, median time ratio to the bound of its class against peak
  traction usage (left) and slip distance (right); forward-class policies as circles, reversing
  as triangles. Lower-left is better on both axes.
* ``pareto_path.png``: per policy, median RMS cross-track error against speed-tracking error.
* ``performance_profiles.png``: the fraction of scenarios (and seeds) with normalised score
  above tau, with bootstrap bands (rliable).
* ``bounds/<scenario>.png``: each parking scenario's trajectories with the shortest forward
  (Dubins) and reversing (Reeds-Shepp) paths of the bound drawn in.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.evaluation.benchmark_plots import _pyplot, plot_file_name

MARKERS = {"forward": "o", "reversing": "^"}


def _median(episodes: list[dict[str, Any]], key: str) -> float:
    values = np.array([e["metrics"].get(key, math.nan) for e in episodes], dtype=np.float64)
    values = values[np.isfinite(values)]
    return float(np.median(values)) if values.size else math.nan


def _scatter(ax: Any, episodes: list[dict[str, Any]], x_key: str, y_key: str) -> None:
    for label in dict.fromkeys(e["policy"] for e in episodes):
        runs = [e for e in episodes if e["policy"] == label]
        x, y = _median(runs, x_key), _median(runs, y_key)
        if not (math.isfinite(x) and math.isfinite(y)):
            continue
        marker = MARKERS.get(runs[0].get("motion_class", ""), "s")
        ax.scatter([x], [y], marker=marker, s=50)
        ax.annotate(label, (x, y), fontsize=7, xytext=(4, 4), textcoords="offset points")
    ax.grid(alpha=0.3)


def plot_pareto(episodes: list[dict[str, Any]], folder: Path) -> list[Path]:
    """The Pareto plots of both tasks (see the module docstring)."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    parking = [e for e in episodes if e["task"] == "parking"]
    if parking:
        fig, axes = plt.subplots(1, 2, figsize=(10, 4.2), dpi=90)
        for ax, key, name in ((axes[0], "max_traction_usage", "peak traction usage [mu N]"),
                              (axes[1], "slip_distance", "slip distance [m]")):  # fmt: skip
            _scatter(ax, parking, key, "time_ratio")
            ax.set_xlabel(name)
            ax.set_ylabel("time to goal / bound of its class (median)")
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
        axes[0].axvline(1.0, color="r", lw=0.8, ls=":")
        fig.suptitle("Parking: circles forward class, triangles reversing; the dashed line is the bound", fontsize=9)
        fig.tight_layout()
        written.append(folder / "pareto_parking.png")
        fig.savefig(written[-1])
        plt.close(fig)
    path = [e for e in episodes if e["task"] == "path"]
    if path:
        fig, ax = plt.subplots(figsize=(5.5, 4.2), dpi=90)
        _scatter(ax, path, "speed_tracking_error", "rms_cross_track")
        ax.set_xlabel("speed-tracking error [m/s] (median)")
        ax.set_ylabel("RMS cross-track error [m] (median)")
        ax.set_title("Path following", fontsize=9)
        fig.tight_layout()
        written.append(folder / "pareto_path.png")
        fig.savefig(written[-1])
        plt.close(fig)
    return written


def plot_performance_profiles(episodes: list[dict[str, Any]], folder: Path) -> Path | None:
    """rliable's performance profiles of the normalised parking score (None without scores)."""
    from cfr_gym.evaluation.statistics import performance_profiles, score_matrices

    matrices = score_matrices(episodes)
    if not matrices:
        return None
    plt = _pyplot()
    taus = np.linspace(0.0, 1.0, 51)
    profiles, cis = performance_profiles(matrices, taus, reps=500)
    fig, ax = plt.subplots(figsize=(6, 4), dpi=90)
    for name, profile in profiles.items():
        ax.plot(taus, profile, label=name)
        ax.fill_between(taus, cis[name][0], cis[name][1], alpha=0.15)
    ax.set_xlabel("normalised score tau (bound time / time to goal)")
    ax.set_ylabel("fraction of scenarios with score > tau")
    ax.legend(fontsize=7)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "performance_profiles.png"
    fig.savefig(path)
    plt.close(fig)
    return path


def plot_bound_overlays(episodes: list[dict[str, Any]], folder: Path) -> list[Path]:
    """One PNG per parking scenario: trajectories and the bound paths of both classes."""
    plt = _pyplot()
    written = []
    parking = [e for e in episodes if e["task"] == "parking" and "bound_xy" in e]
    for scenario in dict.fromkeys(e["scenario"] for e in parking):
        runs = [e for e in parking if e["scenario"] == scenario]
        folder.mkdir(parents=True, exist_ok=True)
        fig, ax = plt.subplots(figsize=(5, 5), dpi=90)
        drawn: set[str] = set()
        for run in runs:
            cls = run.get("motion_class", "")
            if cls not in drawn:
                xy = np.asarray(run["bound_xy"])
                name = "Dubins" if cls == "forward" else "Reeds-Shepp"
                ax.plot(xy[:, 0], xy[:, 1], color="k", lw=3, alpha=0.35, ls="-" if cls == "forward" else "--",
                        label=f"{name} bound ({run['metrics']['bound_length']:.2f} m)")  # fmt: skip
                drawn.add(cls)
            traj = np.asarray(run["trajectory"])
            ok = "ok" if run["metrics"]["success"] else "failed"
            ax.plot(traj[:, 0], traj[:, 1], lw=1.3, label=f"{run['policy']} ({ok})")
        ax.plot([0.0], [0.0], "g*", ms=12)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(scenario, fontsize=9)
        ax.legend(fontsize=6, loc="best")
        ax.grid(alpha=0.3)
        fig.tight_layout()
        path = folder / plot_file_name(scenario)  # distinct for distinct names, as the trajectory plots
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written
