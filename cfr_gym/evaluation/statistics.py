"""Aggregates across scenarios and training seeds, as ``rliable`` computes them (Agarwal et al., NeurIPS 2021).

The normalised score of a parking episode is

    score = min(1, bound time / achieved time)   on success,   0 on failure,

where the bound time is the minimum time of the policy's motion class
(:func:`cfr_gym.paths.bounded_curvature.parking_bound`): 1 is the physical limit, 0.5 is twice as
slow, a failure counts as infinitely slow. The bound drives to the goal pose exactly while an
episode succeeds anywhere inside the success tolerances, so near the goal the ratio can exceed 1
without beating anything: it is capped at 1. A start inside the success region (a start exactly
at the goal among them, where the bound time is 0) has no score:
:func:`cfr_gym.evaluation.fair.bound_metrics` marks it (``start_in_success_region``) and leaves its
score null, and the aggregates leave out scenarios without a score.

Scores are arranged as rliable expects: per policy a ``(runs, tasks)`` matrix, a run being one
training seed of a learned agent (a deterministic classical law has one run) and a task one
scenario. Aggregates: the interquartile mean (IQM), stratified-bootstrap confidence intervals
(with one run per task the bootstrap also resamples the tasks, ``task_bootstrap=True``, else the
interval would be empty), the probability that policy A beats policy B on a scenario, and score
distributions (performance profiles).

The IQM and its intervals, which the benchmark's table prints, are computed here with NumPy alone,
draw for draw as rliable 1.2 does (its stratified bootstrap on NumPy's global generator, the
percentile interval): the same numbers, equal to the last bit (``tests/evaluation/test_statistics.py``),
without rliable's dependencies (arch, statsmodels, seaborn, pandas < 3). The probability of
improvement and the performance profiles call rliable itself (the ``plan`` extra).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def _rliable() -> tuple[Any, Any]:
    # rliable hands arch a RandomState, which arch deprecates with a FutureWarning on every call
    warnings.filterwarnings("ignore", message="random_state is deprecated", category=FutureWarning)
    try:
        from rliable import library, metrics
    except ImportError as exc:  # an optional extra
        raise ImportError("the aggregates need rliable: pip install 'cfr-gym[plan]'") from exc
    return library, metrics


def normalised_score(success: bool, achieved_time: float, bound_time: float) -> float:
    """``min(1, bound_time / achieved_time)`` [-] on success, 0 on failure (times in seconds).

    ``bound_time`` must be > 0: a start at the goal has no score (see the module docstring).
    """
    if not (math.isfinite(bound_time) and bound_time > 0.0):
        raise ValueError(
            f"bound_time must be a finite number > 0 [s], got {bound_time!r}: a start at the goal has no score"
        )
    if not success:
        return 0.0
    if not (math.isfinite(achieved_time) and achieved_time > 0.0):
        raise ValueError(f"achieved_time of a success must be a finite number > 0 [s], got {achieved_time!r}")
    return min(1.0, bound_time / achieved_time)


@contextmanager
def _seeded(seed: int) -> Iterator[None]:
    """NumPy's global generator seeded with ``seed`` inside, restored after.

    rliable's bootstraps draw from ``np.random`` directly (the ``random_state`` they accept is not
    used for the draws), so this is what makes their intervals the same from run to run.
    """
    state = np.random.get_state()  # noqa: NPY002 (the legacy generator is the one rliable draws from)
    np.random.seed(seed)  # noqa: NPY002
    try:
        yield
    finally:
        np.random.set_state(state)  # noqa: NPY002


def _matrix(name: str, scores: Any) -> FloatArray:
    m = np.asarray(scores, dtype=np.float64)
    if m.ndim == 1:
        m = m[None, :]
    if m.ndim != 2 or m.size == 0 or not np.all(np.isfinite(m)):
        raise ValueError(f"scores of {name!r} must be a finite (runs, tasks) matrix, got shape {m.shape}")
    return m


@dataclass(frozen=True)
class Interval:
    """A point estimate and its confidence interval."""

    value: float
    low: float
    high: float


def _trimmed_mean(values: FloatArray) -> float:
    """The 25 % trimmed mean of all entries (``scipy.stats.trim_mean(x, 0.25, axis=None)``, step for step)."""
    flat = values.ravel()
    low = int(0.25 * flat.size)
    high = flat.size - low
    return float(np.mean(np.partition(flat, (low, high - 1))[low:high]))


def iqm(scores: Any) -> float:
    """Interquartile mean of a ``(runs, tasks)`` score matrix (the mean of the middle 50 %)."""
    return _trimmed_mean(_matrix("scores", scores))


def _bootstrap_iqm(m: FloatArray, reps: int, level: float, resample_tasks: bool) -> tuple[float, float]:
    """rliable's stratified bootstrap of the IQM: each task's runs resampled with replacement (and,
    with ``resample_tasks``, the tasks too), drawn from NumPy's global generator; the percentile interval."""
    runs, tasks = m.shape
    every_task = np.arange(tasks)[None, :]
    draws = np.empty(reps)
    for k in range(reps):
        rows = np.random.choice(runs, (runs, tasks), replace=True)  # noqa: NPY002 (rliable's generator)
        columns = np.random.choice(tasks, (1, tasks), replace=True) if resample_tasks else every_task  # noqa: NPY002
        draws[k] = _trimmed_mean(m[rows, columns])
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(draws, [tail, 100.0 - tail])
    return float(low), float(high)


