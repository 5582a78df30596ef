"""The native vector env and the SB3 adapter: one batched simulator, equal to N single envs."""

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.tasks import TASKS, all_env_ids

ENV_IDS = list(all_env_ids())  # every registered id: a new task gets these checks with no edit here
PLAIN_IDS = [task.env_id for task in TASKS.values()]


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


@pytest.mark.parametrize("env_id", PLAIN_IDS)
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

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=8, seed=0, max_episode_steps=30)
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

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=4, seed=1, max_episode_steps=20)
    model = sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=32, seed=0)
    mean, std = evaluate_policy(model, venv, n_eval_episodes=4)
    assert np.isfinite(mean) and np.isfinite(std)


@pytest.mark.parametrize("env_id", PLAIN_IDS)
def test_the_vector_env_takes_exactly_the_single_envs_arguments(env_id):
    with pytest.raises(TypeError, match="colour"):
        gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", colour="red")
    with pytest.raises(ValueError, match="num_envs must be an integer >= 1"):
        gym.make_vec(env_id, num_envs=0, vectorization_mode="vector_entry_point")
    envs = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point", control_hz=50)
    assert envs.unwrapped.control_hz == 50


# ------------------------------------------------------------------ autoreset modes, infos
MODES = [gym.vector.AutoresetMode.NEXT_STEP, gym.vector.AutoresetMode.SAME_STEP, gym.vector.AutoresetMode.DISABLED]


def assert_same(native, reference, where):
    """``native`` equals ``reference`` (what Gymnasium's SyncVectorEnv gives) value for value, recursively."""
    if isinstance(reference, dict):
        assert set(native) == set(reference), f"{where}: keys differ: {sorted(set(native) ^ set(reference))}"
        for key in reference:
            assert_same(native[key], reference[key], f"{where}[{key!r}]")
    elif isinstance(reference, np.ndarray) and reference.dtype == object and isinstance(native, np.ndarray):
        assert native.shape == reference.shape, where
        for i, (a, b) in enumerate(zip(native, reference, strict=True)):
            if b is None:
                assert a is None, f"{where}[{i}]"
            else:
                assert_same(a, b, f"{where}[{i}]")
    else:
        a, b = np.asarray(native), np.asarray(reference)
        assert a.shape == b.shape, f"{where}: shape {a.shape} != {b.shape}"
        np.testing.assert_array_equal(a, b, err_msg=where)


def _without_rl_zoo_flag(info):
    """rl_zoo3 (imported by the agents) patches Gymnasium's TimeLimit to add ``TimeLimit.truncated``
    to single envs' infos at a time limit; the native vector env keeps its own time limit."""
    if not isinstance(info, dict):
        return info
    return {
        k: _without_rl_zoo_flag(v) for k, v in info.items() if k not in ("TimeLimit.truncated", "_TimeLimit.truncated")
    }


def _envs(env_id, n, mode, vectorization_mode, **kwargs):
    if vectorization_mode == "sync":
        return gym.make_vec(env_id, n, vectorization_mode="sync", vector_kwargs={"autoreset_mode": mode}, **kwargs)
    return gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", autoreset_mode=mode, **kwargs)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.name)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_autoreset_mode_equals_gymnasiums_sync_vector_env_bit_for_bit(env_id, mode):
    """Observations, rewards, episode ends and infos (final_obs / final_info included) equal N single envs."""
    n, steps = 3, 45
    kwargs = {"max_episode_steps": 12} if env_id != "CFRPathFollow-v1" else {"max_episode_steps": 12, "path": "random"}
    native, sync = _envs(env_id, n, mode, "native", **kwargs), _envs(env_id, n, mode, "sync", **kwargs)
    assert native.metadata["autoreset_mode"] == mode and native.unwrapped.autoreset_mode == mode
    rng = np.random.default_rng(1)
    actions = rng.uniform(-1, 1, (steps, n, native.single_action_space.shape[0])).astype(np.float32)
    for label, a, b in zip(("obs", "info"), native.reset(seed=7), sync.reset(seed=7), strict=True):
        assert_same(a, b, f"reset {label}")
    ended_episodes = 0
    for k in range(steps):
        out_native, out_sync = native.step(actions[k]), sync.step(actions[k])
        reference = (*out_sync[:4], _without_rl_zoo_flag(out_sync[4]))
        for label, a, b in zip(
            ("obs", "reward", "terminated", "truncated", "info"), out_native, reference, strict=True
        ):
            assert_same(a, b, f"step {k} {label}")
        ended = out_sync[2] | out_sync[3]
        ended_episodes += int(ended.sum())
        if mode == gym.vector.AutoresetMode.DISABLED and ended.any():
            options = {"reset_mask": ended.copy()}
            reset_native = native.reset(options=dict(options))
            reset_sync = sync.reset(options=dict(options))
            for label, a, b in zip(("obs", "info"), reset_native, reset_sync, strict=True):
                assert_same(a, b, f"step {k} masked reset {label}")
    assert ended_episodes >= 2 * n  # every mode went through its episode-end handling


def test_same_step_puts_the_last_observation_and_info_in_final_obs_and_final_info():
    envs = _envs("CFRParking-v1", 2, gym.vector.AutoresetMode.SAME_STEP, "native", max_episode_steps=3)
    envs.reset(seed=0)
    for _ in range(2):
        _, _, _, truncated, info = envs.step(np.zeros((2, 2), dtype=np.float32))
        assert not truncated.any() and "final_obs" not in info
    obs, reward, _, truncated, info = envs.step(np.full((2, 2), 0.5, dtype=np.float32))
    assert truncated.all() and info["_final_obs"].all() and info["_final_info"].all()
    assert np.all(info["final_info"]["time"] == pytest.approx(0.15))  # the ended episode's last step
    assert np.all(info["time"] == 0.0) and np.all(info["reward/progress"] == 0.0)  # the new episode's reset info
    assert not np.array_equal(info["final_obs"][0], obs[0]) and reward[0] != 0.0


