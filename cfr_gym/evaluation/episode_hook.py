"""What a task adds to each benchmark episode: :class:`EpisodeHook`.

A task's spec names a factory (:attr:`cfr_gym.tasks.TaskSpec.episode_hook`, ``module:function``)
``(scenario, env, policy_spec, policy) -> EpisodeHook | None``; the benchmark
(:func:`cfr_gym.evaluation.benchmark_jobs.run_job`) calls it once per episode, after building the
env and the policy and before the episode runs, and then

* runs the episode to :func:`~cfr_gym.evaluation.benchmark_jobs.time_limit_steps` with the hook's
  :attr:`~EpisodeHook.time_limit_seconds` (the scenario's own ``max_seconds`` still wins);
* adds :meth:`EpisodeHook.metrics` to the episode's metrics, after the task's own metrics;
* adds :attr:`~EpisodeHook.extra` to the episode's line (``results.json`` and ``episodes.jsonl``),
  after everything else.

The parking task's hook (the motion class, the bound of that class, the fair time limit and the
friction and ratio-to-bound metrics) is :func:`cfr_gym.evaluation.fair.parking_episode_hook`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from cfr_gym.evaluation.runner import EpisodeRecord


@dataclass
class EpisodeHook:
    """What a task adds to one benchmark episode (nothing, as it stands: subclass it or fill its fields).

    Attributes:
        extra: entries added to the episode's line, e.g. ``{"motion_class": "forward"}`` (JSON values).
        time_limit_seconds: the episode's time limit [s], or None for the task's registered limit.
    """

    extra: dict[str, Any] = field(default_factory=dict)
    time_limit_seconds: float | None = None

    def metrics(self, record: EpisodeRecord, metrics: dict[str, float]) -> dict[str, float]:
        """Metrics added to the episode's ``metrics`` (the task's own, given, are not to be changed)."""
        return {}
