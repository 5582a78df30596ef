"""CFRTrajectoryTrack-v1: references the robot can drive, the episode's ends, and the reference policies.

The checkers, seeding, bad input and the vector env's equality with N single envs are checked for
every registered id in test_envs_common.py, test_vector_env.py and test_clients.py.
"""

import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.evaluation.runner import run_episode
from cfr_gym.tasks.trajectory.metrics import trajectory_metrics
from cfr_gym.tasks.trajectory.policies import FeedforwardTracker, LyapunovTracker
from cfr_gym.tasks.trajectory.references import (
    MAX_CURVATURE_RATE,
    SAMPLE_SECONDS,
    Reference,
    circle_reference,
    figure_eight_reference,
    make_reference,
    random_reference,
)

ENV_ID = "CFRTrajectoryTrack-v1"


# ------------------------------------------------------------------------- references
@pytest.mark.parametrize("shape", ["line", "circle", "figure_eight"])
def test_every_built_in_reference_starts_at_rest_straight_and_stays_within_the_rate_limits(shape):
    reference = make_reference(shape)
    assert reference.u[0] == 0.0 and reference.c[0] == 0.0
    assert np.max(np.abs(np.diff(reference.c))) / SAMPLE_SECONDS <= MAX_CURVATURE_RATE * (1 + 1e-6)
    reference.check_drivable(c_max=2.91, u_max=0.3)


def test_the_circle_closes_its_lap_and_the_figure_eight_turns_both_ways():
    circle = circle_reference(radius=1.0)
    assert circle.poses[-1, 2] == pytest.approx(2 * math.pi, abs=0.01)  # one lap of heading
    assert math.hypot(*circle.poses[-1, :2]) < 0.1  # back near the start (the run-in arc lies inside)
    eight = figure_eight_reference(radius=1.0)
    heading = eight.poses[:, 2]
    assert heading.max() > 2 * math.pi - 0.2 and heading[-1] == pytest.approx(0.0, abs=0.2)  # left lap, then right


def test_a_reference_is_the_integral_of_its_feedforward():
    # constant u and c from the start: an exact arc of radius 1 / c
    reference = Reference(np.full(501, 0.2), np.full(501, 0.5))
    x, y, phi = reference.poses[-1]
    travelled = 0.2 * reference.duration
    assert phi == pytest.approx(0.5 * travelled, rel=1e-12)
    assert (x, y) == pytest.approx((math.sin(phi) / 0.5, (1 - math.cos(phi)) / 0.5), rel=1e-9)


def test_random_references_are_seeded_and_drivable():
    first = random_reference(np.random.default_rng(3), c_max=2.91, u_max=0.3)
    again = random_reference(np.random.default_rng(3), c_max=2.91, u_max=0.3)
    np.testing.assert_array_equal(first.poses, again.poses)
    for seed in range(20):
        random_reference(np.random.default_rng(seed), c_max=2.91, u_max=0.3).check_drivable(2.91, 0.3)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ("spiral", r"unknown reference type 'spiral'"),
        ({"type": "circle", "radius": -1.0}, r"'radius' must be a number > 0"),
        ({"type": "circle", "radious": 1.0}, r"unknown 'circle' reference option\(s\) \['radious'\]"),
        (
            {"type": "profile", "u": [0.0, 0.0], "c": [0.0, 0.5]},
            r"curvature c_r changes at 50 1/\(m s\); it may change at most 0.5",
        ),
        (
            {"type": "profile", "u": [0.0, 0.1], "c": [0.0, 0.0]},
            r"speed u_r changes at 10 m/s\^2; it may change at most 0.1",
        ),
        ({"type": "profile", "u": [0.0, np.nan], "c": [0.0, 0.0]}, r"must be finite"),
        (42, r"reference must be one of"),
    ],
)
def test_a_bad_reference_is_refused_by_name(spec, message):
    with pytest.raises(ValueError, match=message):
        make_reference(spec)


def test_the_env_refuses_a_reference_the_robot_cannot_drive():
    tight = {"type": "circle", "radius": 0.2}  # c = 5 1/m > c_max = 2.91 1/m
    with pytest.raises(ValueError, match=r"\|c_r\| reaches 5 1/m; the robot bends to at most c_max"):
        gym.make(ENV_ID, reference=tight)
    with pytest.raises(ValueError, match=r"u_max is 0.1 m/s"):
        gym.make(ENV_ID, reference="line", u_max=0.1)


def test_a_profile_reference_round_trips_through_its_dict():
    reference = make_reference("figure_eight")
    again = make_reference(reference.to_dict())
    np.testing.assert_array_equal(again.poses, reference.poses)


