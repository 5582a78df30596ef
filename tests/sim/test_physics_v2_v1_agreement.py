"""With grip to spare (mu = 5) the v2 contact model is the v1 rolling model."""

import gymnasium as gym
import numpy as np

import cfr_gym  # noqa: F401
from cfr_gym.baselines import IndiveriParking
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.thesis_report import polar_start
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import SimConfig


def _indiveri_30_s(contact: str):
    robot = pctr_robot().replace(friction_coefficient=5.0)
    env = gym.make("CFRParking-v1", robot=robot, sim_config=SimConfig(contact=contact), max_episode_steps=600)
    policy = IndiveriParking(env)
    record = run_episode(env, policy, seed=0, options={"start_pose": polar_start(3.0, 3 * np.pi / 4, 0.0)})
    return record


def test_mu_5_reproduces_v1_over_a_30_s_indiveri_run_within_1_mm():
    v1 = _indiveri_30_s("rolling")
    v2 = _indiveri_30_s("friction")
    assert len(v1.actions) == len(v2.actions)
    assert len(v1.actions) >= 200  # a long run, not a trivial one
    pose_v1, pose_v2 = np.asarray(v1.info["true_pose"]), np.asarray(v2.info["true_pose"])
    assert np.hypot(*(pose_v1[:, :2] - pose_v2[:, :2]).T).max() <= 1e-3
    assert np.abs(pose_v1[:, 2] - pose_v2[:, 2]).max() <= 1e-3
    assert np.asarray(v2.info["slip_distance"]).max() == np.asarray(v1.info["slip_distance"]).max()
