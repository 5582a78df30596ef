"""CFRPathFollow-v1: paths, the nearest-point search, episode ends, and what the agent sees."""

import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.paths import circle

FIGURE_EIGHT = {
    "type": "waypoints",
    "points": [[2.0 * math.sin(t), 1.2 * math.sin(t) * math.cos(t)] for t in np.linspace(0, 2 * math.pi, 17)[:-1]],
    "closed": True,
}


def _pure_pursuit(obs: np.ndarray, s_des: float = 0.1, lookahead: int = 2) -> np.ndarray:
    """A test driver: aim at a preview point (index 0..4 = 0.2..1.0 m ahead) at the desired speed."""
    x, y = obs[6 + 2 * lookahead], obs[7 + 2 * lookahead]
    c = 2.0 * y / (x * x + y * y)
    return np.array([s_des / 0.3, np.clip(c / 2.908, -1, 1)], dtype=np.float32)


@pytest.mark.parametrize(("path", "length"), [("line", 5.0), ("circle", 2 * math.pi), ("sine", None)])
def test_thesis_shapes_are_followed_to_their_end(path, length):
    env = gym.make("CFRPathFollow-v1", path=path)
    obs, info = env.reset(seed=0)
    if length is not None:
        assert env.unwrapped.episode_path.length == pytest.approx(length, rel=1e-6)
        assert info["path_length"] == pytest.approx(length, rel=1e-6)
    for _ in range(2400):
        obs, _, terminated, truncated, info = env.step(_pure_pursuit(obs))
        if terminated or truncated:
            break
    assert terminated and info["is_success"], info
    assert abs(info["lateral_error"]) < 0.05


def test_random_paths_are_new_at_every_reset_and_reproducible_by_seed():
    env = gym.make("CFRPathFollow-v1", path="random")
    env.reset(seed=1)
    first = env.unwrapped.episode_path
    env.reset()
    second = env.unwrapped.episode_path
    other = gym.make("CFRPathFollow-v1", path="random")
    other.reset(seed=1)
    again = other.unwrapped.episode_path
    assert again == first and second != first  # value equality
    assert not np.allclose(first.y[-1], second.y[-1])
    np.testing.assert_array_equal(first.table(), again.table())
    assert first.max_abs_curvature <= env.unwrapped.robot_params.frame.c_max


def test_a_waypoint_dict_and_a_path_object_are_accepted():
    env = gym.make("CFRPathFollow-v1", path={"type": "waypoints", "points": [[0, 0], [1, 0.3], [2, 0], [3, -0.3]]})
    env.reset(seed=0)
    assert env.unwrapped.episode_path.name == "waypoints"
    env = gym.make("CFRPathFollow-v1", path=circle(radius=1.5))
    assert env.reset(seed=0)[1]["path_length"] == pytest.approx(3 * math.pi, rel=1e-6)
    assert env.unwrapped.episode_path == circle(radius=1.5)


def test_a_path_tighter_than_the_robot_can_turn_is_refused():
    with pytest.raises(ValueError, match=r"too tight|exceeds c_max"):
        gym.make("CFRPathFollow-v1", path={"type": "circle", "radius": 0.2})


def test_progress_never_jumps_across_the_crossing_of_a_figure_eight():
    env = gym.make("CFRPathFollow-v1", path=FIGURE_EIGHT, s_des=0.2)
    obs, info = env.reset(seed=0)
    path = env.unwrapped.episode_path
    s_values = [0.0]
    for _ in range(2400):
        obs, _, terminated, truncated, info = env.step(_pure_pursuit(obs, s_des=0.2))
        s_values.append(info["s"])
        if terminated or truncated:
            break
    steps = np.diff(s_values)
    assert info["is_success"]
    assert s_values[-1] == pytest.approx(path.length, abs=0.05)
    assert steps.max() < 0.05 and steps.min() > -0.01  # 0.2 m/s is 1 cm a step: no jump to the other branch


def test_the_episode_path_recovers_the_odometry_pose_from_the_observation():
    """From the observation and the published episode path, ``Path.pose_from_errors`` gives back
    the odometry pose, to the interpolation of the env's nearest-point table: over 200 steps the
    position is within 0.5 mm (measured: median 0.09 mm, 90th percentile 0.22 mm, at most 0.30 mm;
    physics v2 the same within 10 %) and the heading within 1e-6 rad."""
    env = gym.make("CFRPathFollow-v1", path="sine", randomisation={"odometry_noise": 0.02})
    obs, info = env.reset(seed=3)
    path = env.unwrapped.episode_path
    errors = []
    for _ in range(200):
        obs, *_, info = env.step(_pure_pursuit(obs))
        x, y, phi = path.pose_from_errors(float(obs[4]), float(obs[0]), math.atan2(obs[1], obs[2]))
        errors.append(math.hypot(x - info["odometry_pose"][0], y - info["odometry_pose"][1]))
        assert math.remainder(phi - info["odometry_pose"][2], 2 * math.pi) == pytest.approx(0.0, abs=1e-6)
    assert max(errors) < 5e-4
    assert np.median(errors) < 2e-4


def test_leaving_the_path_terminates_in_failure():
    env = gym.make("CFRPathFollow-v1", lateral_limit=0.3)
    env.reset(seed=0, options={"start_pose": [0.0, 0.2, 1.2]})
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and not info["is_success"] and abs(info["lateral_error"]) > 0.3
    assert info["reward/failure"] == pytest.approx(-10.0)


def test_a_start_far_from_the_path_is_refused():
    env = gym.make("CFRPathFollow-v1")
    with pytest.raises(ValueError, match=r"start_pose must lie within lateral_limit = 0.5 m of the path"):
        env.reset(options={"start_pose": [1.0, 2.0, 0.0]})


def test_standing_still_is_truncated_by_the_time_budget():
    env = gym.make("CFRPathFollow-v1", path={"type": "line", "length": 1.0}, s_des=0.2)
    env.reset(seed=0)
    steps, terminated, truncated = 0, False, False
    while not (terminated or truncated):
        _, _, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    budget = 1.5 * 1.0 / 0.2 + 10.0
    assert truncated and not terminated
    assert steps * env.unwrapped.step_seconds == pytest.approx(budget, abs=0.06)
    assert info["along_error"] == pytest.approx(-1.0, abs=0.01)  # the schedule went on to the end


def test_s_des_is_observed_and_bounded_by_u_max():
    env = gym.make("CFRPathFollow-v1", s_des=0.25)
    obs, _ = env.reset(seed=0)
    assert obs[18] == pytest.approx(0.25)
    with pytest.raises(ValueError, match=r"s_des must lie in \(0, 0.3\]"):
        gym.make("CFRPathFollow-v1", s_des=0.5)
    with pytest.raises(ValueError, match=r"s_des must not exceed u_max = 0.2 m/s"):
        gym.make("CFRPathFollow-v1", s_des=0.25, u_max=0.2)


def test_on_schedule_progress_earns_one_per_step():
    env = gym.make("CFRPathFollow-v1", start_lateral=1e-9, start_heading=1e-9)
    env.reset(seed=0)
    for _ in range(100):
        *_, info = env.step(np.array([0.1 / 0.3, 0.0], dtype=np.float32))
    assert info["reward/progress"] == pytest.approx(0.1, rel=0.02)  # weight 0.1 x 1.0
