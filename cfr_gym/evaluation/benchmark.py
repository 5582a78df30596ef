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

from cfr_gym.evaluation.metrics import aggregate
from cfr_gym.evaluation.policies import PolicySpec
from cfr_gym.evaluation.runner import run_episode
from cfr_gym.evaluation.scenarios import SUITE_VERSION, Scenario
from cfr_gym.tasks import TASKS, task_named

RESULTS_SCHEMA = "cfr-gym-benchmark/1"
TRAJECTORY_POINTS = 400


@dataclass(frozen=True)
class Job:
    scenario: Scenario
    policy: PolicySpec


def run_job(job: Job) -> dict[str, Any] | None:
    """One episode of one policy on one scenario; None if the policy does not fit the env."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    scenario = job.scenario
    env_id = task_named(scenario.task).goal_env_id if job.policy.goal_conditioned else scenario.env
    if env_id is None:
        return None
    env = gym.make(env_id, **scenario.env_kwargs)
    steps = math.ceil(scenario.max_seconds / env.unwrapped.step_seconds)
    policy = job.policy.build(env)
    space = getattr(policy, "observation_space", None)
    if space is not None and not _fits(space, env.observation_space):
        return None
    options = {"start_pose": list(scenario.start_pose)} if scenario.start_pose is not None else None
    started = time.perf_counter()
    record = run_episode(env, policy, seed=scenario.seed, options=options, max_steps=steps)
    metrics = task_named(scenario.task).metrics_function()(record)
    pose = record.info["true_pose"]
    keep = np.linspace(0, pose.shape[0] - 1, min(TRAJECTORY_POINTS, pose.shape[0])).astype(int)
    extra: dict[str, Any] = {}
    if "path" in record.reset_info:
        path = record.reset_info["path"]
        extra["path_xy"] = np.column_stack([path.x, path.y])[:: max(1, path.x.size // 400)].tolist()
    if "goal_pose" in record.reset_info:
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
    }


def _fits(space: Any, env_space: Any) -> bool:
    """Whether a policy's observation space has the env's layout (Box: shape; Dict: keys and shapes)."""
    spaces, env_spaces = getattr(space, "spaces", None), getattr(env_space, "spaces", None)
    if spaces is None or env_spaces is None:
        return spaces is None and env_spaces is None and tuple(space.shape) == tuple(env_space.shape)
    return set(spaces) == set(env_spaces) and all(spaces[k].shape == env_spaces[k].shape for k in spaces)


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
    for task in TASKS:
        rows = [e for e in episodes if e["task"] == task]
        labels = list(dict.fromkeys(e["policy"] for e in rows))
        if labels:
            out[task] = {label: aggregate([e["metrics"] for e in rows if e["policy"] == label]) for label in labels}
    return out


def summary_markdown(summary: dict[str, dict[str, Any]], title: str) -> str:
    """The aggregates as markdown tables: mean (95 % CI) per metric."""
    lines = [f"# {title}", ""]
    for task, spec in TASKS.items():
        if task not in summary:
            continue
        columns = spec.columns
        lines += [f"## {spec.title}", ""]
        lines.append("| policy | episodes | " + " | ".join(c[1] for c in columns) + " |")
        lines.append("|---|---:|" + "---:|" * len(columns))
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
            lines.append(f"| {label} | {n} | " + " | ".join(cells) + " |")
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
        "episodes": [{k: v for k, v in e.items() if k not in ("trajectory", "path_xy", "goal_pose")} for e in episodes],
        "aggregates": summary,
    }
    (out_dir / "results.json").write_text(json.dumps(results, indent=1, allow_nan=True))
    markdown = summary_markdown(summary, f"cfr-gym benchmark: suite {suite_name!r}")
    (out_dir / "summary.md").write_text(markdown + "\n")
    if plots:
        from cfr_gym.evaluation.benchmark_plots import plot_metric_bars, plot_trajectories

        plot_trajectories(episodes, out_dir / "trajectories")
        plot_metric_bars(summary, out_dir)
    return markdown
