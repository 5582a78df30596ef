"""CFRParking-v1's forward_only option: the thesis's cusp-free class as an action space."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cfr_gym  # noqa: F401
from cfr_gym.baselines import IndiveriParking
from cfr_gym.evaluation import run_episode


@pytest.mark.parametrize("env_id", ["CFRParking-v1", "CFRParkingGoal-v1"])
def test_forward_only_env_passes_gymnasiums_checker(env_id):
    env = gym.make(env_id, forward_only=True)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.action_space.low.tolist() == [0.0, -1.0]
    assert env.action_space.high.tolist() == [1.0, 1.0]


def test_the_default_env_keeps_the_symmetric_action_space():
    env = gym.make("CFRParking-v1")
    assert env.action_space.low.tolist() == [-1.0, -1.0]


def test_a_negative_speed_action_is_refused_not_clipped():
    env = gym.make("CFRParking-v1", forward_only=True)
    env.reset(seed=0)
    env.step(np.array([0.5, -1.0], dtype=np.float32))
    with pytest.raises(ValueError, match=r"action\[0\].*forward_only"):
        env.step(np.array([-0.1, 0.0], dtype=np.float32))


def test_the_vector_env_has_the_same_space_and_check():
    envs = gym.make_vec("CFRParking-v1", num_envs=3, vectorization_mode="vector_entry_point", forward_only=True)
    assert envs.single_action_space.low.tolist() == [0.0, -1.0]
    envs.reset(seed=0)
    envs.step(np.tile([0.5, 0.0], (3, 1)).astype(np.float32))
    with pytest.raises(ValueError, match="forward_only"):
        envs.step(np.array([[0.5, 0.0], [-0.5, 0.0], [0.5, 0.0]], dtype=np.float32))


def test_a_forward_only_law_runs_unchanged_in_the_forward_only_env():
    env = gym.make("CFRParking-v1", forward_only=True)
    record = run_episode(env, IndiveriParking(env), seed=0, options={"start_pose": [-2.0, 1.0, 0.5]})
    assert record.success
    assert record.actions[:, 0].min() >= 0.0


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"forward_only": 1}, "forward_only"), ({"forward_only": True, "action_mode": "wheels"}, "action_mode")],
)
def test_bad_forward_only_arguments_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        gym.make("CFRParking-v1", **kwargs)
