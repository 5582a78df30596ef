"""The signed-polar path follower, the trajectory tracker and the classical peers."""

import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.baselines import PurePursuit, SignedPolarPathFollower, Stanley, TrajectoryTracker
from cfr_gym.baselines.signed_polar import lyapunov_63
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.thesis_report import converged_rms, neglected_term_size, path_run
from cfr_gym.sim import SimConfig

#: stated bounds on the RMS cross-track error after convergence at s_des = 0.1 m/s [m]
RMS_BOUND = {SignedPolarPathFollower: 0.002, PurePursuit: 0.02, Stanley: 0.012}


@pytest.mark.parametrize("policy_cls", [SignedPolarPathFollower, PurePursuit, Stanley])
@pytest.mark.parametrize("path", ["line", "sine", "circle"])
def test_each_path_is_followed_from_an_offset_start(path, policy_cls):
    record, _ = path_run(path, policy_cls)
    converge_time, rms, _ = converged_rms(record)
    assert record.success, (path, policy_cls.__name__)
    assert converge_time < 10.0
    assert rms < RMS_BOUND[policy_cls], (path, policy_cls.__name__, rms)


def test_the_reference_point_starts_ahead_so_e_is_negative_and_theta_inside_pi_2():
    env = gym.make("CFRPathFollow-v1", path="line")
    policy = SignedPolarPathFollower(env)
    obs, info = env.reset(seed=0, options={"start_pose": [0.0, 0.3, 0.2]})
    policy.reset(info)
    policy.predict(obs)
    e, theta, _ = policy.last_polar
    assert e[0] < 0.0 and abs(theta[0]) <= math.atan(1.0) + 1e-9


def test_the_neglected_frame_rotation_term_vanishes_on_the_line_only():
    assert neglected_term_size("line") == 0.0
    assert neglected_term_size("circle") > 1e-3


def test_lyapunov_63_does_not_increase_on_a_straight_path_on_ideal_kinematics():
    # the equivalent unicycle of (16)-(21): rolling wheels, no chord feedforward (v1 kinematics)
    ideal = SimConfig(
        wheel_dynamics=False, encoder_quantisation=False, deflection_rate_limit=1000.0,
        contact="rolling", chord_feedforward=False,
    )  # fmt: skip
    env = gym.make("CFRPathFollow-v1", path="line", control_hz=200, sim_config=ideal, max_episode_steps=20000)
    policy = SignedPolarPathFollower(env, dynamic_extension=False, epsilon=0.02)
    obs, info = env.reset(seed=0, options={"start_pose": [0.0, 0.1, 0.1]})
    policy.reset(info)
    values, realised = [], []
    for _ in range(3000):
        action, _ = policy.predict(obs)
        e, theta, alpha = policy.last_polar
        if abs(e[0]) <= policy.epsilon:
            break
        values.append(lyapunov_63(e, theta, alpha, policy.k3)[0])
        realised.append(abs(action[1]) < 1.0)  # (71) assumes the commanded curvature is realised, not saturated
        obs, *_ = env.step(action)
    values, realised = np.array(values), np.array(realised[:-1])
    assert values.size > 100 and realised.mean() > 0.6
    # V' = -k1 e^2 - k2 alpha^2 - k3 k4 theta^2 + k3 s_des theta sin(theta)/e <= 0 for e < 0 (71)
    assert np.diff(values)[realised].max() <= 1e-6 * values[0]
    assert values[-1] < 0.05 * values[0]


def test_the_path_follower_reads_each_random_episodes_path_from_the_env():
    env = gym.make("CFRPathFollow-v1", path="random")
    policy = SignedPolarPathFollower(env)
    obs, _ = env.reset(seed=0)
    assert np.all(np.isfinite(policy.predict(obs)[0]))
    assert policy.paths[0] is env.unwrapped.episode_path
    obs, _ = env.reset()
    policy.predict(obs, episode_start=np.ones(1, dtype=bool))
    assert policy.paths[0] is env.unwrapped.episode_path  # the new episode's path


def test_trajectory_tracker_starts_from_the_measured_state_and_converges():
    env = gym.make("CFRParking-v1", max_episode_steps=400)
    policy = TrajectoryTracker(env, trajectory=lambda t: (0.2, 1.0 if t < 10 else -0.5))
    record = run_episode(env, policy, options={"start_pose": [-1.0, 0.0, 0.0]})
    scaling = env.unwrapped.action_scaling
    first_u, first_c = record.actions[0, 0] * scaling.u_max, record.actions[0, 1] * scaling.c_max
    assert first_u == pytest.approx(0.0, abs=0.02) and first_c == pytest.approx(0.0, abs=0.05)  # continuous at t = 0
    step = env.unwrapped.step_seconds
    at_9s = int(9.0 / step)
    assert record.info["measured_speed"][at_9s] == pytest.approx(0.2, abs=0.01)
    # the extension (k_c = 0.25) has 1 - exp(-0.25 * 9) = 0.895 of the step at 9 s; the loaded loops
    # bend the frame a little behind it (measured 0.878)
    assert record.info["measured_curvature"][at_9s] == pytest.approx(1.0 - math.exp(-0.25 * 9.0), abs=0.03)
    assert np.abs(np.diff(record.actions[:, 1] * scaling.c_max)).max() < 1.6  # the jump at 10 s is smoothed


@pytest.mark.parametrize("policy_cls", [SignedPolarPathFollower, PurePursuit, Stanley])
def test_path_policies_run_batched_through_sb3_evaluate_policy(policy_cls):
    from stable_baselines3.common.evaluation import evaluate_policy

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRPathFollow-v1", n_envs=3, seed=0, path="circle")
    mean, _ = evaluate_policy(policy_cls(venv), venv, n_eval_episodes=3)
    assert np.isfinite(mean) and mean > 5.0


def test_motion_policies_refuse_a_wheel_mode_env():
    env = gym.make("CFRPathFollow-v1", action_mode="wheels")
    with pytest.raises(ValueError, match="action_mode='motion'"):
        PurePursuit(env)
