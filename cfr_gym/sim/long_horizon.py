"""Long-horizon circling: ``python -m cfr_gym.sim.long_horizon [env_steps]`` prints the figures.

The robot circles at u = 0.3 m/s and c = 1, 2 and c_max 1/m for ``env_steps`` env-steps of
50 ticks each (the envs' 20 Hz control), all three robots in one batch. Odometry cannot see the
true S-bend ``delta_f + delta_r``: quantisation leaves a small bend error that makes it drift (a
constant psi error turns the true chord at a different rate from odometry's). The figures say
whether it stays bounded, and how far odometry is from the truth against the slip that explains it.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim.sim_config import SimConfig
from cfr_gym.sim.simulator import CFRSimulator

TICKS_PER_ENV_STEP = 50


def circle(env_steps: int, contact: str = "friction", report_every: int = 100_000) -> list[dict[str, float]]:
    """Circle for ``env_steps`` env-steps; one row of figures per robot (c = 1, 2, c_max)."""
    robot = pctr_robot()
    curvatures = np.array([1.0, 2.0, robot.frame.c_max])
    sim = CFRSimulator(3, robot, SimConfig(contact=contact))
    sim.reset()
    sim.command_motion(np.full(3, 0.3), curvatures)
    max_s = np.zeros(3)
    done = 0
    while done < env_steps:
        block = min(report_every, env_steps - done)
        for _ in range(block):
            sim.advance(TICKS_PER_ENV_STEP)
            s_bend = np.abs(sim.deflection.sum(axis=1))
            np.maximum(max_s, s_bend, out=max_s)
        done += block
    rows = []
    for i, c in enumerate(curvatures):
        rows.append(
            {
                "c": float(c),
                "env_steps": float(env_steps),
                "final_s_bend": float(sim.deflection[i].sum()),
                "max_abs_s_bend": float(max_s[i]),
                "odometry_error": float(sim.odometry_error[i]),
                "mean_wheel_slip_distance": float(sim.wheel_slip_distance[i].mean()),
                "slip_distance": float(sim.slip_distance[i]),
                "distance": float(sim.distance_travelled[i]),
                "heading_error": float(sim.odometry_pose[i, 2] - sim.true_pose[i, 2]),
            }
        )
    return rows


def main(argv: list[str]) -> int:
    env_steps = int(argv[0]) if argv else 1_000_000
    for contact in ("rolling", "friction"):
        start = time.perf_counter()
        rows = circle(env_steps, contact)
        print(f"contact={contact}, {env_steps:,} env-steps ({time.perf_counter() - start:.0f} s wall)")
        print(
            "| c [1/m] | final S [rad] | max abs S [rad] | odometry error [m] | mean wheel slip [m] "
            "| slip [m] | distance [m] | heading error [rad] |"
        )
        print("|---:|---:|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(
                f"| {r['c']:.3f} | {r['final_s_bend']:+.4f} | {r['max_abs_s_bend']:.4f} | {r['odometry_error']:.4f} "
                f"| {r['mean_wheel_slip_distance']:.4f} | {r['slip_distance']:.4f} | {r['distance']:.0f} "
                f"| {r['heading_error']:+.4f} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
