"""Training, safe shipped files, rl-baselines3-zoo, and the shipped agents."""

import json
import shutil
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
import yaml

import cfr_gym  # noqa: F401

pytest.importorskip("stable_baselines3")

from cfr_gym.agents.safe_io import export_policy, load_policy
from cfr_gym.agents.train import load_config, train
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.array_policy import policy_digest, shipped_families, shipped_policies
from cfr_gym.tasks import current_env_id


@pytest.mark.parametrize(
    ("algo", "env_id"), [("ppo", "CFRParking-v1"), ("sac", "CFRPathFollow-v1"), ("td3", "CFRParking-v1")]
)
def test_a_tiny_training_run_writes_one_complete_run_folder(tmp_path, algo, env_id):
    run = train(env_id, algo, timesteps=600, seed=1, out_dir=tmp_path, eval_every=300, eval_episodes=2,
                progress_bar=False)  # fmt: skip
    for name in ("model.zip", "config.yml", "evaluations.npz", "policy/manifest.json", "policy/policy.npz"):
        assert (run / name).is_file(), name
    assert (run / "vecnormalize.pkl").is_file() == load_config(env_id, algo).normalize
    policy = load_policy(run / "policy")
    env = gym.make(env_id)
    record = run_episode(env, policy, seed=0, max_steps=20)
    assert np.all(np.isfinite(record.actions))


def test_her_reaches_gradient_updates_and_the_goal_conditioned_policy_exports_and_evaluates(tmp_path, capsys):
    from stable_baselines3 import SAC

    from cfr_gym.cli import main
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    learning_starts = load_config("CFRParkingGoal-v1", "sac").algo_kwargs["learning_starts"]
    run = train("CFRParking-v1", "sac", her=True, timesteps=learning_starts + 100, out_dir=tmp_path,
                eval_every=10_000, eval_episodes=1, progress_bar=False)  # fmt: skip
    assert run.name.startswith("CFRParkingGoal-v1_sac")
    model = SAC.load(run / "model.zip", env=make_sb3_vec_env("CFRParkingGoal-v1", 1), device="cpu")
    assert model.num_timesteps > learning_starts
    assert model._n_updates > 0  # gradient steps were taken
    # the exported arrays take the Dict observation, flattened in SB3's order, and act as the model does
    policy = load_policy(run / "policy", gym.make("CFRParkingGoal-v1"))
    assert policy.observation_keys == list(model.observation_space.spaces)
    env = gym.make("CFRParkingGoal-v1")
    obs, _ = env.reset(seed=3)
    expected, _ = model.predict(obs, deterministic=True)
    np.testing.assert_allclose(policy.predict(obs)[0], expected, atol=1e-5)
    # cfr-gym evaluate runs it on the goal-conditioned env (the HER model is loaded with that env)
    assert main(["evaluate", "--policy", f"her={run / 'model.zip'}", "--env", "CFRParkingGoal-v1",
                 "--suite", "quick", "--workers", "1"]) == 0  # fmt: skip
    assert "| her | " in capsys.readouterr().out


def test_her_with_a_short_learning_start_is_raised_to_one_episode_per_env(capsys):
    from cfr_gym.agents.train import her_learning_starts

    config = load_config("CFRParkingGoal-v1", "sac")
    config.n_envs, config.algo_kwargs["learning_starts"] = 4, 2000
    assert her_learning_starts(config, 1200) == 4800
    assert "raised to 4800 (= 4 x 1200 steps)" in capsys.readouterr().err


def test_the_exported_arrays_reproduce_the_sb3_policy(tmp_path):
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    for algo in (PPO, SAC):
        venv = VecNormalize(DummyVecEnv([lambda: gym.make("CFRParking-v1")]))
        model = algo("MlpPolicy", venv, seed=0, device="cpu")
        venv.obs_rms.mean = np.linspace(-1, 1, 8)
        venv.obs_rms.var = np.linspace(0.5, 2.0, 8)
        folder = export_policy(model, venv, "CFRParking-v1", {}, tmp_path / algo.__name__, {})
        arrays = load_policy(folder)
        obs = np.random.default_rng(0).normal(size=(50, 8)).astype(np.float32)
        expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
        np.testing.assert_allclose(arrays.predict(obs)[0], expected, atol=1e-5)


@pytest.fixture
def shipped_copy(tmp_path):
    run = train("CFRParking-v1", "ppo", timesteps=300, out_dir=tmp_path, eval_every=10_000, eval_episodes=1,
                progress_bar=False)  # fmt: skip
    return run / "policy"


def test_a_tampered_weights_file_is_refused(shipped_copy):
    weights = shipped_copy / "policy.npz"
    data = bytearray(weights.read_bytes())
    data[len(data) // 2] ^= 0xFF
    weights.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="SHA-256 does not match the manifest"):
        load_policy(shipped_copy)


