"""`cfr-gym train --jax`: SBX (SB3's API on JAX) trains the off-policy algorithms, exported as any policy folder.

The runs go in a subprocess each: JAX starts threads, and a test process that has imported it
would fork the later tests' workers beside them (Python warns that this can deadlock).
"""

import importlib.util
import json
import subprocess
import sys
import textwrap

import pytest
import yaml

pytest.importorskip("stable_baselines3")
if importlib.util.find_spec("sbx") is None:
    pytest.skip('SBX is not installed (pip install "cfr-gym[jax]")', allow_module_level=True)

from cfr_gym.agents.train import train

#: a few hundred steps of a small network: the wiring, not the learning
SECTION = {"n_envs": 1, "n_timesteps": 300, "policy": "MlpPolicy", "normalize": False, "learning_starts": 100,
           "batch_size": 32, "train_freq": 4, "gradient_steps": 4, "buffer_size": 10_000,
           "policy_kwargs": "dict(net_arch=[16, 16])", "env_kwargs": {"max_episode_steps": 50}}  # fmt: skip
HER_SECTION = {**SECTION, "policy": "MultiInputPolicy", "replay_buffer_class": "HerReplayBuffer",
               "replay_buffer_kwargs": "dict(n_sampled_goal=2, goal_selection_strategy='future')"}  # fmt: skip

#: train on SBX, then drive the env with the JAX model and compare the exported folder's action at each step
RUN_AND_COMPARE = textwrap.dedent("""
    import json, sys
    from pathlib import Path
    import gymnasium as gym, numpy as np, sbx
    from cfr_gym.agents.train import train
    from cfr_gym.evaluation.array_policy import load_policy

    folder, algo, env_id, her = Path(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4] == "her"
    run = train("CFRParking-v1", algo, config_file=folder / "config.yml", out_dir=folder / "runs", eval_every=200,
                eval_episodes=1, progress_bar=False, jax=True, her=her, curriculum=True if her else None)
    env = gym.make(env_id)
    policy = load_policy(run / "policy", env)
    model = getattr(sbx, algo.upper()).load(str(run / "model.zip"), env=env)  # the file this script just wrote
    obs, _ = env.reset(seed=3)
    difference = 0.0
    for _ in range(20):
        ours, _ = policy.predict(obs, deterministic=True)
        theirs, _ = model.predict(obs, deterministic=True)
        difference = max(difference, float(np.max(np.abs(np.asarray(ours) - np.asarray(theirs)))))
        obs, *_ = env.step(theirs)
    print(json.dumps({"run": str(run), "difference": difference}))
""")


def jax_run(tmp_path, algo, env_id="CFRParking-v1", section=SECTION, her=False):
    (tmp_path / "config.yml").write_text(yaml.safe_dump({env_id: section}))
    argv = [sys.executable, "-c", RUN_AND_COMPARE, str(tmp_path), algo, env_id, "her" if her else "-"]
    done = subprocess.run(argv, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout.strip().splitlines()[-1])
    return result["run"], result["difference"]


@pytest.mark.parametrize("algo", ["sac", "td3", "tqc"])
def test_an_sbx_run_exports_a_policy_folder_that_acts_as_the_jax_model(tmp_path, algo):
    run, difference = jax_run(tmp_path, algo)
    assert difference <= 1e-5  # float64 arrays against float32 JAX, step for step along the model's own run
    manifest = json.loads((tmp_path / run / "policy" / "manifest.json").read_text())
    assert manifest["algo"] == algo and manifest["squash"] == "tanh" and manifest["activation"] == "relu"
    assert yaml.safe_load((tmp_path / run / "config.yml").read_text())["library"] == "sbx"


def test_sbx_sac_with_her_and_the_curriculum_trains_on_the_goal_form(tmp_path):
    run, difference = jax_run(tmp_path, "sac", "CFRParkingGoal-v1", HER_SECTION, her=True)
    assert difference <= 1e-5
    manifest = json.loads((tmp_path / run / "policy" / "manifest.json").read_text())
    assert manifest["env"] == "CFRParkingGoal-v1"
    assert manifest["observation_keys"] == ["achieved_goal", "desired_goal", "observation"]
    assert yaml.safe_load((tmp_path / run / "config.yml").read_text())["curriculum"]["history"][0]["stage"] == 0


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
