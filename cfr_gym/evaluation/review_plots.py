"""Plots read at a glance: Pareto fronts per task, rliable performance profiles, bound overlays.

* ``pareto_<task>.png``: one figure per task of the registry (:data:`cfr_gym.tasks.TASKS`) whose
  spec has ``pareto`` panels and whose episodes ran: per policy, the median of each panel's y
  metric against the median of its x metric; forward-class policies as circles, reversing as
  triangles, others as squares. Lower-left is better on both axes. A panel whose y metric is a
  ratio to a bound (``time_ratio``, ``length_ratio``) draws the bound, a dashed line at 1; a panel
  whose x metric is a traction usage draws the friction limit, a dotted red line at 1. Today
  ``pareto_parking.png`` (time ratio to the bound of its class against peak traction usage and slip
  distance) and ``pareto_path.png`` (RMS cross-track error against speed-tracking error).
* ``performance_profiles.png``: the fraction of scenarios (and seeds) with normalised score
  above tau, with bootstrap bands (rliable).
* ``bounds/<scenario>.png``: each scenario whose episodes carry a bound path (``bound_xy``, the
  parking bound): its trajectories with the shortest forward (Dubins) and reversing (Reeds-Shepp)
  paths of the bound drawn in.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.evaluation.benchmark_plots import _pyplot, plot_file_name
from cfr_gym.tasks import TASKS

MARKERS = {"forward": "o", "reversing": "^"}
#: y metrics that are a ratio to a bound: the bound is a dashed line at 1
BOUND_RATIOS = ("time_ratio", "length_ratio")
#: x metrics that are a traction usage [mu N]: the friction limit is a dotted red line at 1
TRACTION_USAGE = ("max_traction_usage",)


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
    """The Pareto plot of each task with ``pareto`` panels and episodes (see the module docstring)."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for name, spec in TASKS.items():
        runs = [e for e in episodes if e["task"] == name]
        if not runs or not spec.pareto:
            continue
        panels = len(spec.pareto)
        fig, axes = plt.subplots(1, panels, figsize=(10, 4.2) if panels > 1 else (5.5, 4.2), dpi=90, squeeze=False)
        bounded = False
        for ax, (x_key, y_key, x_label, y_label) in zip(axes[0], spec.pareto, strict=True):
            _scatter(ax, runs, x_key, y_key)
            ax.set_xlabel(x_label)
            ax.set_ylabel(y_label)
            if y_key in BOUND_RATIOS:
                ax.axhline(1.0, color="k", lw=0.8, ls="--")
                bounded = True
            if x_key in TRACTION_USAGE:
                ax.axvline(1.0, color="r", lw=0.8, ls=":")
        if bounded:
            fig.suptitle(f"{spec.title}: circles forward class, triangles reversing; the dashed line is the bound",
                         fontsize=9)  # fmt: skip
        elif panels == 1:
            axes[0][0].set_title(spec.title, fontsize=9)
        else:
            fig.suptitle(spec.title, fontsize=9)
        fig.tight_layout()
        written.append(folder / f"pareto_{name}.png")
        fig.savefig(written[-1])
        plt.close(fig)
    return written


def plot_performance_profiles(episodes: list[dict[str, Any]], folder: Path) -> Path | None:
    """rliable's performance profiles of the normalised score (None without scores)."""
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
    """One PNG per scenario whose episodes carry a bound path (``bound_xy``): trajectories and the bound
    paths of both classes."""
    plt = _pyplot()
    written = []
    bounded = [e for e in episodes if "bound_xy" in e]
    for scenario in dict.fromkeys(e["scenario"] for e in bounded):
        runs = [e for e in bounded if e["scenario"] == scenario]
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
