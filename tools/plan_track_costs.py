"""Where plan-then-track loses time against the bound, on the standard suite's parking starts.

    python tools/plan_track_costs.py dubins_track
    python tools/plan_track_costs.py reeds_shepp_track

The time lost, T - T_bound, splits into: the plan being longer than the bound (its arcs use
curvature_margin * c_max), and the time the robot runs below u_max: at start-up (until it first
reaches 95 % of u_max), around cusps (from the last time at 95 % before a change of direction to
the first time after it), in the final settling (after the last time at 95 %), and elsewhere.
Each is the integral of (1 - |u| / u_max) dt over its window, u the true speed.
"""

from __future__ import annotations

import math
import sys

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines import MOTION_CLASS, POLICIES
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.scenarios import standard_suite
from cfr_gym.paths.bounded_curvature import env_parking_bound


def costs(name: str) -> None:
    rows = []
    for scenario in standard_suite():
        if scenario.task != "parking":
            continue
        env = gym.make("CFRParking-v1", max_episode_steps=100000)
        bound = env_parking_bound(env, scenario.start_pose, (0.0, 0.0, 0.0), MOTION_CLASS[name])
        policy = POLICIES[name](env)
        record = run_episode(env, policy, seed=scenario.seed, options={"start_pose": list(scenario.start_pose)},
                             max_steps=math.ceil(bound.time_limit / env.unwrapped.step_seconds))  # fmt: skip
        u_max, dt = bound.u_max, record.step_seconds
        speed = record.info["speed"][1:]
        slack = (1.0 - np.abs(speed) / u_max) * dt
        fast = np.flatnonzero(np.abs(speed) >= 0.95 * u_max)
        first, last = (int(fast[0]), int(fast[-1])) if fast.size else (speed.size, speed.size)
        moving = np.flatnonzero(np.abs(speed) > 0.005)
        signs = np.sign(speed[moving])
        changes = moving[1:][np.diff(signs) != 0]
        cusp = np.zeros(speed.size, dtype=bool)
        for k in changes:
            before = fast[fast < k]
            after = fast[fast > k]
            a = int(before[-1]) if before.size else 0
            b = int(after[0]) if after.size else speed.size
            cusp[a:b] = True
        window = np.zeros(speed.size, dtype=bool)
        startup = window.copy()
        startup[:first] = True
        settle = window.copy()
        settle[last + 1 :] = True
        cusp &= ~startup & ~settle
        rest = ~(startup | settle | cusp)
        rows.append([
            record.success, record.duration, bound.time, (policy.planned_length[0] - bound.length) / u_max,
            slack[startup].sum(), slack[cusp].sum(), slack[settle].sum(), slack[rest].sum(), len(changes),
        ])  # fmt: skip
    data = np.array(rows, dtype=float)
    ok = data[:, 0] > 0
    ratio = np.where(ok, data[:, 1] / data[:, 2], np.inf)
    print(f"{name}: {int(ok.sum())} of {len(rows)} park; {int(np.sum(ratio <= 1.3))} within 30 % of the bound "
          f"(median ratio of the parked {np.median(ratio[ok]):.3f})")  # fmt: skip
    d = data[ok]
    lost = d[:, 1] - d[:, 2]
    print(
        f"  mean over the parked: T = {d[:, 1].mean():.2f} s, bound {d[:, 2].mean():.2f} s, lost {lost.mean():.2f} s:"
    )
    for label, col in (("plan longer than the bound", 3), ("wheel-loop start-up", 4), ("cusps", 5),
                       ("final settling", 6), ("elsewhere (tracking)", 7)):  # fmt: skip
        print(f"    {label:28s} {d[:, col].mean():5.2f} s")
    print(f"  reversals per parked episode: {d[:, 8].mean():.2f}")


if __name__ == "__main__":
    for policy_name in sys.argv[1:] or ["dubins_track", "reeds_shepp_track"]:
        costs(policy_name)
