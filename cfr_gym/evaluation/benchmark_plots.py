"""Benchmark plots: every policy's trajectory per scenario, and metric bars. matplotlib, imported lazily."""

from __future__ import annotations

import hashlib
import math
import re
from pathlib import Path
from typing import Any


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def plot_file_name(scenario: str) -> str:
    """``<slug>-<hash>.png``: readable, and distinct for distinct names ("park 1", "park_1", "park/1")."""
    slug = re.sub(r"[^A-Za-z0-9_.+-]", "_", scenario)[:60]
    return f"{slug}-{hashlib.sha256(scenario.encode()).hexdigest()[:8]}.png"


def plot_trajectories(episodes: list[dict[str, Any]], folder: Path) -> list[Path]:
    """One PNG per scenario with every policy's true trajectory overlaid."""
    plt = _pyplot()
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for scenario in dict.fromkeys(e["scenario"] for e in episodes):
        runs = [e for e in episodes if e["scenario"] == scenario]
        fig, ax = plt.subplots(figsize=(5, 5), dpi=90)
        first = runs[0]
        if "path_xy" in first:
            xy = list(zip(*first["path_xy"], strict=True))
            ax.plot(xy[0], xy[1], color="0.6", lw=4, alpha=0.5, label="path")
        if "goal_pose" in first:
            gx, gy, gphi = first["goal_pose"]
            ax.plot([gx], [gy], "g*", ms=14, label="goal")
            ax.arrow(gx, gy, 0.25 * math.cos(gphi), 0.25 * math.sin(gphi), color="g", width=0.01)
        for run in runs:
            xs, ys = zip(*run["trajectory"], strict=True)
            ok = "ok" if run["metrics"]["success"] else "failed"
            ax.plot(xs, ys, lw=1.5, label=f"{run['policy']} ({ok})")
            ax.plot(xs[0], ys[0], "ko", ms=3)
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(scenario, fontsize=9)
        ax.legend(fontsize=7, loc="best")
        ax.grid(alpha=0.3)
        path = folder / plot_file_name(scenario)
        fig.tight_layout()
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written


def plot_metric_bars(summary: dict[str, dict[str, Any]], folder: Path) -> list[Path]:
    """Bar charts of every column of each task of the registry that ran (mean with 95 % CI): ``metrics_<task>.png``."""
    plt = _pyplot()
    from cfr_gym.tasks import TASKS

    written = []
    for task, spec in TASKS.items():
        if task not in summary:
            continue
        columns = spec.columns
        labels = list(summary[task])
        fig, axes = plt.subplots(1, len(columns), figsize=(2.6 * len(columns), 3.2), dpi=90, squeeze=False)
        for ax, (key, title, scale, _) in zip(axes[0], columns, strict=True):  # a task of one column too
            means, low, high = [], [], []
            for label in labels:
                m = summary[task][label].get(key, {"mean": math.nan, "ci_low": math.nan, "ci_high": math.nan})
                mean = m["mean"] * scale if math.isfinite(m["mean"]) else 0.0
                means.append(mean)
                low.append(mean - m["ci_low"] * scale if math.isfinite(m["ci_low"]) else 0.0)
                high.append(m["ci_high"] * scale - mean if math.isfinite(m["ci_high"]) else 0.0)
            ax.bar(range(len(labels)), means, yerr=[low, high], color="tab:blue", capsize=3)
            ax.set_xticks(range(len(labels)), labels, rotation=60, ha="right", fontsize=7)
            ax.set_title(title, fontsize=8)
        fig.tight_layout()
        path = folder / f"metrics_{task}.png"
        fig.savefig(path)
        plt.close(fig)
        written.append(path)
    return written
