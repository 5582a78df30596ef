"""The native vector env and the SB3 adapter: one batched simulator, equal to N single envs."""

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401

ENV_IDS = ["CFRParking-v0", "CFRParkingGoal-v0", "CFRPathFollow-v0"]


def _flat(x):
    if isinstance(x, dict):
        return np.concatenate([np.ravel(x[k]) for k in sorted(x)])
    return np.ravel(x)


def _row(obs, i):
    return {k: v[i] for k, v in obs.items()} if isinstance(obs, dict) else obs[i]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_make_vec_uses_the_native_vector_env(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    assert type(envs.unwrapped).__name__.endswith("VectorEnv")
    obs, info = envs.reset(seed=0)
    assert _flat(_row(obs, 0)).size == gym.spaces.flatdim(envs.unwrapped.single_observation_space)
    assert info["_is_success"].all() and info["true_pose"].shape == (3, 3)
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.NEXT_STEP


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_vector_env_equals_n_single_envs_step_for_step(env_id):
    n, seed, steps = 4, 10, 60
    short = {"max_episode_steps": 25}  # forces episode ends and autoresets within the run
    envs = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **short)
    singles = [gym.make(env_id, **short) for _ in range(n)]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, (steps, n, envs.unwrapped.single_action_space.shape[0])).astype(np.float32)
    obs, _ = envs.reset(seed=seed)
    single_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    ended = [False] * n
    restarts = 0
    for k in range(steps):
        for i in range(n):
            np.testing.assert_array_equal(_flat(_row(obs, i)), _flat(single_obs[i]), err_msg=f"step {k}, env {i}")
        obs, reward, terminated, truncated, _ = envs.step(actions[k])
        for i, env in enumerate(singles):
            if ended[i]:  # NEXT_STEP autoreset: this step resets, reward 0
                single_obs[i], _ = env.reset()
                assert reward[i] == 0.0 and not terminated[i] and not truncated[i]
                ended[i] = False
                continue
            single_obs[i], r, te, tr, _ = env.step(actions[k, i])
            assert reward[i] == r and terminated[i] == te and truncated[i] == tr
            ended[i] = te or tr
            restarts += int(ended[i])
    assert restarts >= n  # every sub-env went through at least one autoreset


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_a_nan_action_in_any_sub_env_is_refused(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    actions = np.zeros((3, 2), dtype=np.float32)
    actions[2, 1] = np.nan
    with pytest.raises(ValueError, match=r"actions\[2, 1\] must be finite and within \[-1, 1\]"):
        envs.step(actions)


@pytest.mark.parametrize("env_id", ["CFRParking-v0", "CFRPathFollow-v0"])
def test_100k_random_steps_leave_no_nan_or_inf(env_id):
    envs = gym.make_vec(env_id, num_envs=256, vectorization_mode="vector_entry_point", max_episode_steps=200)
    envs.action_space.seed(0)
    obs, _ = envs.reset(seed=0)
    low, high = envs.unwrapped.single_observation_space.low, envs.unwrapped.single_observation_space.high
    for _ in range(400):
        obs, reward, *_ = envs.step(envs.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
        assert np.all(obs >= low) and np.all(obs <= high)


def test_sb3_trains_on_the_batched_simulator():
    sb3 = pytest.importorskip("stable_baselines3")
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v0", n_envs=8, seed=0, max_episode_steps=30)
    model = sb3.PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    model.learn(512)
    obs = venv.reset()
    terminal_seen = False
    for _ in range(40):
        obs, _rewards, dones, infos = venv.step(model.predict(obs, deterministic=True)[0])
        for done, info in zip(dones, infos, strict=True):
            if done:
                terminal_seen = True
                assert "terminal_observation" in info and info["TimeLimit.truncated"] in (True, False)
                assert "is_success" in info and "episode" in info
    assert terminal_seen


def test_sb3_evaluate_policy_runs_on_the_adapter():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.evaluation import evaluate_policy

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v0", n_envs=4, seed=1, max_episode_steps=20)
    model = sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=32, seed=0)
    mean, std = evaluate_policy(model, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and np.isfinite(std)


@pytest.mark.parametrize("env_id", ["CFRParking-v0", "CFRPathFollow-v0"])
def test_the_vector_env_takes_exactly_the_single_envs_arguments(env_id):
    with pytest.raises(TypeError, match="colour"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", colour="red")
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec(env_id, num_envs=0, vectorization_mode="vector_entry_point")
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", control_hz=50)
    assert envs.unwrapped.control_hz == 50
