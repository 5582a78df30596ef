"""CFRParking-v1: starts, success, termination, rewards, and the goal-conditioned form."""

import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.tasks.parking.env import ParkingRewardWeights


def test_starts_lie_1_to_3_m_from_the_goal_at_any_bearing_and_heading():
    env = gym.make("CFRParking-v1")
    starts = np.array([env.reset(seed=s)[1]["start_pose"] for s in range(300)])
    distance = np.hypot(starts[:, 0], starts[:, 1])
    assert distance.min() >= 1.0 and distance.max() <= 3.0
    bearing = np.arctan2(starts[:, 1], starts[:, 0])
    for angles in (bearing, starts[:, 2]):
        counts, _ = np.histogram(angles, bins=4, range=(-math.pi, math.pi))
        assert counts.min() > 40  # spread over every quadrant


def test_a_robot_at_rest_on_the_goal_has_succeeded():
    env = gym.make("CFRParking-v1")
    env.reset(seed=0, options={"start_pose": [0.005, -0.005, 0.05]})
    _, reward, terminated, truncated, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and not truncated and info["is_success"]
    assert info["reward/success"] == pytest.approx(100.0)
    assert reward == pytest.approx(sum(v for k, v in info.items() if k.startswith("reward/")))


@pytest.mark.parametrize(
    ("start", "why"),
    [([0.03, 0.0, 0.0], "too far"), ([0.0, 0.0, 0.3], "heading off by 17 degrees"), ([0.0, 0.0, math.pi], "backwards")],
)
def test_success_needs_position_speed_and_heading(start, why):
    env = gym.make("CFRParking-v1")
    env.reset(seed=0, options={"start_pose": start})
    *_, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert not info["is_success"] and not terminated, why


def test_success_thresholds_are_configurable():
    env = gym.make("CFRParking-v1", success_position=0.05, success_heading=math.radians(20))
    env.reset(seed=0, options={"start_pose": [0.03, 0.0, 0.3]})
    *_, info = env.step(np.zeros(2, dtype=np.float32))
    assert info["is_success"]


def test_a_moving_robot_has_not_parked():
    env = gym.make("CFRParking-v1", success_position=0.2)
    env.reset(seed=0, options={"start_pose": [-0.1, 0.0, 0.0]})
    for _ in range(10):
        *_, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert abs(info["speed"]) > 0.01 and not info["is_success"]


def test_leaving_the_arena_terminates_with_the_failure_term():
    env = gym.make("CFRParking-v1")
    env.reset(seed=0, options={"start_pose": [4.8, 0.0, 0.0]})
    for _ in range(200):
        _, _, terminated, _, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        if terminated:
            break
    assert terminated and not info["is_success"]
    assert info["true_pose"][0] > 5.0
    assert info["reward/failure"] == pytest.approx(-10.0)


def test_a_start_outside_the_arena_is_refused():
    env = gym.make("CFRParking-v1")
    with pytest.raises(ValueError, match=r"start_pose \(x, y\) must lie within the arena \|x\|, \|y\| < 5 m"):
        env.reset(options={"start_pose": [6.0, 0.0, 0.0]})


def test_episodes_are_truncated_at_60_s_by_the_registered_time_limit():
    env = gym.make("CFRParking-v1")
    assert env.spec.max_episode_steps * env.unwrapped.step_seconds == pytest.approx(60.0)
    env.reset(seed=0, options={"start_pose": [-2.0, 0.0, 0.0]})
    steps = 0
    truncated = terminated = False
    while not (terminated or truncated):
        _, _, terminated, truncated, _ = env.step(np.zeros(2, dtype=np.float32))
        steps += 1
    assert truncated and steps == 1200


def test_progress_rewards_driving_towards_the_goal():
    env = gym.make("CFRParking-v1")
    env.reset(seed=0, options={"start_pose": [-2.0, 0.0, 0.0]})
    towards = [env.step(np.array([1.0, 0.0], dtype=np.float32))[4]["reward/progress"] for _ in range(40)]
    env.reset(seed=0, options={"start_pose": [-2.0, 0.0, math.pi]})
    away = [env.step(np.array([1.0, 0.0], dtype=np.float32))[4]["reward/progress"] for _ in range(40)]
    weight = ParkingRewardWeights().progress
    assert np.mean(towards[-10:]) / weight == pytest.approx(1.0, abs=0.05)  # full speed straight at the goal
    assert np.mean(away[-10:]) / weight == pytest.approx(-1.0, abs=0.05)


def test_reward_weights_scale_their_terms():
    base = gym.make("CFRParking-v1")
    heavy = gym.make("CFRParking-v1", reward_weights={"goal": 1.0})
    for env in (base, heavy):
        env.reset(seed=5)
    a = np.array([0.3, 0.1], dtype=np.float32)
    t0 = base.step(a)[4]["reward/goal"]
    t1 = heavy.step(a)[4]["reward/goal"]
    assert t0 < 0.0 and t1 == pytest.approx(5.0 * t0)


def test_observation_is_in_the_goal_frame():
    env = gym.make("CFRParking-v1", goal_pose=(1.0, 2.0, math.pi / 2), arena_half_size=6.0)
    obs, _ = env.reset(seed=0, options={"start_pose": [1.0, 1.0, math.pi / 2]})
    np.testing.assert_allclose(obs[:4], [-1.0, 0.0, 1.0, 0.0], atol=1e-6)


