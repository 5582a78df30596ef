"""Reproduce chapter VI with the reference policies and print the figures as markdown.

    python -m cfr_gym.evaluation.thesis_report > docs/baselines.md

Every number in docs/baselines.md comes from this module; the tests check the same behaviour
with stated bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines.indiveri import IndiveriParking
from cfr_gym.baselines.signed_polar import SignedPolarParking, SignedPolarPathFollower, frame_rotation_term
from cfr_gym.evaluation import EpisodeRecord, run_episode
from cfr_gym.evaluation.metrics import converged_rms
from cfr_gym.evaluation.scenarios import polar_start

#: the figure 17-18 starts: e0 = 3 m, phi0 in {0, pi/2, pi, 3 pi/2}, theta0 in {pi/4, 3pi/4, 5pi/4, 7pi/4}
THESIS_PHI0 = (0.0, math.pi / 2, math.pi, 3 * math.pi / 2)
THESIS_THETA0 = (math.pi / 4, 3 * math.pi / 4, 5 * math.pi / 4, 7 * math.pi / 4)


PARKING_HEADER = (
    "| "
    + " | ".join(
        [
            "phi0",
            "theta0",
            "parked",
            "time [s]",
            "final error [cm]",
            "final heading [deg]",
            "min u command",
            "steps at c_max",
        ]
    )
    + " |"
)
PATH_HEADER = (
    "| "
    + " | ".join(
        [
            "path",
            "policy",
            "completed",
            "time to 2 cm [s]",
            "RMS after [mm]",
            "max after [mm]",
            "mean abs frame-rotation term",
        ]
    )
    + " |"
)


def parking_env(**kwargs: object) -> gym.Env:
    """CFRParking-v0 that ends at 1.5 cm and 1 cm/s, heading reported but not required."""
    return gym.make("CFRParking-v0", success_position=0.015, success_heading=math.pi, **kwargs)


@dataclass(frozen=True)
class ParkingRun:
    start: tuple[float, float]
    record: EpisodeRecord
    saturated_steps: int

    @property
    def final_error(self) -> float:
        return float(self.record.info["position_error"][-1])

    @property
    def final_heading(self) -> float:
        return float(self.record.info["heading_error"][-1])

    @property
    def min_speed_command(self) -> float:
        return float(self.record.actions[:, 0].min())


def thesis_parking_runs(policy_cls: type = IndiveriParking, **policy_kwargs: object) -> list[ParkingRun]:
    """The 16 thesis starts on the full simulator (region on by default)."""
    runs = []
    for phi0 in THESIS_PHI0:
        for theta0 in THESIS_THETA0:
            env = parking_env()
            policy = policy_cls(env, **policy_kwargs)
            record = run_episode(env, policy, seed=0, options={"start_pose": list(polar_start(3.0, theta0, phi0))})
            runs.append(ParkingRun((phi0, theta0), record, policy.saturated_steps))
    return runs


def curvature_chatter(record: EpisodeRecord, c_max: float, within: float = 0.1) -> tuple[float, float]:
    """(sign changes of dc/dt per second, RMS of dc/dt [1/(m s)]) of the curvature command within ``within`` m."""
    near = record.info["position_error"][1:] < within
    c = record.actions[near, 1] * c_max
    dc = np.diff(c)
    moving = dc[np.abs(dc) > 1e-9]
    flips = int(np.count_nonzero(np.diff(np.sign(moving)) != 0))
    seconds = max(near.sum() * record.step_seconds, record.step_seconds)
    return flips / seconds, float(np.sqrt(np.mean(np.square(dc / record.step_seconds)))) if dc.size else 0.0


def path_run(path: str, policy_cls: type = SignedPolarPathFollower, s_des: float = 0.1, seed: int = 0, **kw: object):
    """One path-following episode from the env's offset start; returns (record, policy)."""
    env = gym.make("CFRPathFollow-v0", path=path, s_des=s_des)
    policy = policy_cls(env, **kw)
    return run_episode(env, policy, seed=seed), policy