def iqm_intervals(
    score_dict: Mapping[str, Any], reps: int = 2000, level: float = 0.95, seed: int = 0
) -> dict[str, Interval]:
    """IQM with stratified-bootstrap confidence intervals, per policy (rliable's, without rliable)."""
    if isinstance(reps, bool) or not isinstance(reps, int) or reps < 1:
        raise ValueError(f"reps must be an integer >= 1, got {reps!r}")
    if not (isinstance(level, float | int) and 0.0 < level < 1.0):
        raise ValueError(f"level must lie in (0, 1), got {level!r}")
    out = {}
    for name, scores in score_dict.items():
        m = _matrix(name, scores)
        with _seeded(seed):
            low, high = _bootstrap_iqm(m, reps, float(level), resample_tasks=m.shape[0] == 1)
        out[name] = Interval(_trimmed_mean(m), low, high)
    return out


def probability_of_improvement(
    scores_a: Any, scores_b: Any, reps: int = 2000, level: float = 0.95, seed: int = 0
) -> Interval:
    """P(A > B): the probability that A scores above B on a scenario (ties count half), averaged over scenarios."""
    library, metrics = _rliable()
    a, b = _matrix("A", scores_a), _matrix("B", scores_b)
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"A and B must be scored on the same scenarios, got {a.shape[1]} and {b.shape[1]}")
    with _seeded(seed):
        point, ci = library.get_interval_estimates(
            {"A,B": (a, b)},
            lambda x, y: np.array([metrics.probability_of_improvement(x, y)]),
            reps=reps,
            confidence_interval_size=level,
            task_bootstrap=a.shape[0] == 1 or b.shape[0] == 1,
            random_state=np.random.RandomState(seed),
        )
    return Interval(float(point["A,B"][0]), float(ci["A,B"][0, 0]), float(ci["A,B"][1, 0]))


def performance_profiles(
    score_dict: Mapping[str, Any], taus: Any, reps: int = 500, seed: int = 0
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Score distributions ``P(score > tau)`` and their bootstrap intervals, per policy (rliable)."""
    library, _ = _rliable()
    matrices = {name: _matrix(name, s) for name, s in score_dict.items()}
    with _seeded(seed):
        return library.create_performance_profile(matrices, np.asarray(taus, dtype=np.float64), reps=reps)


def _has_score(episode: dict[str, Any]) -> bool:
    """Whether an episode has a score (a finite number: a start without a bound or in the goal has none)."""
    score = episode.get("metrics", {}).get("score")
    return isinstance(score, int | float) and math.isfinite(score)


def _score_cells(episodes: list[dict[str, Any]]) -> tuple[list[str], dict[str, dict[tuple[int, str], float]]]:
    """The scored scenarios (by name) and, per policy, score by (run, scenario); episodes without a score left out."""
    scenarios = sorted({e["scenario"] for e in episodes if _has_score(e)})
    by_policy: dict[str, dict[tuple[int, str], float]] = {}
    for e in episodes:
        if not _has_score(e):
            continue
        by_policy.setdefault(e["policy"], {})[(int(e.get("seed_run", 0)), e["scenario"])] = e["metrics"]["score"]
    return scenarios, by_policy


def score_matrices(episodes: list[dict[str, Any]]) -> dict[str, FloatArray]:
    """``(runs, scenarios)`` score matrices per policy from benchmark episodes that carry a ``score``.

    A run is the ``seed_run`` entry of an episode (0 when absent); scenarios are ordered by name.
    A policy missing a (run, scenario) cell has no matrix: :func:`incomplete_scores` names it and says
    how many cells it lacks, so that a report can say what it left out.
    """
    scenarios, by_policy = _score_cells(episodes)
    out = {}
    for policy, cells in by_policy.items():
        runs = sorted({run for run, _ in cells})
        if any((run, s) not in cells for run in runs for s in scenarios):
            continue
        out[policy] = np.array([[cells[(run, s)] for s in scenarios] for run in runs])
    return out


def incomplete_scores(episodes: list[dict[str, Any]]) -> dict[str, str]:
    """Policies :func:`score_matrices` leaves out, each with what it lacks (e.g. ``"12 of 50 cells missing"``)."""
    scenarios, by_policy = _score_cells(episodes)
    out = {}
    for policy, cells in by_policy.items():
        runs = sorted({run for run, _ in cells})
        missing = sum((run, s) not in cells for run in runs for s in scenarios)
        if missing:
            out[policy] = f"{missing} of {len(runs) * len(scenarios)} (run, scenario) cells missing"
    return out
