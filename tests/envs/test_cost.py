"""The traction cost every env reports, and constrained training on it (a Lagrangian on the episode cost)."""

from typing import Any

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.envs.env_base import traction_cost
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.fair import friction_metrics
from cfr_gym.tasks import all_env_ids

#: a slippery floor: hard turns at full speed ask more than mu N often, but not at every step
SLIPPERY = {"randomisation": {"friction": 0.3}}


class Slalom:
    """Full speed, full curvature, switching side every 10 steps: slides on a slippery floor."""

    def __init__(self) -> None:
        self.step = 0

    def predict(self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True):
        if episode_start is not None and np.asarray(episode_start).any():
            self.step = 0
        side = 1.0 if (self.step // 10) % 2 else -1.0
        self.step += 1
        return np.array([1.0, side], dtype=np.float32), state


def _slalom_action(env: gym.Env, step: int) -> np.ndarray:
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[0], action[1] = 1.0, 1.0 if (step // 10) % 2 else -1.0
    return action


@pytest.mark.parametrize("env_id", all_env_ids())
def test_every_env_reports_the_cost_as_a_float_zero_at_reset_and_one_where_a_wheel_passed_mu_n(env_id):
    env = gym.make(env_id, **SLIPPERY)
    _, info = env.reset(seed=0)
    assert isinstance(info["cost"], np.float64) and info["cost"] == 0.0
    costs, peaks = [], []
    for step in range(80):
        _, _, terminated, truncated, info = env.step(_slalom_action(env, step))
        assert isinstance(info["cost"], np.float64)
        costs.append(float(info["cost"]))
        peaks.append(float(np.max(info["traction_usage"])))
        if terminated or truncated:
            break
    np.testing.assert_array_equal(costs, np.array(peaks) > 1.0)
    assert 0 < sum(costs) < len(costs)  # the run both slid and held: the test sees both values


def test_gentle_driving_on_the_nominal_floor_costs_nothing():
    env = gym.make("CFRParking-v1")
    env.reset(seed=0)
    for _ in range(40):
        info = env.step(np.array([0.3, 0.0], dtype=np.float32))[4]
        assert info["cost"] == 0.0


def test_the_episode_cost_times_the_step_length_is_the_benchmarks_seconds_above_mu_n():
    env = gym.make("CFRParking-v1", **SLIPPERY)
    record = run_episode(env, Slalom(), seed=4, max_steps=120)
    seconds = friction_metrics(record)["time_above_friction"]
    assert seconds > 0.0
    assert float(np.sum(record.info["cost"])) * record.step_seconds == seconds


def test_the_cost_is_never_nan_and_reads_usage_exactly_at_one_as_within_grip():
    usage = np.array([[0.2, 1.0, 0.5, 0.0], [0.2, 1.0000001, 0.5, 0.0], [np.nan, 0.3, 0.3, 0.3]])
    np.testing.assert_array_equal(traction_cost(usage), [0.0, 1.0, 0.0])


@pytest.mark.parametrize("env_id", ["CFRParking-v1", "CFRPathFollow-v1"])
def test_the_vector_env_reports_the_cost_as_an_array_equal_to_the_single_envs(env_id):
    n = 3
    venv = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **SLIPPERY)
    singles = [gym.make(env_id, **SLIPPERY) for _ in range(n)]
    venv.reset(seed=10)
    for i, env in enumerate(singles):
        env.reset(seed=10 + i)
    for step in range(30):
        action = _slalom_action(singles[0], step)
        info = venv.step(np.tile(action, (n, 1)))[4]
        assert info["cost"].shape == (n,) and info["cost"].dtype == np.float64
        assert info["_cost"].all()
        expected = [env.step(action)[4]["cost"] for env in singles]
        np.testing.assert_array_equal(info["cost"], expected)


def test_the_sb3_adapter_gives_each_sub_env_its_cost():
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=2, seed=0, **SLIPPERY)
    venv.reset()
    infos = venv.step(np.tile([1.0, 1.0], (2, 1)).astype(np.float32))[3]
    assert [type(info["cost"]) for info in infos] == [np.float64, np.float64]


# ----------------------------------------------------------------- the Lagrangian
sb3 = pytest.importorskip("stable_baselines3")
from stable_baselines3.common.vec_env import DummyVecEnv  # noqa: E402

from cfr_gym.agents.constrained import CostPenaltyVecEnv, LagrangeMultiplier, LagrangianCallback  # noqa: E402


def test_the_multiplier_rises_by_the_step_times_the_excess_while_the_episodes_cost_more_than_the_budget():
    multiplier = LagrangeMultiplier(budget=10.0, learning_rate=0.1)
    assert multiplier.update(15.0) == pytest.approx(0.5)
    assert multiplier.update(12.0) == pytest.approx(0.7)
    assert multiplier.history == [(15.0, pytest.approx(0.5)), (12.0, pytest.approx(0.7))]