def test_a_truncated_weights_file_is_refused(shipped_copy):
    weights = shipped_copy / "policy.npz"
    weights.write_bytes(weights.read_bytes()[:100])
    with pytest.raises(ValueError, match="modified or truncated"):
        load_policy(shipped_copy)


def test_a_truncated_file_with_a_matching_hash_still_cannot_load(shipped_copy):

    weights = shipped_copy / "policy.npz"
    weights.write_bytes(weights.read_bytes()[:100])
    manifest = json.loads((shipped_copy / "manifest.json").read_text())
    manifest["sha256"] = policy_digest(manifest, weights)
    (shipped_copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="cannot be read"):
        load_policy(shipped_copy)


def test_a_policy_file_of_another_version_is_refused(shipped_copy):
    manifest = json.loads((shipped_copy / "manifest.json").read_text())
    manifest["format_version"] = 99
    (shipped_copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="version 99; this cfr-gym reads 'cfr-gym-policy' version 2"):
        load_policy(shipped_copy)


def test_a_pickle_inside_the_weights_is_never_unpickled(shipped_copy):

    weights = shipped_copy / "policy.npz"
    arrays = dict(np.load(weights))
    arrays["w0"] = np.array([object()], dtype=object)
    np.savez(weights, **arrays)
    manifest = json.loads((shipped_copy / "manifest.json").read_text())
    manifest["sha256"] = policy_digest(manifest, weights)
    (shipped_copy / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="cannot be read"):
        load_policy(shipped_copy)


def test_the_wrong_env_is_refused(shipped_copy):
    with pytest.raises(ValueError, match="policy expects 8 observations"):
        load_policy(shipped_copy, gym.make("CFRPathFollow-v1"))


def test_unknown_config_sections_and_algos_are_refused(tmp_path):
    with pytest.raises(ValueError, match=r"algo must be one of \('ppo', 'sac', 'td3', 'tqc'\)"):
        load_config("CFRParking-v1", "dqn")
    with pytest.raises(ValueError, match="has no section for 'CFRParkingX-v0'"):
        load_config("CFRParkingX-v0", "ppo")


def test_rl_zoo3_trains_on_cfr_gym_with_our_hyperparameters(tmp_path):
    pytest.importorskip("rl_zoo3")
    from cfr_gym.agents.train import HYPERPARAMS

    ours = yaml.safe_load((HYPERPARAMS / "ppo.yml").read_text())["CFRParking-v1"]
    command = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", "CFRParking-v1",
               "--gym-packages", "cfr_gym", "--log-folder", str(tmp_path), "--eval-freq", "-1",
               "--conf-file", str(HYPERPARAMS / "ppo.yml"), "--hyperparams", "n_steps:16", "batch_size:128",
               "n_epochs:1", "n_timesteps:512"]  # fmt: skip
    result = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    assert "Using 'default' hyperparameters" not in result.stdout + result.stderr
    (config_file,) = tmp_path.rglob("config.yml")
    saved = dict(yaml.unsafe_load(config_file.read_text()))  # the zoo writes its config as Python objects
    assert saved["normalize"] is True and ours["normalize"] is True
    assert saved["n_envs"] == ours["n_envs"] > 1  # the zoo honours our n_envs (its default is 1)
    assert saved["env_kwargs"] == ours["env_kwargs"]
    assert saved["gamma"] == ours["gamma"] and saved["policy_kwargs"] == ours["policy_kwargs"]
    assert list(tmp_path.rglob("vecnormalize.pkl")) and list(tmp_path.rglob("*.zip"))


@pytest.mark.parametrize("name", sorted(shipped_policies()))
def test_every_seed_of_each_shipped_agent_loads_and_runs_an_episode(name):
    family = shipped_families()[name]
    assert (family.folder / "MODEL_CARD.md").is_file()
    for folder in family.seeds.values():
        manifest = json.loads((folder / "manifest.json").read_text())
        # the manifest keeps the id it was trained on; the env is this release's id of that family
        env = gym.make(current_env_id(manifest["env"]), **manifest.get("env_kwargs", {}))
        record = run_episode(env, load_policy(folder, env), seed=0, max_steps=400)
        assert record.steps > 0 and np.all(np.isfinite(record.actions))


def test_there_is_a_shipped_policy_for_each_env():
    envs = {current_env_id(json.loads((f / "manifest.json").read_text())["env"]) for f in shipped_policies().values()}
    assert {"CFRParking-v1", "CFRPathFollow-v1"} <= envs


def test_copying_a_policy_folder_keeps_it_loadable(shipped_copy, tmp_path):
    copy = tmp_path / "copied"
    shutil.copytree(shipped_copy, copy)
    assert load_policy(copy).obs_dim == 8


