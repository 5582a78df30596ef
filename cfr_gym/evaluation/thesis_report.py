"""Reproduce chapter VI with the reference policies and print the figures as markdown.

    python -m cfr_gym.evaluation.thesis_report > docs/baselines.md

Every number in docs/baselines.md comes from this module; the tests check the same behaviour
with stated bounds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines.indiveri import IndiveriParking
from cfr_gym.baselines.signed_polar import SignedPolarParking, SignedPolarPathFollower, frame_rotation_term
from cfr_gym.envs.env_base import CFRBaseEnv
from cfr_gym.evaluation import EpisodeRecord, run_episode
from cfr_gym.tasks.parking.scenarios import polar_start
from cfr_gym.tasks.path.metrics import converged_rms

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


def parking_env(**kwargs: Any) -> gym.Env:
    """CFRParking-v1 that ends at 1.5 cm and 1 cm/s, heading reported but not required."""
    return gym.make("CFRParking-v1", success_position=0.015, success_heading=math.pi, **kwargs)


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
    env = gym.make("CFRPathFollow-v1", path=path, s_des=s_des)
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
    facts = gym.make("CFRParking-v1").unwrapped
    assert isinstance(facts, CFRBaseEnv)
    c_max = facts.action_scaling.c_max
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
            env = gym.make("CFRParking-v1", success_position=0.01, success_heading=math.pi)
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
    print("\n## The path follower's guard epsilon against the control rate\n")
    print("Sine at 0.1 m/s, 25 s episodes. The loss of the path at 2 and 5 cm does not go away at 10x the")
    print("rate (1 kHz: `python -c 'from cfr_gym.evaluation.thesis_report import print_epsilon_sweep as p;")
    print("p((1000,))'`): it is the theta = atan(Y/X) singularity beside the reference point, not chatter.\n")
    print_epsilon_sweep()
    print("\n## Figure 21's region entry and the dynamic extension (77)\n")
    print("Indiveri parking from theta0 = 5 pi/4, phi0 = 0 (e0 = 3 m); thesis: about 18 s.\n")
    print_region_entry_table()


class MeasuredExtensionIndiveri(IndiveriParking):
    """Indiveri parking whose extension (42)-(43) restarts from the measured (u, c) at every step.

    The thesis calls u_a and c_a of (77) the actual, measured velocity and curvature; the shipped
    extension takes the measured values at t = 0 only and integrates its own (u_a, c_a) after.
    This reading feeds the measurement back: each step's command is
    ``u_d - (u_d - u_measured) exp(-k_u dt)`` (and the same for c with k_c).
    """

    def _act(self, obs: np.ndarray, fresh: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u_d, c_d = self._guarded(obs)
        everyone = np.ones(self.num_envs, dtype=bool)
        self.extension.start(everyone, u_d, c_d, self.read(obs, "speed"), self.read(obs, "curvature"))
        u_a, c_a = self.extension.step(u_d, c_d, self.dt, ~everyone)
        self.extension.hold(self.stopped, np.zeros_like(u_a), np.zeros_like(c_a))
        return self.extension.u, self.extension.c


def region_entry_time(policy_cls: type = IndiveriParking, ideal: bool = False, **policy_kwargs: object) -> float:
    """[s] when the robot enters the 5 cm region from figure 20-21's start (theta0 = 5 pi/4, phi0 = 0)."""
    from cfr_gym.envs.robot_batch import SimConfig  # the envs publish the settings they take

    config = SimConfig(wheel_dynamics=False, encoder_quantisation=False, contact="rolling") if ideal else None
    env = parking_env(sim_config=config)
    policy = policy_cls(env, **policy_kwargs)
    assert isinstance(env.unwrapped, CFRBaseEnv)
    step_seconds = env.unwrapped.step_seconds
    obs, info = env.reset(seed=0, options={"start_pose": list(polar_start(3.0, 5 * math.pi / 4, 0.0))})
    policy.reset(info)
    for step in range(int(60.0 / step_seconds)):
        action, _ = policy.predict(obs)
        if policy.in_region[0]:
            return step * step_seconds
        obs, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            break
    return math.nan


def print_region_entry_table() -> None:
    """Figure 21's region entry under the readings of the dynamic extension (77)."""
    print("| dynamic extension | robot model | enters the 5 cm region [s] |")
    print("|---|---|---:|")
    rows: tuple[tuple[str, type, dict[str, Any]], ...] = (
        ("measured (u, c) at t = 0 only, k_u = 0.75, k_c = 0.25 (shipped)", IndiveriParking, {}),
        ("measured (u, c) fed back every step, k_u = 0.75, k_c = 0.25", MeasuredExtensionIndiveri, {}),
        ("measured (u, c) at t = 0 only, k_u = k_c = 0.75", IndiveriParking, {"k_c": 0.75}),
        ("measured (u, c) at t = 0 only, k_u = k_c = 2", IndiveriParking, {"k_u": 2.0, "k_c": 2.0}),
        ("none: (u_d, c_d) sent directly", IndiveriParking, {"dynamic_extension": False}),
    )
    for label, cls, kwargs in rows:
        full = region_entry_time(cls, **kwargs)
        ideal = region_entry_time(cls, ideal=True, **kwargs)
        print(f"| {label} | full simulator | {_entry(full)} |")
        print(f"| {label} | ideal wheels and encoders | {_entry(ideal)} |")


def _entry(seconds: float) -> str:
    """An entry time [s], or "never" when the robot does not enter the region within the episode."""
    return "never" if math.isnan(seconds) else f"{seconds:.1f}"


def epsilon_sweep_row(
    epsilon: float, control_hz: int, path: str = "sine", seconds: float = 25.0
) -> tuple[float, float]:
    """(RMS lateral error from 10 s on [m], share of steps with |theta| > 1 rad) of the path follower."""
    env = gym.make("CFRPathFollow-v1", path=path, s_des=0.1, control_hz=control_hz,
                   max_episode_steps=int(seconds * control_hz))  # fmt: skip
    policy = SignedPolarPathFollower(env, epsilon=epsilon)
    obs, info = env.reset(seed=0)
    policy.reset(info)
    lateral, wide = [], []
    done = False
    while not done:
        action, _ = policy.predict(obs)
        wide.append(abs(float(policy.last_polar[1][0])) > 1.0)
        obs, _, terminated, truncated, info = env.step(action)
        lateral.append(float(info["lateral_error"]))
        done = terminated or truncated
    tail = np.array(lateral[10 * control_hz :])
    return float(np.sqrt(np.mean(tail**2))), float(np.mean(wide))


def print_epsilon_sweep(rates: tuple[int, ...] = (20, 200)) -> None:
    """The guard's epsilon against the control rate, on the sine at 0.1 m/s (25 s episodes)."""
    print("| control rate [Hz] | epsilon [m] | RMS lateral error from 10 s [mm] | steps with abs(theta) > 1 rad |")
    print("|---:|---:|---:|---:|")
    for hz in rates:
        for epsilon in (0.02, 0.05, 0.1):
            rms, wide = epsilon_sweep_row(epsilon, hz)
            print(f"| {hz} | {epsilon:g} | {1000 * rms:.1f} | {100 * wide:.0f} % |")


def neglected_term_size(path: str) -> float:
    """Mean |-(alpha + k3 theta) phi_s'| along a thesis-variant run (zero on the line)."""
    env = gym.make("CFRPathFollow-v1", path=path, s_des=0.1)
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