def test_the_agent_sees_odometry_not_the_truth():
    kwargs = {"randomisation": {"odometry_noise": 0.05}}
    seen = gym.make("CFRParking-v1", **kwargs)
    truth = gym.make("CFRParking-v1", observe_true_pose=True, **kwargs)
    for env in (seen, truth):
        env.reset(seed=2, options={"start_pose": [-2.0, 0.0, 0.0]})
        for _ in range(100):
            obs, *_, info = env.step(np.array([0.8, 0.3], dtype=np.float32))
        if env is seen:
            odometry_obs = obs
        else:
            true_obs, true_info = obs, info
    np.testing.assert_allclose(true_obs[:2], true_info["true_pose"][:2], atol=1e-5)
    assert np.hypot(*(odometry_obs[:2] - true_obs[:2])) > 0.01
    assert np.hypot(*(odometry_obs[:2] - true_info["odometry_pose"][:2])) < 1e-5


def test_goal_conditioned_reward_is_vectorised_and_matches_the_step_reward():
    env = gym.make("CFRParkingGoal-v1")
    obs, _ = env.reset(seed=0, options={"start_pose": [0.01, 0.0, 0.0]})
    assert set(obs) == {"observation", "achieved_goal", "desired_goal"}
    obs, reward, *_ = env.step(np.zeros(2, dtype=np.float32))
    compute = env.unwrapped.compute_reward
    assert reward == compute(obs["achieved_goal"], obs["desired_goal"], {}) == 0.0
    achieved = np.repeat(obs["achieved_goal"][None], 5, axis=0)
    achieved[1:, 0] += np.array([0.01, 0.05, 0.5, 2.0])
    np.testing.assert_array_equal(compute(achieved, np.repeat(obs["desired_goal"][None], 5, 0), [{}] * 5),
                                  [0.0, 0.0, -1.0, -1.0, -1.0])  # fmt: skip


# ------------------------------------------------------------------- the start region (a start curriculum)
def starts_of(env, n=300):
    return np.array([env.reset()[1]["start_pose"] for _ in range(n)])


def test_a_narrow_start_region_starts_behind_the_goal_facing_its_heading():
    env = gym.make("CFRParking-v1", goal_pose=(1.0, -0.5, math.pi / 2))
    env.reset(seed=0)
    env.unwrapped.set_start_region((0.4, 1.0), spread=0.1)
    starts = starts_of(env)
    dx, dy = starts[:, 0] - 1.0, starts[:, 1] + 0.5
    distance = np.hypot(dx, dy)
    off_behind = np.abs(np.angle(np.exp(1j * (np.arctan2(dy, dx) - (math.pi / 2 + math.pi)))))
    assert distance.min() >= 0.4 and distance.max() <= 1.0
    assert off_behind.max() <= 0.1 * math.pi + 1e-12 and dy.max() < 0  # all below the goal, which faces +y
    heading_off = np.abs(np.angle(np.exp(1j * (starts[:, 2] - math.pi / 2))))
    assert heading_off.max() <= 0.1 * math.pi + 1e-12 and heading_off.max() > 0.05 * math.pi  # spread, not a point
    assert env.unwrapped.start_region.distance == (0.4, 1.0) and env.unwrapped.start_region.spread == 0.1


def test_the_full_spread_is_the_envs_own_draw_bit_for_bit():
    own, widened = gym.make("CFRParking-v1"), gym.make("CFRParking-v1")
    widened.unwrapped.set_start_region((0.4, 1.0), spread=0.3)
    widened.unwrapped.set_start_region((1.0, 3.0), spread=1.0)
    for env in (own, widened):
        env.reset(seed=7)
    np.testing.assert_array_equal(starts_of(own, 20), starts_of(widened, 20))


def test_a_half_spread_never_starts_ahead_of_the_goal_or_facing_backwards():
    env = gym.make("CFRParking-v1")
    env.reset(seed=1)
    env.unwrapped.set_start_region((1.0, 3.0), spread=0.5)
    starts = starts_of(env)
    assert starts[:, 0].max() <= 1e-9  # the goal faces +x: behind it is x <= 0
    assert np.abs(starts[:, 2]).max() <= math.pi / 2 + 1e-12
    assert starts[:, 0].min() < -2.5 and np.abs(starts[:, 1]).max() > 2.5  # the half-plane is covered


@pytest.mark.parametrize(
    ("distance", "spread", "message"),
    [
        ((0.4, 1.0), 0.0, "start spread must lie in (0, 1] (1: any bearing and heading), got 0.0"),
        ((0.4, 1.0), 1.5, "start spread must lie in (0, 1]"),
        ((1.0, 0.4), 0.5, "start_distance must be (low, high) with 0 < low <= high [m], got (1.0, 0.4)"),
        ((1.0, 6.0), 0.5, "arena_half_size must exceed |goal| + the largest start distance = 6 m"),
    ],
)
def test_a_bad_start_region_is_refused_and_the_region_in_force_is_kept(distance, spread, message):
    env = gym.make("CFRParking-v1")
    with pytest.raises(ValueError) as err:
        env.unwrapped.set_start_region(distance, spread)
    assert message in str(err.value)
    assert env.unwrapped.start_region.distance == (1.0, 3.0) and env.unwrapped.start_region.spread == 1.0


def test_the_vector_env_sets_the_start_region_of_every_robot():
    envs = gym.make_vec("CFRParking-v1", num_envs=8, vectorization_mode="vector_entry_point")
    envs.unwrapped.set_start_region((0.4, 0.6), spread=0.1)
    _, info = envs.reset(seed=0)
    distance = np.hypot(info["start_pose"][:, 0], info["start_pose"][:, 1])
    assert distance.min() >= 0.4 and distance.max() <= 0.6 and info["start_pose"][:, 0].max() < 0
