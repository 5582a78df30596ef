"""The RL clients users bring, run against cfr-gym as they come from the registry.

TorchRL (``GymEnv`` with ``num_envs`` and ``GymWrapper`` around the native vector env, checked by
its own ``check_env_specs``), Gymnasium's utilities (``NumpyToTorch``, ``check_environments_match``,
vector ``RecordVideo``), CleanRL's wrapper stack from ``ppo_continuous_action.py`` and an SB3
callback that reads the reward terms from the infos.
"""

import multiprocessing
from contextlib import contextmanager

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import cfr_gym  # noqa: F401
from cfr_gym.tasks import all_env_ids

ENV_IDS = list(all_env_ids())  # every registered id: a new task gets these checks with no edit here
N = 4


def first_reward_term(env_id):
    """The info key of the env's first reward term (every task names its own terms)."""
    return next(key for key in gym.make(env_id).reset(seed=0)[1] if key.startswith("reward/"))


def native(env_id, n=N, **kwargs):
    return gym.make_vec(env_id, n, vectorization_mode="vector_entry_point", **kwargs)


@pytest.fixture(scope="module", autouse=True)
def compiled_kernels():
    """Compile every id's kernels once in this process, so forked workers start at once."""
    for env_id in ENV_IDS:
        env = gym.make(env_id)
        env.reset(seed=0)
        env.step(env.action_space.sample())


@contextmanager
def forked_workers():
    """TorchRL sets the start method to "spawn" at import (for CUDA); on the CPU, fork starts the
    workers of ``GymEnv(id, num_envs=...)`` without re-importing and recompiling in each of them."""
    previous = multiprocessing.get_start_method(allow_none=True)
    multiprocessing.set_start_method("fork", force=True)
    try:
        yield
    finally:
        multiprocessing.set_start_method(previous, force=True)


# ------------------------------------------------------------------------------ TorchRL
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_torchrl_gym_env_with_num_envs_passes_check_env_specs(env_id):
    pytest.importorskip("torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.utils import check_env_specs

    with forked_workers():
        env = GymEnv(env_id, num_envs=N)
        try:
            check_env_specs(env, seed=0)
            rollout = env.rollout(5, break_when_any_done=False)
            assert rollout["next", first_reward_term(env_id)].shape[:2] == (N, 5)
        finally:
            env.close()


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.DISABLED], ids=lambda m: m.name)
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_torchrl_gym_wrapper_takes_the_native_vector_env(env_id, mode):
    pytest.importorskip("torchrl")
    from torchrl.envs import GymWrapper
    from torchrl.envs.utils import check_env_specs

    env = GymWrapper(native(env_id, autoreset_mode=mode, max_episode_steps=8))
    assert env.batch_size == (N,)
    check_env_specs(env, seed=0)
    if env_id == "CFRParkingGoal-v1" and mode == AutoresetMode.SAME_STEP:
        # TorchRL 0.15's terminal-observation reader cannot read a Dict final_obs ("iteration over a
        # 0-d tensordict"), from Gymnasium's own SyncVectorEnv alike; DISABLED (TorchRL's preferred
        # mode) runs through episode ends below
        return
    rollout = env.rollout(20, break_when_any_done=False)  # through episode ends and resets
    assert rollout["next", "done"].sum() >= N


def test_torchrl_refusal_of_next_step_autoreset_is_the_only_obstacle():
    pytest.importorskip("torchrl")
    from torchrl.envs import GymWrapper

    with pytest.raises(RuntimeError, match="auto-reset mode must be one of SAME_STEP or DISABLED"):
        GymWrapper(native("CFRParking-v1"))