def test_the_multiplier_falls_while_the_episodes_cost_less_and_stops_at_zero():
    multiplier = LagrangeMultiplier(budget=10.0, learning_rate=0.1, initial=0.5)
    assert multiplier.update(8.0) == pytest.approx(0.3)
    assert multiplier.update(0.0) == 0.0  # 0.3 - 1.0 floored
    assert multiplier.update(0.0) == 0.0


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ({"budget": -1.0}, "budget must be a finite number >= 0"),
        ({"budget": float("nan")}, "budget must be a finite number >= 0"),
        ({"budget": 1.0, "learning_rate": 0.0}, "learning_rate must be a finite number > 0"),
        ({"budget": 1.0, "initial": -0.1}, "initial must be a finite number >= 0"),
        ({"budget": True}, "budget must be a finite number >= 0"),
    ],
)
def test_bad_multiplier_settings_are_refused_naming_them(arguments, message):
    with pytest.raises(ValueError, match=message):
        LagrangeMultiplier(**arguments)


def test_a_nan_episode_cost_is_refused_not_folded_into_lambda():
    with pytest.raises(ValueError, match="mean_episode_cost must be a finite number >= 0"):
        LagrangeMultiplier(budget=1.0).update(float("nan"))


class EveryOtherStepCosts(gym.Env):
    """Reward 1 each step, cost 1 on odd steps, episodes of 4 steps."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1, dtype=np.float32), {"cost": 0.0}

    def step(self, action):
        self.t += 1
        return np.zeros(1, dtype=np.float32), 1.0, self.t == 4, False, {"cost": float(self.t % 2)}


def test_the_penalty_wrapper_subtracts_lambda_times_the_cost_and_sums_each_episodes_cost():
    multiplier = LagrangeMultiplier(budget=0.0, initial=0.25)
    venv = CostPenaltyVecEnv(DummyVecEnv([EveryOtherStepCosts]), multiplier)
    venv.reset()
    rewards = []
    for _ in range(4):
        _, reward, done, infos = venv.step(np.zeros((1, 1), dtype=np.float32))
        rewards.append(float(reward[0]))
    np.testing.assert_array_equal(rewards, [0.75, 1.0, 0.75, 1.0])
    assert done[0] and infos[0]["episode_cost"] == 2.0
    assert venv.pop_episode_costs() == [2.0]
    assert venv.pop_episode_costs() == []


def test_the_penalty_wrapper_refuses_an_env_without_a_cost():
    venv = CostPenaltyVecEnv(DummyVecEnv([lambda: gym.make("Pendulum-v1")]), LagrangeMultiplier(budget=1.0))
    venv.reset()
    with pytest.raises(ValueError, match="sub-env 0's step info has no 'cost'"):
        venv.step(np.zeros((1, 1), dtype=np.float32))


def test_ppo_trains_with_the_lagrangian_and_the_multiplier_follows_the_episode_costs():
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    # short episodes so that every rollout finishes some; a budget of 0 makes any cost raise lambda
    inner = make_sb3_vec_env("CFRParking-v1", n_envs=4, seed=0, max_episode_steps=50, **SLIPPERY)
    multiplier = LagrangeMultiplier(budget=0.0, learning_rate=0.01)
    venv = CostPenaltyVecEnv(inner, multiplier)
    model = sb3.PPO("MlpPolicy", venv, n_steps=128, batch_size=128, n_epochs=1, seed=0, device="cpu")
    model.learn(1024, callback=LagrangianCallback(venv))
    assert model.num_timesteps == 1024
    assert len(multiplier.history) == 2  # one update per rollout of 4 x 128 steps
    first_cost, first_lambda = multiplier.history[0]
    assert first_cost > 0.0  # the untrained policy slides on the slippery floor
    assert first_lambda == pytest.approx(0.01 * first_cost)
    assert multiplier.value == pytest.approx(0.01 * sum(cost for cost, _ in multiplier.history))


def test_the_penalty_wrapper_reports_the_mean_cost_per_step_of_every_sub_env():
    venv = CostPenaltyVecEnv(DummyVecEnv([EveryOtherStepCosts, EveryOtherStepCosts]), LagrangeMultiplier(budget=0.5))
    assert venv.pop_step_cost_rate() is None  # no step yet
    venv.reset()
    for _ in range(3):
        venv.step(np.zeros((2, 1), dtype=np.float32))
    assert venv.pop_step_cost_rate() == pytest.approx(4 / 6)  # steps 1 and 3 cost, of 3 steps, in both envs
    venv.step(np.zeros((2, 1), dtype=np.float32))
    assert venv.pop_step_cost_rate() == 0.0  # the window restarts at each call: step 4 costs nothing


def test_a_per_step_constraint_moves_lambda_by_the_rollouts_cost_rate_not_its_episode_costs():
    # the cost rate is a half (every other step) whatever the episode length: a budget of 0.1 of the steps
    multiplier = LagrangeMultiplier(budget=0.1, learning_rate=1.0)
    venv = CostPenaltyVecEnv(DummyVecEnv([EveryOtherStepCosts]), multiplier)
    model = sb3.PPO("MlpPolicy", venv, n_steps=8, batch_size=8, n_epochs=1, seed=0, device="cpu")
    model.learn(16, callback=LagrangianCallback(venv, per_step=True))
    assert [cost for cost, _ in multiplier.history] == [0.5, 0.5]
    assert multiplier.value == pytest.approx(2 * (0.5 - 0.1))


def test_a_per_step_budget_above_one_is_refused():
    venv = CostPenaltyVecEnv(DummyVecEnv([EveryOtherStepCosts]), LagrangeMultiplier(budget=2.0))
    with pytest.raises(ValueError, match=r"a per-step cost budget is a fraction of the steps in \[0, 1\], got 2.0"):
        LagrangianCallback(venv, per_step=True)
