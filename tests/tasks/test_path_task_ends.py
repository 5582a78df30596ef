"""CFRPathFollow-v1 at the path's ends and crossings: far starts refused, escapes fail, bounds fixed per id."""

import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.evaluation import run_episode
from cfr_gym.paths import make_path
from cfr_gym.tasks.path.metrics import path_metrics


class Constant:
    """Always the same normalised action."""

    def __init__(self, action):
        self.action = np.asarray(action, dtype=np.float32)

    def predict(self, obs, state=None, episode_start=None, deterministic=True):
        return self.action, None


def test_a_start_beyond_the_end_of_the_path_is_refused_naming_the_option():
    env = gym.make("CFRPathFollow-v1", path="line")
    with pytest.raises(ValueError, match=r"start_pose must lie within lateral_limit = 0.5 m of the path.*995 m away"):
        env.reset(seed=0, options={"start_pose": [1000.0, 0.0, 0.0]})


def test_driving_off_the_start_of_the_path_in_reverse_fails_once_half_a_metre_away():
    env = gym.make("CFRPathFollow-v1", path="line", start_lateral=0.01, start_heading=0.01)
    record = run_episode(env, Constant([-1.0, 0.0]), seed=0)
    assert record.terminated and not record.success
    end = record.info["true_pose"][-1]
    assert 0.5 < math.hypot(end[0], end[1]) < 0.6  # failed on distance, not left to run 25 m behind the path
    assert record.rewards[-1] < 0  # the failure term


def test_reverse_on_random_paths_keeps_the_observation_inside_its_space():
    env = gym.make("CFRPathFollow-v1", path="random")
    space = env.observation_space
    for seed in range(1, 6):  # straight back off the start: the preview once passed its 2.5 m bound here
        obs, _ = env.reset(seed=seed)
        done = False
        while not done:
            obs, _, terminated, truncated, _ = env.step(np.array([-1.0, 0.0], dtype=np.float32))
            assert space.contains(obs), np.flatnonzero((obs < space.low) | (obs > space.high))
            done = terminated or truncated


def test_a_start_just_behind_a_circle_begins_its_lap_not_its_end():
    env = gym.make("CFRPathFollow-v1", path="circle")
    _, info = env.reset(seed=0, options={"start_pose": [-0.01, 0.0, 0.0]})
    assert info["s_start"] < 0.05
    _, _, terminated, _, _ = env.step(np.array([0.3, 0.3], dtype=np.float32))
    assert not terminated


def _crossing_path():
    """A loop that crosses itself at about (1, 0): out along y = 0, round, back across heading +y."""
    points = [[0.0, 0.0], [1.0, 0.0], [2.0, 0.0], [2.5, 0.7], [2.0, 1.3], [1.2, 1.0], [1.0, 0.0], [1.0, -1.0]]
    return make_path({"type": "waypoints", "points": points})


def test_a_start_at_a_crossing_takes_the_branch_it_faces():
    path = _crossing_path()
    along_x = gym.make("CFRPathFollow-v1", path=path, lateral_limit=0.3, start_lateral=0.1)
    # near the crossing, heading along +x: the first branch (s ~ 1), even if the second is nearer
    _, info = along_x.reset(seed=0, options={"start_pose": [1.0, 0.0, 0.0]})
    assert info["s_start"] < 1.5
    # heading back and down (115 deg from the first branch, about 20 deg from the second): the second
    _, info = along_x.reset(seed=0, options={"start_pose": [1.0, 0.0, -2.0]})
    assert info["s_start"] > 3.0


def test_completion_counts_only_the_path_driven():
    env = gym.make("CFRPathFollow-v1", path="line", s_des=0.3)
    record = run_episode(env, Constant([1.0, 0.0]), seed=0, options={"start_pose": [2.5, 0.0, 0.0]})
    assert record.success
    assert path_metrics(record)["completion"] == pytest.approx(0.5, abs=0.01)


@pytest.mark.parametrize("other", ["line", "sine", "circle", {"type": "circle", "radius": 2.0}])
def test_the_observation_space_is_the_same_for_every_path(other):
    reference = gym.make("CFRPathFollow-v1", path="random").observation_space
    assert gym.make("CFRPathFollow-v1", path=other).observation_space == reference


def test_a_path_longer_than_the_arc_length_bound_is_refused():
    with pytest.raises(ValueError, match=r"path must be at most 100 m long, got 120 m"):
        gym.make("CFRPathFollow-v1", path={"type": "line", "length": 120.0})
