"""The bound is a true lower bound, and plan-then-track comes close to it.

The shortest path of a motion class from the start to where the robot actually ended (its true
final pose) bounds the path it drove: no policy may drive less, nor arrive sooner than that
length over u_max. The slack allowed is TOLERANCE: the wheel loops overshoot the commanded
speed and curvature by a few per cent (measured u up to 1.05 u_max, c up to 1.02 c_max), and
the path length is summed over 20 Hz chords of the true pose.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ompl")

import cfr_gym  # noqa: F401
from cfr_gym.baselines import MOTION_CLASS, POLICIES
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.scenarios import standard_suite
from cfr_gym.paths.bounded_curvature import env_parking_bound, shortest_length
from cfr_gym.tasks.parking.metrics import parking_metrics

TOLERANCE = 0.03


def random_starts(n: int, seed: int) -> list[tuple[float, float, float]]:
    rng = np.random.default_rng(seed)
    starts = []
    for _ in range(n):
        d, b, h = rng.uniform(1.0, 3.0), rng.uniform(-math.pi, math.pi), rng.uniform(-math.pi, math.pi)
        starts.append((d * math.cos(b), d * math.sin(b), h))
    return starts


def build(name: str, env):
    if name in POLICIES:
        return POLICIES[name](env), MOTION_CLASS[name]
    from cfr_gym.evaluation.array_policy import shipped_loader

    return shipped_loader(name)(env), "reversing"  # a symmetric action space: it may reverse


def check_never_beats_its_bound(names: list[str], starts: list[tuple[float, float, float]]) -> float:
    """Runs every policy from every start; returns the smallest achieved/bound ratio seen."""
    smallest = math.inf
    for name in names:
        for start in starts:
            env = gym.make("CFRParking-v1", max_episode_steps=2400)
            policy, motion_class = build(name, env)
            record = run_episode(env, policy, seed=0, options={"start_pose": list(start)})
            final = record.info["true_pose"][-1]
            lower = shortest_length(start, final, 1.0 / env.unwrapped.action_scaling.c_max, motion_class)
            metrics = parking_metrics(record)
            u_max = env.unwrapped.action_scaling.u_max
            if lower < 0.05:  # barely moved: nothing to compare
                continue
            assert metrics["path_length"] >= (1 - TOLERANCE) * lower, (name, start, metrics["path_length"], lower)
            assert record.duration >= (1 - TOLERANCE) * lower / u_max, (name, start, record.duration, lower)
            smallest = min(smallest, metrics["path_length"] / lower, record.duration * u_max / lower)
    return smallest


CHEAP = ["indiveri", "signed_polar_parking", "dubins_track", "reeds_shepp_track", "ppo_parking"]


def test_no_policy_beats_the_bound_of_its_class_on_random_starts():
    assert check_never_beats_its_bound(CHEAP, random_starts(8, 7)) >= 1 - TOLERANCE


def test_the_nmpc_never_beats_the_bound_of_its_class_on_random_starts():
    """The minimum-time NMPC drives at the robot's limits: the policy that could come closest to the bound."""
    pytest.importorskip("casadi")
    assert check_never_beats_its_bound(["mpc_parking", "mpc_parking_reversing"], random_starts(3, 7)) >= 1 - TOLERANCE


@pytest.mark.slow
def test_no_policy_beats_the_bound_of_its_class_on_100_random_starts():
    names = [*CHEAP, "aicardi", "mpc_parking", "mpc_parking_reversing"]
    assert check_never_beats_its_bound(names, random_starts(100, 11)) >= 1 - TOLERANCE


def plan_track_ratios(name: str) -> np.ndarray:
    """Time to goal over the bound time of its class on the standard suite's 50 parking starts (inf: failed)."""
    ratios = []
    for scenario in standard_suite():
        if scenario.task != "parking":
            continue
        env = gym.make("CFRParking-v1", max_episode_steps=100000)
        bound = env_parking_bound(env, scenario.start_pose, (0.0, 0.0, 0.0), MOTION_CLASS[name])
        record = run_episode(
            env,
            POLICIES[name](env),
            seed=scenario.seed,
            options={"start_pose": list(scenario.start_pose)},
            max_steps=math.ceil(bound.time_limit / env.unwrapped.step_seconds),
        )
        ratios.append(record.duration / bound.time if record.success else math.inf)
    return np.array(ratios)


def test_dubins_track_comes_within_30_percent_of_the_bound_on_90_percent_of_standard_starts():
    """Measured: 49 of 50 (median 1.16x). Before its arcs kept grip and its curvature command stopped
    chattering, 25 of 50 parked on physics v3, sliding in its c_max arcs (docs/benchmark.md)."""
    ratios = plan_track_ratios("dubins_track")
    assert ratios.size == 50
    assert np.all(ratios >= 1.0)
    assert np.mean(ratios <= 1.3) >= 0.9, np.sort(ratios)


def test_reeds_shepp_track_comes_within_30_percent_of_the_bound_on_90_percent_of_standard_starts():
    """Measured: 47 of 50 (median 1.18x). Before it bent its frame at rest after each cusp, 18 of 50
    (the short pieces after a cusp ended before the moving frame had bent to them)."""
    ratios = plan_track_ratios("reeds_shepp_track")
    assert ratios.size == 50
    assert np.all(ratios >= 1.0)
    assert np.mean(ratios <= 1.3) >= 0.9, np.sort(ratios)
