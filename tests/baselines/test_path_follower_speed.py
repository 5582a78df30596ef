"""The thesis path follower drives at the desired speed, and refuses speeds its guard cannot serve."""

import gymnasium as gym
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.baselines.signed_polar import MAX_PATH_SPEED, SignedPolarPathFollower
from cfr_gym.evaluation import run_episode


def along_path_speed(record):
    """[m/s] the true speed along the path over the middle half of the episode."""
    s = record.info["s"]
    a, b = s.size // 4, 3 * s.size // 4
    return (s[b] - s[a]) / ((b - a) * record.step_seconds)


@pytest.mark.parametrize("path", ["line", "sine", "circle"])
def test_inside_the_guard_the_robot_drives_at_s_des_not_20_percent_faster(path):
    env = gym.make("CFRPathFollow-v1", path=path, s_des=0.1)
    record = run_episode(env, SignedPolarPathFollower(env), seed=0)
    assert record.success
    assert along_path_speed(record) == pytest.approx(0.1, abs=0.001)  # 0.1195 m/s with (70)'s -k4 e in the guard
    assert abs(record.info["along_error"][-1]) < 0.45  # the start's 0.3 m lead and catch-up; +1.05 m before


@pytest.mark.parametrize("path", ["line", "sine", "circle"])
def test_the_fastest_served_speed_completes_every_thesis_path(path):
    env = gym.make("CFRPathFollow-v1", path=path, s_des=MAX_PATH_SPEED)
    record = run_episode(env, SignedPolarPathFollower(env), seed=0)
    assert record.success
    assert along_path_speed(record) == pytest.approx(MAX_PATH_SPEED, abs=0.002)


def test_a_speed_the_guard_cannot_serve_is_refused_with_the_reason():
    env = gym.make("CFRPathFollow-v1", path="circle", s_des=0.25)
    policy = SignedPolarPathFollower(env)
    obs, info = env.reset(seed=0)
    with pytest.raises(ValueError, match=r"serves s_des up to max_s_des = 0.22 m/s, got 0.25 m/s: .*stop for good"):
        policy.reset(info)
        policy.predict(obs)


def test_on_the_loaded_robot_the_law_now_completes_past_the_served_speed():
    """v2's reason for the refusal does not reproduce on physics v3: past 0.22 m/s the law stalled
    for good on the circle (robot and reference point stopped 0.5 m short); on the loaded robot,
    steering Q with the (1 - hc) compensation, it completes the circle and the sine at 0.25 and
    0.28 m/s with about 1.0 mm RMS cross-track. The refusal is kept (the served range validated on
    every thesis path, random paths not yet re-checked above it); this test records the change."""
    env = gym.make("CFRPathFollow-v1", path="circle", s_des=0.25, max_episode_steps=1200)
    record = run_episode(env, SignedPolarPathFollower(env, max_s_des=0.3), seed=0)
    assert record.success
    assert record.info["s"][-1] > record.path.length - 0.05
