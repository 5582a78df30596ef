"""Residual learning over a reference law: the wrapper reproduces the law with a zero correction."""

import importlib.util
import math
from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.agents.residual import ResidualPolicyWrapper
from cfr_gym.baselines import POLICIES
from cfr_gym.evaluation import run_episode

#: parking and path policies, each with the extras it needs (OMPL for plan-then-track, CasADi for MPC)
PARKING = {"indiveri": (), "signed_polar_parking": (), "aicardi": (), "dubins_track": ("ompl",),
           "reeds_shepp_track": ("ompl",), "mpc_parking": ("casadi",)}  # fmt: skip
PATH = {"signed_polar": (), "pure_pursuit": (), "stanley": (), "mpc_path": ("casadi",)}
ENV_OF = {**dict.fromkeys(PARKING, "CFRParking-v1"), **dict.fromkeys(PATH, "CFRPathFollow-v1")}
#: steps compared per episode: long enough for the laws' integrators and switches to act (the MPC solves are slow)
STEPS = {"mpc_parking": 15, "mpc_path": 15}


def _needs(extras: tuple[str, ...]) -> None:
    for module in extras:
        if importlib.util.find_spec(module) is None:
            pytest.skip(f"{module} is not installed (an optional extra)")


class ZeroResidual:
    """A residual agent that never corrects."""

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        return np.zeros(2, dtype=np.float32), state


