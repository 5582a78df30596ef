"""The sim-to-sim gap: the same benchmark on two engines, compared episode by episode.

``cfr-gym engine-gap --fast A --mujoco B`` reads two results folders of ``cfr-gym benchmark`` (the
same scenarios and policies, one run with ``--engine mujoco``) and prints, per policy, how many
episodes succeed on each engine, how many flip (succeed on one only), and how the time to success
of the episodes that succeed on both moves (mean and largest change, in seconds and per cent). A
learned result counts only if it survives the second physics; this is the table that says so.

Episodes are matched by (policy, scenario, training seed); an episode present on one side only is
counted and named in the report, never silently paired. Both folders must hold finished runs
(``results.json``) of the same physics version.
"""

from __future__ import annotations

import json
import math
import statistics
from dataclasses import dataclass
from pathlib import Path
from typing import Any

RESULTS_FILE = "results.json"


@dataclass(frozen=True)
class PolicyGap:
    """One policy's outcomes on both engines.

    Attributes:
        policy: the policy's label in the benchmark.
        episodes: episodes present on both engines.
        success_a, success_b: successes on engine A and engine B (of ``episodes``).
        flips: episodes that succeed on one engine only.
        time_change_mean: [s] mean of B's time to success minus A's, over episodes that succeed on
            both (None if none does).
        time_change_max_percent: [%] the largest ``|B - A| / A`` over those episodes (None if none).
        unmatched: episodes present on one engine only.
    """

    policy: str
    episodes: int
    success_a: int
    success_b: int
    flips: int
    time_change_mean: float | None
    time_change_max_percent: float | None
    unmatched: int


def read_results(folder: str | Path) -> dict[str, Any]:
    """A finished benchmark folder's ``results.json``.

    Raises ``ValueError`` naming the folder when it has none (an unfinished run: ``--resume`` it).
    """
    results = Path(folder) / RESULTS_FILE
    if not results.is_file():
        raise ValueError(f"{str(folder)!r} holds no {RESULTS_FILE}: not a finished benchmark (finish it with --resume)")
    return json.loads(results.read_text())


def _key(episode: dict[str, Any]) -> tuple[str, str, int]:
    return str(episode["policy"]), str(episode["scenario"]), int(episode.get("seed_run") or 0)


def _time(episode: dict[str, Any]) -> float | None:
    """Time to success [s] of a parking episode, else the duration of a completed path [s]."""
    metrics = episode["metrics"]
    value = metrics.get("time_to_success", metrics.get("duration"))
    return float(value) if isinstance(value, int | float) and math.isfinite(value) else None


def engine_gap(a: dict[str, Any], b: dict[str, Any]) -> list[PolicyGap]:
    """Per policy, the outcomes of results ``a`` against results ``b`` (see :class:`PolicyGap`)."""
    if a.get("physics_version") != b.get("physics_version"):
        raise ValueError(
            f"the two runs have different physics versions ({a.get('physics_version')} and "
            f"{b.get('physics_version')}): their episodes are not comparable"
        )
    left = {_key(e): e for e in a["episodes"]}
    right = {_key(e): e for e in b["episodes"]}
    policies = sorted({k[0] for k in left} | {k[0] for k in right}, key=lambda p: _first_index(p, a, b))
    out = []
    for policy in policies:
        keys = sorted(k for k in left.keys() & right.keys() if k[0] == policy)
        unmatched = sum(1 for k in left.keys() ^ right.keys() if k[0] == policy)
        won_a = [bool(left[k]["metrics"]["success"]) for k in keys]
        won_b = [bool(right[k]["metrics"]["success"]) for k in keys]
        changes, percents = [], []
        for k, sa, sb in zip(keys, won_a, won_b, strict=True):
            ta, tb = _time(left[k]), _time(right[k])
            if sa and sb and ta is not None and tb is not None and ta > 0.0:
                changes.append(tb - ta)
                percents.append(100.0 * abs(tb - ta) / ta)
        out.append(
            PolicyGap(
                policy,
                len(keys),
                sum(won_a),
                sum(won_b),
                sum(x != y for x, y in zip(won_a, won_b, strict=True)),
                statistics.fmean(changes) if changes else None,
                max(percents) if percents else None,
                unmatched,
            )
        )
    return out


def _first_index(policy: str, *runs: dict[str, Any]) -> int:
    """The policy's first position in the runs' episode lists (so the report keeps the run's order)."""
    for run in runs:
        for i, episode in enumerate(run["episodes"]):
            if episode["policy"] == policy:
                return i
    return 0


def format_gap(gaps: list[PolicyGap], name_a: str, name_b: str) -> str:
    """The gap as a markdown table (engine names in the headers)."""
    rows = [
        f"| policy | episodes | success, {name_a} | success, {name_b} | success difference per 16 | "
        f"outcomes that flip | time to success, {name_b} - {name_a} (both succeed) | unmatched |",
        "|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for g in gaps:
        per16 = 16.0 * abs(g.success_a - g.success_b) / g.episodes if g.episodes else float("nan")
        if g.time_change_mean is None:
            time = "-"
        else:
            time = f"{g.time_change_mean:+.2f} s mean, at most {g.time_change_max_percent:.1f} %"
        rows.append(
            f"| {g.policy} | {g.episodes} | {g.success_a} | {g.success_b} | {per16:.2f} | {g.flips} | {time} | "
            f"{g.unmatched} |"
        )
    return "\n".join(rows)
