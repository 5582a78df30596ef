"""How the policies hold up across the robot's spread: friction, encoders, plant mismatch, odometry.

    cfr-gym robustness --policies ppo_parking,indiveri,dubins_track --task parking --starts 10

Each condition changes one thing from the nominal robot (mu 0.6, 500 counts per revolution, the
thesis's wheel plants) through the env's ``randomisation`` (:class:`cfr_gym.envs.config.RandomisationConfig`),
on an evenly spaced subset of the standard suite's scenarios of the task; one factor at a time, so
that a change in a cell has one cause. ``friction randomised`` draws mu from [0.3, 0.9] per
episode (a floor that slides at the tightest turns), the spread the shipped agents were trained on.
``odometry`` conditions misstate each wheel's radius to odometry by up to 0.2 % or 1 %: a sensing
error no controller sees, so it bounds what any policy can do on the true pose.

The table holds, per policy and condition, the task's headline figures
(:attr:`cfr_gym.tasks.TaskSpec.headline_columns`: its ``robustness_columns``, else its first two
columns), e.g. parking success rate and mean time to goal [s] (successful episodes), path
completion rate and RMS cross-track error [mm]. Any registered task with a part in the standard
suite can be run.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any

from cfr_gym.evaluation.scenarios import Scenario, suite
from cfr_gym.tasks import TASKS, Column, task_named

#: condition -> the ``randomisation`` it sets (one factor away from the nominal robot)
CONDITIONS: dict[str, dict[str, Any]] = {
    "nominal": {},
    "mu 0.3": {"friction": 0.3},
    "mu 0.9": {"friction": 0.9},
    "friction randomised": {"friction": (0.3, 0.9)},
    "200 counts": {"encoder_counts": 200},
    "1000 counts": {"encoder_counts": 1000},
    "10 % mismatch": {"plant_mismatch": 0.1},
    "odometry 0.2 %": {"odometry_noise": 0.002},
    "odometry 1 %": {"odometry_noise": 0.01},
}


def cell_metrics(task: str) -> tuple[Column, ...]:
    """(metric, heading, scale, format) of the figures a cell of ``task`` shows (its headline columns)."""
    return task_named(task).headline_columns


def check_conditions(names: list[str]) -> list[str]:
    """``names`` if each is a known condition, else ``ValueError`` listing them."""
    unknown = [n for n in names if n not in CONDITIONS]
    if unknown or not names:
        raise ValueError(f"conditions must be among {list(CONDITIONS)}, got {names}")
    return names


def robustness_scenarios(task: str, starts: int, conditions: list[str]) -> list[Scenario]:
    """``starts`` evenly spaced standard-suite scenarios of ``task``, once per condition.

    The condition's randomisation replaces the scenario's (standard scenarios set none); its name
    gets `` [condition]``.
    """
    check_conditions(conditions)
    if task not in TASKS:
        raise ValueError(f"task must be one of {sorted(TASKS)}, got {task!r}")
    base = [s for s in suite("standard") if s.task == task]
    if not base:
        raise ValueError(f"task {task!r} has no scenarios in the standard suite: it has no robustness run")
    if not (isinstance(starts, int) and 1 <= starts <= len(base)):
        raise ValueError(f"starts must be an integer in [1, {len(base)}] for task {task!r}, got {starts!r}")
    picked = [base[round(i * (len(base) - 1) / max(starts - 1, 1))] for i in range(starts)] if starts > 1 else base[:1]
    out = []
    for condition in conditions:
        for scenario in picked:
            kwargs = dict(scenario.env_kwargs)
            if CONDITIONS[condition]:
                kwargs["randomisation"] = dict(CONDITIONS[condition])
            out.append(replace(scenario, name=f"{scenario.name} [{condition}]", env_kwargs=kwargs))
    return out


def condition_of(scenario_name: str) -> str:
    """The condition in a robustness scenario's name."""
    return scenario_name.rsplit(" [", 1)[1].rstrip("]")


def robustness_table(episodes: list[dict[str, Any]], task: str, conditions: list[str]) -> str:
    """Markdown: one row per policy, one column group per condition (see :func:`cell_metrics`)."""
    metrics = cell_metrics(task)
    rows = [e for e in episodes if e["task"] == task]
    policies = list(dict.fromkeys(e["policy"] for e in rows))
    header = "| policy | " + " | ".join(f"{c}: {m[1]}" for c in conditions for m in metrics) + " |"
    lines = [header, "|---|" + "---:|" * (len(conditions) * len(metrics))]
    for policy in policies:
        cells = []
        for condition in conditions:
            these = [e for e in rows if e["policy"] == policy and condition_of(e["scenario"]) == condition]
            for key, _, scale, fmt in metrics:
                values = [e["metrics"].get(key) for e in these]
                values = [float(v) for v in values if v is not None and math.isfinite(float(v))]
                cells.append(fmt.format(scale * sum(values) / len(values)) if values else "-")
        lines.append(f"| {policy} | " + " | ".join(cells) + " |")
    n = len({e["scenario"] for e in rows}) // max(len(conditions), 1)
    lines += [
        "",
        f"Means over {n} standard-suite {task} scenarios per condition (every training seed of an agent pooled); "
        "times and errors over the episodes that have them (success, completion), `-` where none has.",
    ]
    return "\n".join(lines)