# ------------------------------------------------------------------- Gymnasium utilities
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_numpy_to_torch_converts_single_and_vector_envs(env_id):
    torch = pytest.importorskip("torch")
    from gymnasium.wrappers import NumpyToTorch
    from gymnasium.wrappers.vector import NumpyToTorch as VectorNumpyToTorch

    single = NumpyToTorch(gym.make(env_id))
    _, info = single.reset(seed=0)
    *_, info = single.step(torch.zeros(single.action_space.shape))
    term = first_reward_term(env_id)
    assert isinstance(info[term], torch.Tensor) and isinstance(info["true_pose"], torch.Tensor)
    vector = VectorNumpyToTorch(native(env_id, max_episode_steps=3))
    vector.reset(seed=0)
    for _ in range(4):  # through a NEXT_STEP autoreset
        *_, info = vector.step(torch.zeros(vector.action_space.shape))
    assert info["true_pose"].shape == (N, 3) and info["is_success"].dtype == torch.bool


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_two_envs_made_alike_match_in_gymnasiums_check_environments_match(env_id):
    from gymnasium.utils.env_match import check_environments_match

    kwargs = {"path": "random"} if env_id == "CFRPathFollow-v1" else {}
    check_environments_match(gym.make(env_id, **kwargs), gym.make(env_id, **kwargs), num_steps=50, seed=3)


def test_check_environments_match_notices_a_different_env():
    from gymnasium.utils.env_match import check_environments_match

    with pytest.raises(AssertionError):
        check_environments_match(gym.make("CFRPathFollow-v1", path="sine"), gym.make("CFRPathFollow-v1"), 20, seed=3)


def test_vector_record_video_records_the_native_env(tmp_path):
    pytest.importorskip("moviepy", reason="vector RecordVideo writes its videos with moviepy")
    import gymnasium.wrappers.vector as vector_wrappers

    if not hasattr(vector_wrappers, "RecordVideo"):  # the lowest Gymnasium cfr-gym allows (1.1) has none
        pytest.skip(f"gymnasium {gym.__version__} has no vector RecordVideo")
    RecordVideo = vector_wrappers.RecordVideo

    envs = RecordVideo(
        native("CFRPathFollow-v1", 2, render_mode="rgb_array", max_episode_steps=6),
        video_folder=str(tmp_path / "videos"),
        episode_trigger=lambda episode: episode == 0,
        video_length=10,
    )
    envs.reset(seed=0)
    for _ in range(12):
        envs.step(np.zeros((2, 2), dtype=np.float32))
    envs.close()
    videos = list((tmp_path / "videos").glob("*.mp4"))
    assert len(videos) == 1 and videos[0].stat().st_size > 1000


def test_the_native_vector_env_draws_what_sync_mode_draws():
    pytest.importorskip("pygame")
    kwargs = {"render_mode": "rgb_array", "max_episode_steps": 3}
    ours = native("CFRParking-v1", 2, **kwargs)
    sync = gym.make_vec("CFRParking-v1", 2, vectorization_mode="sync", **kwargs)
    for envs in (ours, sync):
        with pytest.raises(gym.error.ResetNeeded):
            envs.render()
        envs.reset(seed=5)
    for step in range(5):  # across an autoreset (the trail restarts)
        frames, sync_frames = ours.render(), sync.render()
        assert len(frames) == 2 and frames[0].dtype == np.uint8
        for a, b in zip(frames, sync_frames, strict=True):
            np.testing.assert_array_equal(a, b, err_msg=f"step {step}")
        action = np.full((2, 2), 0.8, dtype=np.float32)
        ours.step(action)
        sync.step(action)


# ---------------------------------------------------------------------------------- CleanRL
def _cleanrl_env(env_id, gamma, max_episode_steps):
    """``make_env`` of CleanRL's ppo_continuous_action.py, verbatim but for the id and its time limit."""

    def thunk():
        env = gym.make(env_id, max_episode_steps=max_episode_steps)
        env = gym.wrappers.FlattenObservation(env)
        env = gym.wrappers.RecordEpisodeStatistics(env)
        env = gym.wrappers.ClipAction(env)
        env = gym.wrappers.NormalizeObservation(env)
        env = gym.wrappers.TransformObservation(env, lambda obs: np.clip(obs, -10, 10), env.observation_space)
        env = gym.wrappers.NormalizeReward(env, gamma=gamma)
        env = gym.wrappers.TransformReward(env, lambda reward: np.clip(reward, -10, 10))
        return env

    return thunk


