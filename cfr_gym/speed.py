"""Throughput benchmarks: ``cfr-gym speed`` prints them, ``cfr-gym speed --json`` as one JSON object.

Every figure is the median over several timed repeats after a warm-up (these machines are shared
and noisy), in robot-substeps per second: robots x 1 kHz ticks simulated per wall-clock second.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass

import numpy as np

from cfr_gym.sim import CFRSimulator


@dataclass(frozen=True)
class SpeedResult:
    """One throughput figure.

    Attributes:
        name: what was measured.
        rate: median rate [units per second].
        unit: what ``rate`` counts.
        repeats: timed repeats behind the median.
        spread: (max - min) / median over the repeats.
    """

    name: str
    rate: float
    unit: str
    repeats: int
    spread: float


def _median_rate(work: Callable[[], int], repeats: int, name: str, unit: str) -> SpeedResult:
    work()  # warm-up: compilation, caches
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        amount = work()
        rates.append(amount / (time.perf_counter() - start))
    median = statistics.median(rates)
    return SpeedResult(name, median, unit, repeats, (max(rates) - min(rates)) / median)


def simulator_rate(num_robots: int, substeps: int = 50, calls: int = 200, repeats: int = 5) -> SpeedResult:
    """Robot-substeps/s of :class:`CFRSimulator` advancing ``num_robots`` robots ``substeps`` ticks a call."""
    sim = CFRSimulator(num_robots)
    sim.reset()
    rng = np.random.default_rng(0)
    u = rng.uniform(0.05, 0.3, num_robots)
    c = rng.uniform(-2.0, 2.0, num_robots)
    sim.command_motion(u, c)

    def work() -> int:
        for _ in range(calls):
            sim.advance(substeps)
        return num_robots * substeps * calls

    return _median_rate(work, repeats, f"simulator, N={num_robots}, {substeps} substeps/call", "robot-substeps/s")


def run_speed_suite(quick: bool = False) -> dict[str, object]:
    """All throughput figures, with the machine they were measured on."""
    results = [
        simulator_rate(1, calls=200 if quick else 2000),
        simulator_rate(1024, calls=2 if quick else 20),
    ]
    return {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "results": [asdict(r) for r in results],
    }


def format_speed_table(report: dict[str, object]) -> str:
    """The speed report as a markdown table."""
    rows = ["| measurement | median rate | unit | repeats | spread |", "|---|---:|---|---:|---:|"]
    for r in report["results"]:  # type: ignore[attr-defined]
        rows.append(f"| {r['name']} | {r['rate']:,.0f} | {r['unit']} | {r['repeats']} | {r['spread']:.0%} |")
    return "\n".join(rows)
