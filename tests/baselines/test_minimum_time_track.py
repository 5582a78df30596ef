"""Plan the minimum-time trajectory the frame can follow, then track it in time: parks in both motion classes."""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ompl")
pytest.importorskip("casadi")

import cfr_gym  # noqa: F401
from cfr_gym.baselines import MOTION_CLASS, MinimumTimeTrack, MinimumTimeTrackReversing, reference_policies
from cfr_gym.evaluation import run_episode
from cfr_gym.paths.bounded_curvature import env_parking_bound
from cfr_gym.tasks.parking.metrics import parking_metrics

# the starts tests/baselines/test_plan_track_mpc.py uses
STARTS = [(-3.0 / math.sqrt(2), -3.0 / math.sqrt(2), 0.0), (2.0, 1.0, 2.5), (0.5, -1.5, -1.0)]


@pytest.mark.parametrize("start", STARTS)
@pytest.mark.parametrize("policy_class", [MinimumTimeTrack, MinimumTimeTrackReversing])
def test_it_parks_within_1_5_times_the_bound_of_its_class_inside_grip(policy_class, start):
    env = gym.make("CFRParking-v1")
    policy = policy_class(env)
    record = run_episode(env, policy, options={"start_pose": list(start)})
    bound = env_parking_bound(env, start, (0.0, 0.0, 0.0), policy.motion_class)
    metrics = parking_metrics(record)
    assert metrics["success"] == 1.0
    assert metrics["time_to_success"] <= 1.5 * bound.time
    assert metrics["time_to_success"] >= bound.time  # no policy beats the bound (tests/evaluation/test_fair_bound.py)
    assert float(np.max(record.info["traction_usage"])) < 1.1
    if policy.motion_class == "forward":
        assert np.all(record.actions[:, 0] >= 0.0)  # the forward class never backs up


def test_the_reversing_class_backs_up_where_its_plan_has_a_cusp():
    env = gym.make("CFRParking-v1")
    policy = MinimumTimeTrackReversing(env)
    record = run_episode(env, policy, options={"start_pose": [0.0, 0.4, 0.0]})  # beside the goal, facing its way
    assert record.success and np.any(record.actions[:, 0] < 0.0)


def test_a_start_on_the_goal_has_no_plan_and_stands_still():
    env = gym.make("CFRParking-v1")
    policy = MinimumTimeTrack(env)
    obs, _ = env.reset(seed=0, options={"start_pose": [0.0, 0.0, 0.0]})
    action, _ = policy.predict(obs)
    np.testing.assert_array_equal(action, [0.0, 0.0])
    assert math.isnan(policy.planned_time[0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"motion_class": "sideways"}, "motion_class must be one of"),
        ({"envelope": 0.0}, "envelope"),
        ({"envelope": 1.5}, r"envelope must lie in \(0, 1\]"),
        ({"k_y": -1.0}, "k_y"),
    ],
)
def test_bad_settings_are_refused_by_name(kwargs, message):
    with pytest.raises(ValueError, match=message):
        MinimumTimeTrack(gym.make("CFRParking-v1"), **kwargs)


def test_both_are_reference_policies_of_their_class():
    policies = reference_policies()
    assert policies["minimum_time_track"] is MinimumTimeTrack
    assert policies["minimum_time_track_reversing"] is MinimumTimeTrackReversing
    assert MOTION_CLASS["minimum_time_track"] == "forward"
    assert MOTION_CLASS["minimum_time_track_reversing"] == "reversing"
