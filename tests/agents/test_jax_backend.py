"""`cfr-gym train --jax`: SBX (SB3's API on JAX) trains the off-policy algorithms, exported as any policy folder."""

import json

import gymnasium as gym
import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")
pytest.importorskip("sbx")

import cfr_gym  # noqa: F401
from cfr_gym.agents.train import train
from cfr_gym.evaluation.array_policy import load_policy

#: a few hundred steps of a small network: the wiring, not the learning
SECTION = {"n_envs": 1, "n_timesteps": 300, "policy": "MlpPolicy", "normalize": False, "learning_starts": 100,
           "batch_size": 32, "train_freq": 4, "gradient_steps": 4, "buffer_size": 10_000,
           "policy_kwargs": "dict(net_arch=[16, 16])", "env_kwargs": {"max_episode_steps": 50}}  # fmt: skip
HER_SECTION = {**SECTION, "policy": "MultiInputPolicy", "replay_buffer_class": "HerReplayBuffer",
               "replay_buffer_kwargs": "dict(n_sampled_goal=2, goal_selection_strategy='future')"}  # fmt: skip


def jax_run(tmp_path, algo, env_id="CFRParking-v1", section=SECTION, **options):
    config = tmp_path / f"{algo}.yml"
    config.write_text(yaml.safe_dump({env_id: section}))
    return train("CFRParking-v1", algo, config_file=config, out_dir=tmp_path / "runs", eval_every=200,
                 eval_episodes=1, progress_bar=False, jax=True, **options)  # fmt: skip


def sbx_model(run, algo, env):
    import sbx

    return getattr(sbx, algo.upper()).load(str(run / "model.zip"), env=env)  # our own file, written by the test


def assert_folder_acts_as_the_model(run, algo, env_id):
    env = gym.make(env_id)
    policy = load_policy(run / "policy", env)
    model = sbx_model(run, algo, env)
    obs, _ = env.reset(seed=3)
    for _ in range(20):
        ours, _ = policy.predict(obs, deterministic=True)
        theirs, _ = model.predict(obs, deterministic=True)
        np.testing.assert_allclose(ours, theirs, rtol=0, atol=1e-5)  # float64 arrays against float32 JAX
        obs, *_ = env.step(theirs)


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc"])
def test_an_sbx_run_exports_a_policy_folder_that_acts_as_the_jax_model(tmp_path, algo):
    run = jax_run(tmp_path, algo)
    manifest = json.loads((run / "policy" / "manifest.json").read_text())
    assert manifest["algo"] == algo and manifest["squash"] == "tanh" and manifest["activation"] == "relu"
    assert yaml.safe_load((run / "config.yml").read_text())["library"] == "sbx"
    assert_folder_acts_as_the_model(run, algo, "CFRParking-v1")


def test_sbx_sac_with_her_and_the_curriculum_trains_on_the_goal_form(tmp_path):
    run = jax_run(tmp_path, "sac", "CFRParkingGoal-v1", HER_SECTION, her=True, curriculum=True)
    manifest = json.loads((run / "policy" / "manifest.json").read_text())
    assert manifest["env"] == "CFRParkingGoal-v1"
    assert manifest["observation_keys"] == ["achieved_goal", "desired_goal", "observation"]
    assert yaml.safe_load((run / "config.yml").read_text())["curriculum"]["history"][0]["stage"] == 0
    assert_folder_acts_as_the_model(run, "sac", "CFRParkingGoal-v1")


@pytest.mark.parametrize(
    ("algo", "options", "message"),
    [
        ("ppo", {}, "--jax trains SBX's off-policy algorithms ['sac', 'td3', 'tqc'], got 'ppo'"),
        ("sac", {"init_from": "ppo_parking"}, "--init-from starts from torch weights: it does not combine with --jax"),
        ("sac", {"residual": "indiveri"}, "--residual starts from torch weights"),
    ],
)
def test_what_an_sbx_run_cannot_do_is_refused_before_anything_is_built(tmp_path, algo, options, message):
    with pytest.raises(ValueError) as err:
        train("CFRParking-v1", algo, out_dir=tmp_path / "runs", progress_bar=False, jax=True, **options)
    assert message in str(err.value)
    assert not (tmp_path / "runs").exists()


def test_the_command_line_refuses_jax_ppo_in_one_line(tmp_path, capsys):
    from cfr_gym.cli import main

    code = main(["train", "--jax", "--out", str(tmp_path / "runs")])  # the default algo is PPO
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--jax trains SBX's off-policy algorithms" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()