def test_disabled_autoreset_refuses_to_step_an_ended_sub_env_until_it_is_reset():
    envs = _envs("CFRParking-v1", 2, gym.vector.AutoresetMode.DISABLED, "native", max_episode_steps=1)
    envs.reset(seed=0)
    envs.step(np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(gym.error.ResetNeeded, match=r"sub-envs \[0, 1\] have ended .*reset_mask"):
        envs.step(np.zeros((2, 2), dtype=np.float32))
    with pytest.raises(ValueError, match=r"reset_mask.*bool array of shape \(2,\)"):
        envs.reset(options={"reset_mask": [True, False]})
    envs.reset(options={"reset_mask": np.array([True, True])})
    envs.step(np.zeros((2, 2), dtype=np.float32))


def test_an_unknown_autoreset_mode_is_refused_with_the_allowed_ones():
    with pytest.raises(ValueError, match=r"autoreset_mode must be .*NEXT_STEP.*SAME_STEP.*DISABLED"):
        gym.make_vec("CFRParking-v1", 2, vectorization_mode="vector_entry_point", autoreset_mode="sometimes")
    envs = gym.make_vec("CFRParking-v1", 2, vectorization_mode="vector_entry_point", autoreset_mode="SameStep")
    assert envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_reset_and_step_infos_have_one_key_set_of_numpy_values(env_id):
    env = gym.make(env_id)
    _, reset_info = env.reset(seed=0)
    step_info = env.step(env.action_space.sample())[4]
    assert set(reset_info) == set(step_info)
    for info in (reset_info, step_info):
        assert isinstance(info["is_success"], np.ndarray) and info["is_success"].dtype == bool
        assert all(isinstance(v, np.generic | np.ndarray) and np.asarray(v).dtype != object for v in info.values())
    assert all(reset_info[k] == 0.0 for k in reset_info if k.startswith("reward/"))


def test_the_native_path_env_publishes_each_sub_envs_episode_path():
    envs = gym.make_vec("CFRPathFollow-v1", 3, vectorization_mode="vector_entry_point", path="random")
    with pytest.raises(gym.error.ResetNeeded):
        envs.unwrapped.current_path(0)
    _, info = envs.reset(seed=4)
    singles = [gym.make("CFRPathFollow-v1", path="random") for _ in range(3)]
    for i, env in enumerate(singles):
        env.reset(seed=4 + i)
        assert envs.unwrapped.current_path(i) == env.unwrapped.episode_path
        assert info["path_length"][i] == env.unwrapped.episode_path.length


# --------------------------------------------------------------------------- the SB3 adapter
@pytest.mark.parametrize("env_id", PLAIN_IDS)
def test_the_sb3_adapter_gives_the_infos_make_vec_env_gives(env_id):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_util import make_vec_env

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    n, steps, limit = 3, 30, 9
    ours = make_sb3_vec_env(env_id, n_envs=n, seed=3, monitor=False, max_episode_steps=limit)
    theirs = make_vec_env(env_id, n_envs=n, seed=3, env_kwargs={"max_episode_steps": limit})
    assert_same(ours.reset(), theirs.reset(), "reset obs")
    for i in range(n):
        assert_same(ours.reset_infos[i], theirs.reset_infos[i], f"reset_infos[{i}]")
    rng = np.random.default_rng(0)
    dones_seen = 0
    for k in range(steps):
        actions = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        obs, rewards, dones, infos = ours.step(actions)
        obs_t, rewards_t, dones_t, infos_t = theirs.step(actions)
        assert_same(obs, obs_t, f"step {k} obs")
        assert_same(rewards, rewards_t, f"step {k} rewards")
        assert_same(dones, dones_t, f"step {k} dones")
        for i in range(n):
            infos_t[i].pop("episode", None)  # Monitor's (wall-clock time inside); VecMonitor adds ours
            assert_same(infos[i], infos_t[i], f"step {k} infos[{i}]")
            assert_same(ours.reset_infos[i], theirs.reset_infos[i], f"step {k} reset_infos[{i}]")
        dones_seen += int(dones.sum())
    assert dones_seen >= n


def test_the_sb3_adapter_honours_per_env_reset_options():
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=2, seed=0, monitor=False)
    starts = [[1.0, 0.5, 0.2], [-2.0, 1.0, -1.0]]
    venv.set_options([{"start_pose": starts[0]}, {"start_pose": starts[1]}])
    venv.reset()
    for i in range(2):
        np.testing.assert_array_equal(venv.reset_infos[i]["start_pose"], starts[i])
        np.testing.assert_array_equal(venv.reset_infos[i]["true_pose"], starts[i])


def test_a_vector_env_whose_arguments_were_refused_is_collected_without_an_error():
    # Gymnasium's VectorEnv.__del__ closes the env, also one whose __init__ raised half way
    import gc
    import sys

    from cfr_gym.tasks.parking.env import CFRParkingVectorEnv

    unraisable = []
    previous, sys.unraisablehook = sys.unraisablehook, unraisable.append
    try:
        with pytest.raises(TypeError, match="colour"):
            CFRParkingVectorEnv(num_envs=2, colour="red")
        envs = CFRParkingVectorEnv.__new__(CFRParkingVectorEnv)  # an env whose __init__ never ran
        envs.close()
        del envs
        gc.collect()
    finally:
        sys.unraisablehook = previous
    assert unraisable == []