def print_parking_table(runs: list[ParkingRun]) -> None:
    """Parking runs as a markdown table."""
    print(PARKING_HEADER)
    print("|---|---|---|---:|---:|---:|---:|---:|")
    for run in runs:
        phi0, theta0 = run.start
        print(
            f"| {phi0 / math.pi:.2g} pi | {theta0 / math.pi:.2g} pi | {run.record.success} "
            f"| {run.record.duration:.1f} | {100 * run.final_error:.2f} | {math.degrees(run.final_heading):.1f} "
            f"| {run.min_speed_command:.3f} | {run.saturated_steps} |"
        )


def main() -> None:
    c_max = gym.make("CFRParking-v0").unwrapped.action_scaling.c_max
    print("# The thesis controllers on the simulator\n")
    print("Produced by `python -m cfr_gym.evaluation.thesis_report`. Full simulator (wheel loops, 500-count encoders,")
    print("odometry) at 20 Hz unless stated. Thesis figures from chapter VI of Albiston (2003).\n")
    print("## Indiveri-style parking, figures 17-18 starts (e0 = 3 m)\n")
    print("Episodes end at 1.5 cm and 1 cm/s (heading reported, not required).\n")
    print_parking_table(thesis_parking_runs())
    print("\nThesis: smooth forward-only paths of bounded curvature, no cusps; final error usually 1 cm or less.\n")
    print("## Signed-polar parking (78)-(88), same starts\n")
    print_parking_table(thesis_parking_runs(SignedPolarParking))
    print("\n## Chatter near the goal, with and without the 5 cm region (full simulator, quantised encoders)\n")
    print("Curvature command within 10 cm of the goal; episodes end at 1 cm and 1 cm/s.\n")
    print("| start (theta0, phi0) | region | sign changes of dc/dt [1/s] | RMS dc/dt [1/(m s)] |")
    print("|---|---|---:|---:|")
    for theta0, phi0 in ((5 * math.pi / 4, 0.0), (math.pi / 4, -math.pi / 2), (math.pi / 4, 0.0)):
        for region in (False, True):
            env = gym.make("CFRParking-v0", success_position=0.01, success_heading=math.pi)
            record = run_episode(env, IndiveriParking(env, region=region), seed=0,
                                 options={"start_pose": list(polar_start(3.0, theta0, phi0))})  # fmt: skip
            flips, rms = curvature_chatter(record, c_max)
            where = f"({theta0 / math.pi:.2g} pi, {phi0 / math.pi:.2g} pi)"
            print(f"| {where} | {'on' if region else 'off'} | {flips:.2f} | {rms:.2f} |")
    print("\n## Path following at s_des = 0.1 m/s from the env's offset start\n")
    print(PATH_HEADER)
    print("|---|---|---|---:|---:|---:|---:|")
    from cfr_gym.baselines.classical import PurePursuit, Stanley

    for path in ("line", "sine", "circle"):
        for name, cls in (("signed polar (thesis)", SignedPolarPathFollower), ("pure pursuit", PurePursuit),
                          ("Stanley", Stanley)):  # fmt: skip
            record, _ = path_run(path, cls)
            t, rms, worst = converged_rms(record)
            term = ""
            if cls is SignedPolarPathFollower:
                term = f"{neglected_term_size(path):.2e}"
            print(f"| {path} | {name} | {record.success} | {t:.1f} | {1000 * rms:.2f} | {1000 * worst:.2f} "
                  f"| {term} |")  # fmt: skip


def neglected_term_size(path: str) -> float:
    """Mean |-(alpha + k3 theta) phi_s'| along a thesis-variant run (zero on the line)."""
    env = gym.make("CFRPathFollow-v0", path=path, s_des=0.1)
    policy = SignedPolarPathFollower(env)
    obs, info = env.reset(seed=0)
    policy.reset(info)
    values = []
    for _ in range(2400):
        action, _ = policy.predict(obs)
        _, theta, alpha = policy.last_polar
        values.append(float(np.abs(frame_rotation_term(theta, alpha, policy.last_rates[1], policy.k3))[0]))
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return float(np.mean(values))


if __name__ == "__main__":
    main()
