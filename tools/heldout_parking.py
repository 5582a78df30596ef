"""Parking policies on starts no setting was chosen on: 24 random starts 1.5-4 m from the goal.

    python tools/heldout_parking.py minimum_time_track,minimum_time_track_reversing,dubins_track,reeds_shepp_track

The starts are drawn with a fixed seed (uniform distance 1.5-4 m, bearing and heading), each run
to the fair time limit of its class as in the benchmark; prints, per policy, how many parked,
the median time / bound, how many came within 1.3x the bound, the mean time above mu N per
episode [s] and the median time / achievable.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from cfr_gym.evaluation import scenario_from_dict
from cfr_gym.evaluation.benchmark import run_benchmark
from cfr_gym.evaluation.policies import parse_policies

SEED = 20261218
STARTS = 24


def heldout_scenarios() -> list:
    rng = np.random.default_rng(SEED)
    scenarios = []
    for k in range(STARTS):
        distance = rng.uniform(1.5, 4.0)
        bearing = rng.uniform(-math.pi, math.pi)
        heading = rng.uniform(-math.pi, math.pi)
        start = [distance * math.cos(bearing), distance * math.sin(bearing), heading]
        scenarios.append(scenario_from_dict({"name": f"heldout-{k:02d}", "env": "CFRParking-v1", "env_kwargs": {},
                                             "start_pose": start, "max_seconds": 60.0, "seed": k}))  # fmt: skip
    return scenarios


def main(policies: str) -> None:
    episodes = run_benchmark(heldout_scenarios(), parse_policies(policies, []), workers=2, progress=False)
    by_policy: dict[str, list[dict]] = {}
    for episode in episodes:
        by_policy.setdefault(episode["policy"], []).append(episode["metrics"])
    for policy, runs in by_policy.items():
        parked = [m for m in runs if m["success"]]
        ratios = [m["time_ratio"] for m in parked]
        print(
            f"{policy}: parked {len(parked)}/{len(runs)}",
            f"median time/bound {np.median(ratios):.2f}" if ratios else "",
            f"within 1.3x {sum(r <= 1.3 for r in ratios)}/{len(runs)}",
            f"above mu N {np.mean([m['time_above_friction'] for m in runs]):.2f} s an episode",
            f"median time/achievable {np.median([m['time_over_achievable'] for m in parked]):.2f}" if parked else "",
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "minimum_time_track,minimum_time_track_reversing")