@pytest.mark.xfail(
    strict=True,
    reason="trained on physics v2: on the loaded robot (v3) the default seed ends the (5 pi/4, 0) start "
    "2.51 cm from the goal after 60 s (it parks the other two); kept until the family is re-trained on v3",
)
def test_the_shipped_parking_policy_parks_from_thesis_starts():
    from cfr_gym.evaluation.thesis_report import polar_start

    folder = shipped_policies()["ppo_parking"]
    env = gym.make("CFRParking-v1")
    policy = load_policy(folder, env)
    for theta0, phi0 in ((np.pi / 4, 0.0), (5 * np.pi / 4, 0.0), (np.pi / 4, -np.pi / 2)):
        record = run_episode(env, policy, options={"start_pose": polar_start(3.0, theta0, phi0)})
        assert record.success, (theta0, phi0)
        assert record.info["position_error"][-1] <= 0.02


def tiny_config(tmp_path, algo, section):
    file = tmp_path / f"{algo}.yml"
    file.write_text(yaml.safe_dump({"CFRParking-v1": {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy",
                                                       "normalize": False, **section}}))  # fmt: skip
    return file


def test_ppo_rounds_the_timesteps_up_to_whole_rollouts_says_so_once_and_records_both(tmp_path, capsys):
    file = tiny_config(tmp_path, "ppo", {"n_steps": 16, "batch_size": 32, "n_epochs": 1, "learning_rate": 0.001})
    run = train("CFRParking-v1", "ppo", timesteps=40, config_file=file, out_dir=tmp_path / "runs",
                progress_bar=False)  # fmt: skip
    err = capsys.readouterr().err
    message = "training runs whole collections of n_steps x n_envs = 16 x 2 = 32 steps: 40 steps requested, 64 will run"
    assert err.count("whole collections") == 1 and message in err
    summary = json.loads((run / "summary.json").read_text())
    assert summary["timesteps_requested"] == 40 and summary["timesteps"] == 64
    resolved = yaml.safe_load((run / "config.yml").read_text())
    assert (resolved["n_timesteps"], resolved["timesteps_planned"], resolved["timesteps_done"]) == (40, 64, 64)
    manifest = json.loads((run / "policy" / "manifest.json").read_text())
    assert manifest["training"]["timesteps_planned"] == 64


def test_timesteps_that_are_whole_collections_run_as_asked_without_a_word(tmp_path, capsys):
    file = tiny_config(tmp_path, "td3", {"learning_starts": 4, "train_freq": 1, "buffer_size": 1000})
    run = train("CFRParking-v1", "td3", timesteps=8, config_file=file, out_dir=tmp_path / "runs", progress_bar=False)
    assert "whole collections" not in capsys.readouterr().err  # 8 steps are 4 collections of 1 step x 2 envs
    summary = json.loads((run / "summary.json").read_text())
    assert summary | {"wall_seconds": 0, "cpu_seconds": 0, "evaluation_cpu_seconds": []} == {
        "wall_seconds": 0, "cpu_seconds": 0, "timesteps_requested": 8, "timesteps": 8, "evaluation_cpu_seconds": [],
    }  # fmt: skip


def test_the_run_config_stores_numbers_as_numbers_and_other_objects_as_their_repr(tmp_path):
    policy_kwargs = "dict(net_arch=[8, 8], log_std_init=-1.5, activation_fn=nn.Tanh)"
    file = tiny_config(tmp_path, "ppo", {"n_steps": 32, "batch_size": 64, "n_epochs": 1, "learning_rate": "lin_0.001",
                                         "gamma": 0.99, "policy_kwargs": policy_kwargs})  # fmt: skip
    run = train("CFRParking-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", progress_bar=False)
    for algo_kwargs in (
        yaml.safe_load((run / "config.yml").read_text())["algo_kwargs"],
        json.loads((run / "policy" / "manifest.json").read_text())["training"]["algo_kwargs"],
    ):
        assert algo_kwargs["n_steps"] == 32 and algo_kwargs["gamma"] == 0.99
        assert algo_kwargs["learning_rate"] == "LinearSchedule(initial=0.001)"
        assert algo_kwargs["policy_kwargs"]["net_arch"] == [8, 8]
        assert algo_kwargs["policy_kwargs"]["log_std_init"] == -1.5
        assert "Tanh" in algo_kwargs["policy_kwargs"]["activation_fn"]


def test_the_published_log_std_init_is_read_from_either_record_of_policy_kwargs():
    from cfr_gym.agents.publish import _training_log_std_init

    as_mapping = {"training": {"algo_kwargs": {"policy_kwargs": {"net_arch": [256, 256], "log_std_init": -1.0}}}}
    as_repr = {"training": {"algo_kwargs": {"policy_kwargs": "{'net_arch': [256, 256], 'log_std_init': -2.3}"}}}
    assert _training_log_std_init(as_mapping) == -1.0
    assert _training_log_std_init(as_repr) == -2.3
    assert _training_log_std_init({"training": {}}) == 0.0
