"""The benchmark: every policy on every scenario of a suite, in parallel, with tables and plots.

    cfr-gym benchmark --suite thesis --out benchmark_out

writes ``results.json`` (every episode's metrics, the suite, versions and seed), ``summary.md``
and PNG plots (trajectories per scenario, metric bars), and prints the summary table.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import platform
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.evaluation.fair import (
    UNLIMITED_STEPS,
    bound_metrics,
    fair_steps,
    friction_metrics,
    motion_class_of,
    parking_bound_of,
)
from cfr_gym.evaluation.metrics import aggregate, parking_metrics, path_metrics
from cfr_gym.evaluation.policies import PolicySpec
from cfr_gym.evaluation.runner import run_episode
from cfr_gym.evaluation.scenarios import SUITE_VERSION, Scenario

RESULTS_SCHEMA = "cfr-gym-benchmark/1"
TRAJECTORY_POINTS = 400

#: summary columns: metric, heading, scale, format
PARKING_COLUMNS = (
    ("success", "success rate", 1.0, "{:.2f}"),
    ("final_position_error", "final error [cm]", 100.0, "{:.2f}"),
    ("final_heading_error", "final heading [deg]", 180.0 / math.pi, "{:.1f}"),
    ("time_to_success", "time to goal [s]", 1.0, "{:.1f}"),
    ("path_length", "path [m]", 1.0, "{:.2f}"),
    ("reversals", "reversals", 1.0, "{:.1f}"),
    ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
    # against the bound of the policy's motion class (cfr_gym.evaluation.fair)
    ("time_ratio", "time / bound", 1.0, "{:.2f}"),
    ("length_ratio", "path / bound", 1.0, "{:.2f}"),
    ("score", "score", 1.0, "{:.2f}"),
    ("slip_distance", "slip [m]", 1.0, "{:.3f}"),
    ("time_above_friction", "above mu N [s]", 1.0, "{:.1f}"),
    ("longest_above_friction", "longest [s]", 1.0, "{:.1f}"),
    ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
)
PATH_COLUMNS = (
    ("success", "completed", 1.0, "{:.2f}"),
    ("rms_cross_track", "RMS cross-track [mm]", 1000.0, "{:.2f}"),
    ("max_cross_track", "max [mm]", 1000.0, "{:.2f}"),
    ("cvar90_cross_track", "CVaR90 [mm]", 1000.0, "{:.2f}"),
    ("time_to_converge", "converge [s]", 1.0, "{:.1f}"),
    ("speed_tracking_error", "speed error [m/s]", 1.0, "{:.3f}"),
    ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
    ("slip_distance", "slip [m]", 1.0, "{:.3f}"),
    ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
)


@dataclass(frozen=True)
class Job:
    scenario: Scenario
    policy: PolicySpec


def run_job(job: Job) -> dict[str, Any] | None:
    """One episode of one policy on one scenario; None if the policy does not fit the env."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    scenario = job.scenario
    if scenario.task == "parking":  # the fair time limit of the policy's class replaces the env's 60 s
        env = gym.make(scenario.env, max_episode_steps=UNLIMITED_STEPS, **scenario.env_kwargs)
    else:
        env = gym.make(scenario.env, **scenario.env_kwargs)
    steps = math.ceil(scenario.max_seconds / env.unwrapped.step_seconds)
    policy = job.policy.build(env)
    fair_extra, bound = {}, None
    if scenario.task == "parking":
        fair_extra["motion_class"] = motion_class_of(job.policy, policy, env)
        bound = parking_bound_of(scenario, env, fair_extra["motion_class"])
        steps = fair_steps(bound, scenario.max_seconds, env.unwrapped.step_seconds)
    space = getattr(policy, "observation_space", None)
    if space is not None and tuple(space.shape) != tuple(env.observation_space.shape):
        return None
    options = {"start_pose": list(scenario.start_pose)} if scenario.start_pose is not None else None
    started = time.perf_counter()
    record = run_episode(env, policy, seed=scenario.seed, options=options, max_steps=steps)
    if scenario.task == "parking":
        metrics = parking_metrics(record)
        metrics.update(friction_metrics(record))
        metrics.update(bound_metrics(metrics, bound))
        if bound is not None:
            fair_extra["bound_xy"] = bound_path_xy(scenario, bound)
    else:
        metrics = path_metrics(record, s_des=float(record.reset_info["s_des"]))
    metrics.update(solve_time_of(policy))
    pose = record.info["true_pose"]
    keep = np.linspace(0, pose.shape[0] - 1, min(TRAJECTORY_POINTS, pose.shape[0])).astype(int)
    extra: dict[str, Any] = {}
    if scenario.task == "path":
        path = record.reset_info["path"]
        extra["path_xy"] = np.column_stack([path.x, path.y])[:: max(1, path.x.size // 400)].tolist()
    else:
        extra["goal_pose"] = list(record.reset_info["goal_pose"])
    return {
        "scenario": scenario.name,
        "task": scenario.task,
        "policy": job.policy.label,
        "metrics": metrics,
        "steps": record.steps,
        "wall_seconds": time.perf_counter() - started,
        "trajectory": pose[keep, :2].tolist(),
        **extra,
        **fair_extra,
    }


def bound_path_xy(scenario: Scenario, bound: Any, points: int = 200) -> list[list[float]]:
    """The bound's shortest path (x, y) [m], for the trajectory plots."""
    from cfr_gym.evaluation.bounds import sample_path

    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    path = sample_path(scenario.start_pose, goal, bound.radius, bound.motion_class, max(bound.length / points, 1e-3))
    return path.poses[:, :2].tolist()


def solve_time_of(policy: Any) -> dict[str, float]:
    """A policy's mean solve time per step [ms] when it records one (``solve_seconds``, the MPC)."""
    seconds = getattr(policy, "solve_seconds", None)
    if not seconds:
        return {}
    return {"solve_ms": 1000.0 * float(np.mean(seconds)), "solve_ms_max": 1000.0 * float(np.max(seconds))}


class Progress:
    """A one-line progress bar on stderr (no dependency); silent when stderr is not a terminal."""

    def __init__(self, total: int, enabled: bool = True) -> None:
        self.total, self.done, self.start = total, 0, time.perf_counter()
        self.enabled = enabled and sys.stderr.isatty()

    def update(self, label: str) -> None:
        self.done += 1
        if not self.enabled:
            return
        width = 30
        filled = int(width * self.done / max(self.total, 1))
        elapsed = time.perf_counter() - self.start
        bar = "#" * filled + "-" * (width - filled)
        sys.stderr.write(f"\r[{bar}] {self.done}/{self.total} {elapsed:5.0f} s  {label[:40]:<40}")
        if self.done == self.total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def run_benchmark(
    scenarios: list[Scenario],
    policies: list[PolicySpec],
    workers: int = 1,
    progress: bool = True,
) -> list[dict[str, Any]]:
    """Every fitting (scenario, policy) pair; episodes in scenario-then-policy order."""
    jobs = [Job(s, p) for s in scenarios for p in policies if s.task in p.tasks]
    bar = Progress(len(jobs), progress)
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    if workers <= 1:
        for i, job in enumerate(jobs):
            results[i] = run_job(job)
            bar.update(f"{job.scenario.name} {job.policy.label}")
    else:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
            futures = {pool.submit(run_job, job): i for i, job in enumerate(jobs)}
            for future in as_completed(futures):
                i = futures[future]
                results[i] = future.result()
                bar.update(f"{jobs[i].scenario.name} {jobs[i].policy.label}")
    return [r for r in results if r is not None]


def versions() -> dict[str, str]:
    """Versions of what produced the numbers."""
    import gymnasium
    import numba
    import scipy

    import cfr_gym

    out = {
        "cfr_gym": cfr_gym.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
    }
    try:
        import stable_baselines3

        out["stable_baselines3"] = stable_baselines3.__version__
    except ImportError:
        pass
    return out


def summarise(episodes: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Aggregates per task and policy: ``{task: {policy: {metric: {mean, std, n, ci_low, ci_high}}}}``."""
    out: dict[str, dict[str, Any]] = {}
    for task in ("parking", "path"):
        rows = [e for e in episodes if e["task"] == task]
        labels = list(dict.fromkeys(e["policy"] for e in rows))
        if labels:
            out[task] = {label: aggregate([e["metrics"] for e in rows if e["policy"] == label]) for label in labels}
    return out


def summary_markdown(summary: dict[str, dict[str, Any]], title: str, classes: dict[str, str] | None = None) -> str:
    """The aggregates as markdown tables: mean (95 % CI) per metric; ``classes``: policy -> motion class."""
    classes = classes or {}
    lines = [f"# {title}", ""]
    for task, columns in (("parking", PARKING_COLUMNS), ("path", PATH_COLUMNS)):
        if task not in summary:
            continue
        lines += [f"## {'Parking' if task == 'parking' else 'Path following'}", ""]
        with_class = task == "parking" and bool(classes)
        lines.append(
            "| policy | "
            + ("class | " if with_class else "")
            + "episodes | "
            + " | ".join(c[1] for c in columns)
            + " |"
        )
        lines.append("|---|" + ("---|" if with_class else "") + "---:|" + "---:|" * len(columns))
        for label, metrics in summary[task].items():
            cells = []
            for key, _, scale, fmt in columns:
                m = metrics.get(key)
                if m is None or not math.isfinite(m["mean"]):
                    cells.append("-")
                    continue
                cell = fmt.format(m["mean"] * scale)
                if m["n"] > 1 and math.isfinite(m["ci_low"]):
                    cell += f" ({fmt.format(m['ci_low'] * scale)}-{fmt.format(m['ci_high'] * scale)})"
                cells.append(cell)
            n = max((m["n"] for m in metrics.values()), default=0)
            cls = f"{classes.get(label, '-')} | " if with_class else ""
            lines.append(f"| {label} | {cls}{n} | " + " | ".join(cells) + " |")
        lines.append("")
    lines.append(
        "Means over episodes, 95 % bootstrap confidence interval in brackets; errors measured on the true pose."
    )
    return "\n".join(lines)


def write_outputs(
    out_dir: Path,
    suite_name: str,
    seed: int,
    episodes: list[dict[str, Any]],
    scenarios: list[Scenario],
    plots: bool = True,
) -> str:
    """results.json, summary.md and plots in ``out_dir``; returns the summary markdown."""
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(episodes)
    results = {
        "schema": RESULTS_SCHEMA,
        "suite": suite_name,
        "suite_version": SUITE_VERSION,
        "seed": seed,
        "versions": versions(),
        "scenarios": [s.to_dict() for s in scenarios],
        "episodes": [
            {k: v for k, v in e.items() if k not in ("trajectory", "path_xy", "goal_pose", "bound_xy")}
            for e in episodes
        ],
        "aggregates": summary,
    }
    (out_dir / "results.json").write_text(json.dumps(results, indent=1, allow_nan=True))
    classes = {e["policy"]: e["motion_class"] for e in episodes if "motion_class" in e}
    markdown = summary_markdown(summary, f"cfr-gym benchmark: suite {suite_name!r}", classes)
    markdown += score_section(episodes)
    (out_dir / "summary.md").write_text(markdown + "\n")
    if plots:
        from cfr_gym.evaluation.plots import plot_metric_bars, plot_trajectories

        plot_trajectories(episodes, out_dir / "trajectories")
        plot_metric_bars(summary, out_dir)
        review_plots(episodes, out_dir)
    return markdown


def score_section(episodes: list[dict[str, Any]]) -> str:
    """Markdown: IQM of the normalised score with stratified-bootstrap 95 % CIs (rliable), per policy.

    Empty when rliable is not installed or no episode has a score.
    """
    try:
        from cfr_gym.evaluation.statistics import iqm_intervals, score_matrices
    except ImportError:
        return ""
    try:
        matrices = score_matrices(episodes)
        intervals = iqm_intervals(matrices, reps=2000) if matrices else {}
    except ImportError:
        return ""
    if not intervals:
        return ""
    classes = {e["policy"]: e.get("motion_class", "-") for e in episodes}
    lines = ["", "", "## Normalised parking score (bound time / time to goal, 0 on failure)", ""]
    lines += ["| policy | class | runs x scenarios | IQM (95 % CI) |", "|---|---|---:|---:|"]
    for name, est in intervals.items():
        shape = matrices[name].shape
        lines.append(
            f"| {name} | {classes[name]} | {shape[0]} x {shape[1]} | {est.value:.2f} ({est.low:.2f}-{est.high:.2f}) |"
        )
    return "\n".join(lines)


def review_plots(episodes: list[dict[str, Any]], out_dir: Path) -> None:
    """The Pareto plots, performance profiles and bound overlays (skipped without rliable)."""
    from cfr_gym.evaluation.review_plots import plot_bound_overlays, plot_pareto, plot_performance_profiles

    plot_pareto(episodes, out_dir)
    plot_bound_overlays(episodes, out_dir / "bounds")
    try:
        plot_performance_profiles(episodes, out_dir)
    except ImportError:
        pass