def _cleanrl_stack_over(envs, gamma):
    """The same stack from ``gymnasium.wrappers.vector`` over a vector env."""
    from gymnasium.wrappers import vector as vw

    envs = vw.FlattenObservation(envs)
    envs = vw.RecordEpisodeStatistics(envs)
    envs = vw.ClipAction(envs)
    envs = vw.NormalizeObservation(envs)
    envs = vw.TransformObservation(envs, lambda obs: np.clip(obs, -10, 10), envs.observation_space)
    envs = vw.NormalizeReward(envs, gamma=gamma)
    return vw.TransformReward(envs, lambda reward: np.clip(reward, -10, 10))


def _episode_returns(envs, actions, seed):
    returns = [[] for _ in range(envs.num_envs)]
    envs.reset(seed=seed)
    for action in actions:
        *_, info = envs.step(action)
        if "episode" in info:
            for i in np.flatnonzero(info["_episode"]):
                returns[i].append((float(info["episode"]["r"][i]), int(info["episode"]["l"][i])))
    return returns


@pytest.mark.parametrize("env_id", ["CFRParking-v1", "CFRPathFollow-v1"])
def test_cleanrls_wrapper_stack_on_the_native_env_gives_sync_modes_episode_returns(env_id):
    n, gamma, limit = 4, 0.99, 15
    gaussian = np.random.default_rng(0).normal(0.0, 1.5, (70, n, 2)).astype(np.float32)  # often outside [-1, 1]
    cleanrl = gym.vector.SyncVectorEnv([_cleanrl_env(env_id, gamma, limit) for _ in range(n)])
    ours = _cleanrl_stack_over(native(env_id, n, max_episode_steps=limit), gamma)
    expected, got = _episode_returns(cleanrl, gaussian, 11), _episode_returns(ours, gaussian, 11)
    assert sum(len(r) for r in got) >= 3 * n
    assert got == expected


# -------------------------------------------------------------------------------- SB3
def test_an_sb3_callback_reads_the_reward_terms_from_the_adapters_infos():
    sb3 = pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.callbacks import BaseCallback

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    class RewardTermLogger(BaseCallback):
        def __init__(self):
            super().__init__()
            self.sums, self.progress = [], []

        def _on_step(self) -> bool:
            for info, reward in zip(self.locals["infos"], self.locals["rewards"], strict=True):
                terms = {k: v for k, v in info.items() if k.startswith("reward/")}
                self.sums.append((sum(terms.values()), float(reward)))
                self.progress.append(float(info["reward/progress"]))
            return True

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=4, seed=0, max_episode_steps=10)
    logger = RewardTermLogger()
    sb3.PPO("MlpPolicy", venv, n_steps=16, batch_size=32, n_epochs=1, seed=0).learn(64, callback=logger)
    assert len(logger.sums) == 64
    terms, rewards = np.array(logger.sums).T
    np.testing.assert_allclose(terms, rewards, rtol=1e-6, atol=1e-6)  # the terms add up to the reward (float32)
    assert np.any(np.array(logger.progress) != 0.0)


def test_an_action_outside_the_box_names_the_standard_fix():
    env = gym.make("CFRParking-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"action\[0\] .* got 1\.5; .*gymnasium\.wrappers\.ClipAction"):
        env.step(np.array([1.5, 0.0], dtype=np.float32))
    with pytest.raises(ValueError, match=r"got nan$"):  # clipping cannot mend a NaN: no advice
        env.step(np.array([np.nan, 0.0], dtype=np.float32))
    gym.wrappers.ClipAction(env).step(np.array([1.5, 0.0], dtype=np.float32))  # the fix works


# ------------------------------------------------------------------------------ SB3's env checker
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_sb3s_check_env_passes_on_each_env_as_docs_clients_says(env_id):
    """The plain envs pass wrapped as ``gym.make`` returns them; the goal env is checked unwrapped,
    since SB3's checker calls ``compute_reward`` on the wrapper, which Gymnasium 1.x does not forward."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    if env_id == "CFRParkingGoal-v1":
        with pytest.raises(AttributeError, match="compute_reward"):
            check_env(env)
        env = env.unwrapped
    check_env(env)