# --------------------------------------------------------------------------- the env
def test_the_observation_holds_the_reference_in_the_robot_frame():
    env = gym.make(ENV_ID, reference="line")
    obs, info = env.reset(seed=0, options={"start_pose": [-0.1, 0.05, 0.0]})
    layout = env.unwrapped.observation_layout
    assert obs[layout.index("along_error")] == pytest.approx(0.1, abs=1e-6)  # the reference is 10 cm ahead
    assert obs[layout.index("cross_error")] == pytest.approx(-0.05, abs=1e-6)  # and 5 cm to the right
    assert info["position_error"] == pytest.approx(math.hypot(0.1, 0.05))
    assert obs[layout.index("reference_speed")] == 0.0  # the reference starts at rest


def test_the_reference_end_truncates_and_reports_whether_the_robot_was_on_it():
    env = gym.make(ENV_ID, reference={"type": "line", "duration": 3.0})
    policy = LyapunovTracker(env)
    record = run_episode(env, policy, options={"start_pose": [0.0, 0.0, 0.0]})
    assert record.truncated and not record.terminated and record.success
    assert record.duration == pytest.approx(3.0)
    assert env.unwrapped.episode_reference.duration == pytest.approx(3.0)


def test_driving_away_from_the_reference_terminates_in_failure():
    env = gym.make(ENV_ID, reference="line")
    env.reset(seed=0, options={"start_pose": [0.0, 0.0, math.pi]})  # facing backwards
    for _ in range(400):
        _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated or truncated:
            break
    assert terminated and not info["is_success"] and info["position_error"] > 0.5
    assert info["reward/failure"] == -10.0


def test_a_start_far_from_the_reference_is_refused():
    env = gym.make(ENV_ID)
    with pytest.raises(ValueError, match=r"start_pose must lie within lateral_limit = 0.5 m of the reference's start"):
        env.reset(seed=0, options={"start_pose": [1.0, 0.0, 0.0]})


def test_random_references_change_every_reset_and_follow_the_seed():
    env = gym.make(ENV_ID, reference="random")
    env.reset(seed=5)
    first = env.unwrapped.episode_reference.poses.copy()
    env.reset()
    assert not np.array_equal(first, env.unwrapped.episode_reference.poses)
    env.reset(seed=5)
    np.testing.assert_array_equal(first, env.unwrapped.episode_reference.poses)


# ------------------------------------------------------------------- reference policies
@pytest.mark.parametrize("shape", ["circle", "figure_eight"])
def test_the_lyapunov_tracker_holds_the_circle_and_figure_eight_within_5_mm_rms_after_converging(shape):
    env = gym.make(ENV_ID, reference=shape)
    record = run_episode(env, LyapunovTracker(env), options={"start_pose": [0.0, 0.05, 0.1]})
    metrics = trajectory_metrics(record)
    assert metrics["success"] == 1.0
    assert metrics["rms_position_error"] < 0.005
    assert metrics["time_to_converge"] < 10.0


def test_the_feedforward_tracker_is_open_loop_in_position():
    # (45) tracks the commands, not the pose: an offset start stays off the reference
    env = gym.make(ENV_ID, reference="line")
    record = run_episode(env, FeedforwardTracker(env), options={"start_pose": [0.0, 0.05, 0.0]})
    cross = record.info["cross_error"]
    assert cross[-1] == pytest.approx(cross[0], abs=0.01)  # 5 cm to the side at the start, about 5 cm at the end
    assert abs(cross[0]) == pytest.approx(0.05, abs=1e-9)


@pytest.mark.parametrize("shape", ["circle", "figure_eight"])
def test_the_feedforward_tracker_tracks_the_speed_and_curvature_it_is_built_for(shape):
    """The thesis's (45) tracks (u_t, c_t): within 5 % of the reference's 0.15 m/s and 1 1/m, start on it."""
    env = gym.make(ENV_ID, reference=shape)
    metrics = trajectory_metrics(run_episode(env, FeedforwardTracker(env), options={"start_pose": [0.0, 0.0, 0.0]}))
    assert metrics["speed_tracking_error"] < 0.05 * 0.15
    assert metrics["curvature_tracking_error"] < 0.05 * 1.0
    assert metrics["rms_position_error"] > 0.02  # and still drifts off in position: it has no position feedback


def test_the_reference_policies_run_on_the_vector_env():
    envs = gym.make_vec(ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", reference="random")
    policy = LyapunovTracker(envs)
    obs, _ = envs.reset(seed=0)
    for _ in range(100):
        action, _ = policy.predict(obs)
        obs, *_ = envs.step(action)
    assert np.all(np.isfinite(obs))


def test_converged_means_settled_inside_2_cm_to_the_end():
    from cfr_gym.tasks.trajectory.metrics import tracking_window

    settles = np.array([0.05, 0.03, 0.019, 0.025, 0.01, 0.005, 0.004])  # leaves the band once, then stays
    assert tracking_window(settles, 0.05) == (pytest.approx(4 * 0.05), 4)
    drifts = np.array([0.0, 0.001, 0.01, 0.03, 0.06])  # starts on the reference, drifts off
    converge, start = tracking_window(drifts, 0.05)
    assert math.isnan(converge) and start == 2  # never settled: the errors count over the second half
