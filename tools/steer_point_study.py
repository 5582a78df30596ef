"""The thesis laws steering O (as written) or the unicycle point Q, on both robot firmwares.

    python tools/steer_point_study.py

For each firmware (``SimConfig(chord_feedforward=True)``, the default robot, and ``False``, the
thesis's own (19)) and each steered point, prints Indiveri parking on the 16 thesis starts
(figures 17-18, e0 = 3 m; parked within the env's 2 cm / 10 deg / 1 cm/s, and the mean time of
those parked) and the signed-polar path follower on the thesis's sine and circle at 0.1 m/s
(completed, RMS cross-track after convergence). docs/baselines.md quotes the table.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines.indiveri import IndiveriParking
from cfr_gym.baselines.signed_polar import SignedPolarPathFollower
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.thesis_report import THESIS_PHI0, THESIS_THETA0
from cfr_gym.sim import SimConfig
from cfr_gym.tasks.parking.scenarios import polar_start
from cfr_gym.tasks.path.metrics import converged_rms


def parking_row(config: SimConfig, steer_point: str) -> tuple[int, float]:
    """(starts parked of 16, mean time to goal of those [s])."""
    times = []
    for phi0 in THESIS_PHI0:
        for theta0 in THESIS_THETA0:
            env = gym.make("CFRParking-v1", sim_config=config)
            policy = IndiveriParking(env, steer_point=steer_point)
            record = run_episode(env, policy, seed=0, options={"start_pose": list(polar_start(3.0, theta0, phi0))})
            if record.success:
                times.append(record.duration)
    return len(times), float(np.mean(times)) if times else math.nan


def path_row(config: SimConfig, steer_point: str, path: str) -> tuple[bool, float, float]:
    """(completed, RMS cross-track after convergence [m], peak voltage [V]) on ``path`` at 0.1 m/s."""
    env = gym.make("CFRPathFollow-v1", path=path, s_des=0.1, sim_config=config)
    record = run_episode(env, SignedPolarPathFollower(env, steer_point=steer_point), seed=0)
    _, rms, _ = converged_rms(record)
    return bool(record.success), rms, float(np.max(np.abs(record.info["wheel_voltages"])))


def main() -> None:
    print("| firmware | steered point | Indiveri parked / 16 | mean time [s] | sine completed | sine RMS [mm] "
          "| sine peak [V] | circle completed | circle RMS [mm] | circle peak [V] |")  # fmt: skip
    print("|---|---|---:|---:|---|---:|---:|---|---:|---:|")
    for feedforward in (True, False):
        config = SimConfig(chord_feedforward=feedforward)
        label = "chord feedforward (default)" if feedforward else "thesis (19), no feedforward"
        for point in ("O", "Q"):
            parked, mean_time = parking_row(config, point)
            cells = [label, point, str(parked), f"{mean_time:.1f}"]
            for path in ("sine", "circle"):
                done, rms, volts = path_row(config, point, path)
                cells += [str(done), f"{1000 * rms:.1f}", f"{volts:.1f}"]
            print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