class ActionRecorder(gym.Wrapper):
    """Records the actions the env receives."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.received: list[np.ndarray] = []

    def step(self, action):
        self.received.append(np.array(action))
        return self.env.step(action)


@pytest.mark.parametrize("name", [*PARKING, *PATH])
def test_a_zero_residual_reproduces_the_reference_policy_bit_for_bit(name):
    _needs({**PARKING, **PATH}[name])
    env_id, steps = ENV_OF[name], STEPS.get(name, 150)
    plain = gym.make(env_id)
    reference = run_episode(plain, POLICIES[name](plain), seed=3, max_steps=steps)
    residual_env = ResidualPolicyWrapper(gym.make(env_id), base=name, scale=0.3)
    residual = run_episode(residual_env, ZeroResidual(), seed=3, max_steps=steps)
    assert residual.steps == reference.steps
    np.testing.assert_array_equal(residual.info["true_pose"], reference.info["true_pose"])
    np.testing.assert_array_equal(residual.rewards, reference.rewards)
    np.testing.assert_array_equal(residual.observations[:, :-2], reference.observations)
    # each observation carries the action the law then took
    np.testing.assert_array_equal(residual.observations[:-1, -2:], reference.actions)


def test_the_base_action_in_the_observation_is_what_the_reference_proposes_for_it():
    env = ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="indiveri")
    obs, _ = env.reset(seed=1)
    inner_dim = env.env.observation_space.shape[0]
    assert env.observation_space.shape == (inner_dim + 2,)
    assert env.observation_space.contains(obs)
    np.testing.assert_array_equal(obs[inner_dim:], env.base_action)
    obs, *_ = env.step(np.zeros(2, dtype=np.float32))
    np.testing.assert_array_equal(obs[inner_dim:], env.base_action)


def test_without_observe_base_action_the_observation_is_the_envs_own():
    inner = gym.make("CFRParking-v1")
    env = ResidualPolicyWrapper(inner, base="indiveri", observe_base_action=False)
    obs, _ = env.reset(seed=1)
    assert env.observation_space == inner.observation_space
    assert obs.shape == inner.observation_space.shape


def test_the_env_receives_the_base_action_plus_the_scaled_residual():
    recorder = ActionRecorder(gym.make("CFRParking-v1"))
    env = ResidualPolicyWrapper(recorder, base="indiveri", scale=0.3)
    env.reset(seed=2)
    for _ in range(5):  # away from the start, where the law's speed is off the bounds
        env.step(np.zeros(2, dtype=np.float32))
    base = env.base_action.astype(np.float64)
    residual = np.array([-0.5, 0.25], dtype=np.float32)
    env.step(residual)
    expected = np.clip(base + 0.3 * residual.astype(np.float64), -1.0, 1.0).astype(np.float32)
    np.testing.assert_array_equal(recorder.received[-1], expected)


def test_with_a_fade_distance_the_correction_shrinks_as_the_square_of_the_goal_distance():
    recorder = ActionRecorder(gym.make("CFRParking-v1"))
    env = ResidualPolicyWrapper(recorder, base="indiveri", scale=0.3, fade_distance=0.5)
    residual = np.array([-0.5, 0.25], dtype=np.float32)
    for start, share in (([0.1, 0.0, 0.0], (0.1 / 0.5) ** 2), ([0.0, -0.25, 0.0], 0.25), ([2.0, 0.0, 0.0], 1.0)):
        obs, _ = env.reset(seed=2, options={"start_pose": start})
        assert math.hypot(obs[0], obs[1]) == pytest.approx(math.hypot(start[0], start[1]), abs=1e-6)  # at rest
        base = env.base_action.astype(np.float64)
        env.step(residual)
        expected = np.clip(base + share * 0.3 * residual.astype(np.float64), -1.0, 1.0).astype(np.float32)
        np.testing.assert_allclose(recorder.received[-1], expected, rtol=0, atol=2e-7)


def test_the_fade_belongs_to_parking_and_a_bad_distance_is_refused_naming_the_range():
    with pytest.raises(ValueError, match="fade_distance fades the correction near the parking goal"):
        ResidualPolicyWrapper(gym.make("CFRPathFollow-v1"), base="signed_polar", fade_distance=0.3)
    for bad in (0.0, -0.3, 6.0, float("nan"), True, "0.3"):
        with pytest.raises(ValueError, match=r"fade_distance must be a number in \(0, 5\] m or None"):
            ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="indiveri", fade_distance=bad)


def test_the_sum_is_clipped_to_the_envs_action_bounds_and_the_forward_only_speed_floor():
    recorder = ActionRecorder(gym.make("CFRParking-v1", forward_only=True))
    env = ResidualPolicyWrapper(recorder, base="indiveri", scale=2.0)
    env.reset(seed=2)
    env.step(np.array([1.0, 1.0], dtype=np.float32))
    np.testing.assert_array_equal(recorder.received[-1], [1.0, 1.0])
    env.step(np.array([-1.0, -1.0], dtype=np.float32))
    np.testing.assert_array_equal(recorder.received[-1], [0.0, -1.0])


def test_the_reference_policy_restarts_at_every_reset():
    env = ResidualPolicyWrapper(gym.make("CFRPathFollow-v1"), base="signed_polar")
    first = run_episode(env, ZeroResidual(), seed=5, max_steps=60)
    run_episode(env, ZeroResidual(), seed=9, max_steps=37)  # leaves the law's integrators mid-episode
    again = run_episode(env, ZeroResidual(), seed=5, max_steps=60)
    np.testing.assert_array_equal(again.observations, first.observations)
    np.testing.assert_array_equal(again.info["true_pose"], first.info["true_pose"])


def test_a_policy_of_another_task_is_refused_naming_the_allowed_ones():
    with pytest.raises(ValueError, match=r"CFRPathFollow-v1, one of \['signed_polar', 'pure_pursuit'.*got 'indiveri'"):
        ResidualPolicyWrapper(gym.make("CFRPathFollow-v1"), base="indiveri")
    with pytest.raises(ValueError, match=r"CFRParking-v1, one of \['indiveri'.*got 'stanley'"):
        ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="stanley")
    with pytest.raises(ValueError, match=r"one of .* got 'no_such_law'"):
        ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="no_such_law")


def test_the_goal_conditioned_form_and_non_cfr_envs_are_refused():
    with pytest.raises(ValueError, match=r"needs a Box observation.*use CFRParking-v1"):
        ResidualPolicyWrapper(gym.make("CFRParkingGoal-v1"), base="indiveri")
    with pytest.raises(ValueError, match="must be a cfr-gym env"):
        ResidualPolicyWrapper(gym.make("Pendulum-v1"), base="indiveri")


@pytest.mark.parametrize("scale", [0.0, -0.1, 2.5, float("nan"), True, "0.3"])
def test_a_scale_outside_0_to_2_is_refused(scale):
    with pytest.raises(ValueError, match=r"scale must be a real number in \(0, 2\]"):
        ResidualPolicyWrapper(gym.make("CFRParking-v1"), scale=scale)


@pytest.mark.parametrize("residual", [[1.5, 0.0], [0.0, float("nan")], [0.0, -1.01]])
def test_a_residual_outside_the_unit_box_is_refused_not_clipped(residual):
    env = ResidualPolicyWrapper(gym.make("CFRParking-v1"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"residual action\[\d\] must be finite and within \[-1, 1\]"):
        env.step(np.array(residual))


def test_a_residual_of_the_wrong_shape_is_refused():
    env = ResidualPolicyWrapper(gym.make("CFRParking-v1"))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"residual action must have shape \(2,\), got \(3,\)"):
        env.step(np.zeros(3))


def test_the_reference_gains_are_passed_on_and_checked():
    env = ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="aicardi", base_kwargs={"k": 2.0})
    assert env.base_policy.k == 2.0
    with pytest.raises(ValueError, match="k must be a finite number > 0"):
        ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="aicardi", base_kwargs={"k": -1.0})


def test_sb3_ppo_trains_on_the_residual_env_in_a_dummy_vec_env():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env
    from stable_baselines3.common.env_util import make_vec_env

    check_env(ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="indiveri"))
    venv = make_vec_env(lambda: ResidualPolicyWrapper(gym.make("CFRParking-v1"), base="indiveri"), n_envs=2, seed=0)
    model = sb3.PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128)
    assert model.num_timesteps == 128
