"""How long the NMPC's solves take, per step, on the standard suite's parking starts (one process).

    python tools/nmpc_timing.py [STARTS]

Runs ``mpc_parking`` and ``mpc_parking_reversing`` from the first STARTS (default 50) standard
parking starts and ``mpc_path`` on the first STARTS standard paths, one episode after another in
this process, and prints per policy the median, 95th and 99th percentile and longest wall time of
a solve [ms], the same for the episodes' first (cold) solves, the median IPOPT iterations and how
many solves did not converge. Wall times depend on the machine and its load: run it on an idle one.
"""

from __future__ import annotations

import sys

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines import MPCParking, MPCParkingReversing, MPCPath
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.scenarios import standard_suite


def main(starts: int) -> None:
    suite = standard_suite()
    for name, policy_class, task in (("mpc_parking", MPCParking, "parking"),
                                     ("mpc_parking_reversing", MPCParkingReversing, "parking"),
                                     ("mpc_path", MPCPath, "path")):  # fmt: skip
        solves: list[float] = []
        first: list[float] = []
        iterations: list[int] = []
        unconverged = episodes = 0
        for scenario in [s for s in suite if s.task == task][:starts]:
            env = gym.make(scenario.env, **scenario.env_kwargs)
            policy = policy_class(env)
            options = {"start_pose": list(scenario.start_pose)} if scenario.start_pose is not None else None
            run_episode(env, policy, seed=scenario.seed, options=options)
            episodes += 1
            solves += policy.solve_seconds
            first += getattr(policy, "first_solve_seconds", policy.solve_seconds[:1])
            nlps = [s.nlp for s in policy.solvers] if hasattr(policy, "solvers") else policy.nlps
            iterations += [i for nlp in nlps for i in nlp.iterations]
            unconverged += policy.unconverged_solves
        ms, cold = 1e3 * np.array(solves), 1e3 * np.array(first)
        print(
            f"{name}: {episodes} episodes, {ms.size} solves: median {np.median(ms):.2f} ms,"
            f" p95 {np.percentile(ms, 95):.1f}, p99 {np.percentile(ms, 99):.1f}, max {ms.max():.1f};"
            f" over 50 ms: {np.count_nonzero(ms > 50)};"
            f" first solves median {np.median(cold):.1f} ms, max {cold.max():.1f};"
            f" iterations median {np.median(iterations):.0f}, max {max(iterations)}; not converged {unconverged}"
        )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50)
