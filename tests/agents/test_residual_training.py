"""A residual agent end to end: `cfr-gym train --residual`, its policy folder as the whole controller."""

import json

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import yaml

import cfr_gym  # noqa: F401
from cfr_gym.agents.residual import ResidualPolicyWrapper
from cfr_gym.agents.train import train
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.array_policy import load_policy
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.residual_policy import ResidualPolicy

SECTION = {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy", "normalize": True, "n_steps": 32,
           "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8, 8])",
           "env_kwargs": {"max_episode_steps": 40}}  # fmt: skip


@pytest.fixture(scope="module")
def residual_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("residual")
    config = folder / "tiny.yml"
    config.write_text(yaml.safe_dump({"CFRParking-v1": SECTION}))
    return train("CFRParking-v1", "ppo", config_file=config, out_dir=folder / "runs", residual="indiveri",
                 residual_scale=0.2, cost_budget=1.0, eval_every=32, eval_episodes=1,
                 progress_bar=False)  # fmt: skip


def test_a_residual_run_records_its_law_scale_and_constraint(residual_run):
    manifest = json.loads((residual_run / "policy" / "manifest.json").read_text())
    assert manifest["residual"] == {"base": "indiveri", "scale": 0.2, "observe_base_action": True}
    config = yaml.safe_load((residual_run / "config.yml").read_text())
    assert config["residual"] == manifest["residual"]
    assert config["cost_constraint"]["budget"] == 1.0 and config["cost_constraint"]["multiplier"] >= 0.0
    assert config["cost_constraint"]["per"] == "episode"
    assert len(np.load(residual_run / "evaluations.npz")["timesteps"]) >= 1  # evaluated through the same wrappers


def test_its_policy_folder_acts_as_the_wrapper_does_step_for_step(residual_run):
    env = gym.make("CFRParking-v1", max_episode_steps=40)
    policy = load_policy(residual_run / "policy", env)
    assert isinstance(policy, ResidualPolicy)
    actor = policy.actor  # the learned correction alone, fed the wrapper's observation
    wrapped = ResidualPolicyWrapper(gym.make("CFRParking-v1", max_episode_steps=40), base="indiveri", scale=0.2)
    through_wrapper = run_episode(wrapped, actor, seed=5)
    plain = run_episode(env, policy, seed=5)
    np.testing.assert_array_equal(plain.info["true_pose"], through_wrapper.info["true_pose"])


def test_a_zero_correction_is_the_base_law_bit_for_bit():
    class Zero:
        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            return np.zeros(2, dtype=np.float32), state

    env = gym.make("CFRParking-v1", max_episode_steps=200)
    residual = run_episode(env, ResidualPolicy(env, Zero(), "indiveri", 0.3, True), seed=2)
    from cfr_gym.baselines import POLICIES

    reference = gym.make("CFRParking-v1", max_episode_steps=200)
    law = run_episode(reference, POLICIES["indiveri"](reference), seed=2)
    np.testing.assert_array_equal(residual.actions, law.actions)


def test_a_faded_run_records_its_fade_and_its_folder_acts_as_the_faded_wrapper(tmp_path):
    config = tmp_path / "tiny.yml"
    config.write_text(yaml.safe_dump({"CFRParking-v1": SECTION}))
    run = train("CFRParking-v1", "ppo", config_file=config, out_dir=tmp_path / "runs", residual="indiveri",
                residual_scale=0.5, residual_fade=0.4, eval_every=64, eval_episodes=1, progress_bar=False)  # fmt: skip
    manifest = json.loads((run / "policy" / "manifest.json").read_text())
    assert manifest["residual"] == {"base": "indiveri", "scale": 0.5, "observe_base_action": True,
                                    "fade_distance": 0.4}  # fmt: skip
    env = gym.make("CFRParking-v1", max_episode_steps=40)
    policy = load_policy(run / "policy", env)
    assert policy.fade.fade_distance == 0.4
    wrapped = ResidualPolicyWrapper(gym.make("CFRParking-v1", max_episode_steps=40), base="indiveri", scale=0.5,
                                    fade_distance=0.4)  # fmt: skip
    start = {"start_pose": [0.5, 0.2, 0.3]}  # inside and out of the fade as the law drives in
    through_wrapper = run_episode(wrapped, policy.actor, seed=5, options=start)
    plain = run_episode(env, policy, seed=5, options=start)
    np.testing.assert_array_equal(plain.info["true_pose"], through_wrapper.info["true_pose"])


def test_the_benchmark_takes_the_folder_as_label_equals_path(residual_run):
    (spec,) = parse_policies(f"res={residual_run / 'policy'}", [])
    assert spec.kind == "folder" and spec.tasks == ("parking",)
    env = gym.make("CFRParking-v1", max_episode_steps=20)
    episode = run_episode(env, spec.build(env), seed=0)
    assert episode.actions.shape == (20, 2)


def test_a_residual_record_that_was_edited_is_refused(residual_run, tmp_path):
    import shutil

    folder = tmp_path / "edited"
    shutil.copytree(residual_run / "policy", folder)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["residual"]["scale"] = 2.0  # a larger correction: other actions, same weights
    (folder / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match="SHA-256 does not match the manifest"):
        load_policy(folder, gym.make("CFRParking-v1"))


def test_a_residual_folder_needs_an_env_of_its_task(residual_run):
    with pytest.raises(ValueError, match="a residual policy needs the env it acts in"):
        load_policy(residual_run / "policy")


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--residual-scale", "0.2"], "--residual-scale scales the correction of --residual BASE: give --residual too"),
        (["--cost-learning-rate", "0.1"], "--cost-learning-rate is the dual step of --cost-budget: give --cost-budget"),
        (["--residual-scale", "0"], "argument --residual-scale: must be > 0.0, got 0"),
        (
            ["--residual-fade", "0.3"],
            "--residual-fade fades the correction of --residual BASE near the goal: give --residual too",
        ),
        (["--residual", "indiveri", "--residual-fade", "9"], "fade_distance must be a number in (0, 5] m or None"),
        (["--cost-budget", "-1"], "argument --cost-budget: must be >= 0.0, got -1"),
        (["--cost-per", "step"], "--cost-per says what the budget of --cost-budget is per: give --cost-budget too"),
        (["--cost-budget", "3", "--cost-per", "step"], "a per-step cost budget is a fraction of the steps in [0, 1]"),
    ],
)
def test_residual_and_cost_options_are_refused_in_one_line_before_anything_runs(tmp_path, capsys, argv, message):
    from cfr_gym.cli import main

    try:
        code = main(["train", "--out", str(tmp_path / "runs"), *argv])
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2 and message in err and len(err.splitlines()) == 1
    assert not (tmp_path / "runs").exists()
