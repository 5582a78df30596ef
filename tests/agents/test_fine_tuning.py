"""Starting a run from a shipped policy (``--init-from``), from a cloned reference policy, and the robustness table."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

import gymnasium as gym

import cfr_gym  # noqa: F401
from cfr_gym.agents.imitate import clone
from cfr_gym.agents.train import _make_model, load_config
from cfr_gym.agents.warm_start import actor_layers, critic_warmup, warm_start
from cfr_gym.envs.sb3 import make_sb3_vec_env
from cfr_gym.evaluation.array_policy import load_policy, shipped_policies
from cfr_gym.evaluation.robustness import CONDITIONS, robustness_scenarios, robustness_table


def _model_for(env_id, n_envs=2, **overrides):
    from stable_baselines3.common.vec_env import VecNormalize

    config = load_config(env_id, "ppo", "ppo_finetune.yml")  # the shipped agents' 256-256 actor
    config.algo_kwargs.update(n_steps=64, batch_size=64, n_epochs=1)
    config.algo_kwargs.update(overrides)
    venv = VecNormalize(make_sb3_vec_env(env_id, n_envs, seed=0, **config.env_kwargs), norm_reward=False)
    return _make_model(config, venv, 0, None), venv


def _deterministic_actions(model, normalizer, obs):
    action, _ = model.predict(normalizer.normalize_obs(obs), deterministic=True)
    return action


def test_a_warm_started_model_acts_as_the_shipped_policy_it_starts_from():
    folder = shipped_policies()["ppo_parking"]
    model, venv = _model_for("CFRParking-v1")
    copied = warm_start(model, venv, folder, "CFRParking-v1")
    assert copied["sha256"] == load_policy(folder).manifest["sha256"]
    env = gym.make("CFRParking-v1")
    shipped = load_policy(folder, env)
    obs = np.stack([env.reset(seed=s)[0] for s in range(8)])
    expected, _ = shipped.predict(obs, deterministic=True)
    np.testing.assert_allclose(_deterministic_actions(model, venv, obs), expected, atol=1e-5)


def test_warm_start_refuses_another_task_and_other_layer_shapes():
    path_model, path_venv = _model_for("CFRPathFollow-v1")
    with pytest.raises(ValueError, match="not on the task of"):
        warm_start(path_model, path_venv, shipped_policies()["ppo_parking"], "CFRPathFollow-v1")
    narrow, venv = _model_for("CFRParking-v1", policy_kwargs={"net_arch": [32, 32]})
    with pytest.raises(ValueError, match="actor layers"):
        warm_start(narrow, venv, shipped_policies()["ppo_parking"], "CFRParking-v1")


def test_during_the_critic_warmup_the_actor_is_frozen_and_the_critic_learns():
    import torch

    model, venv = _model_for("CFRParking-v1")
    warm_start(model, venv, shipped_policies()["ppo_parking"], "CFRParking-v1")
    actor_before = [p.detach().clone() for layer in actor_layers(model) for p in layer.parameters()]
    log_std_before = model.policy.log_std.detach().clone()
    critic_before = [p.detach().clone() for p in model.policy.value_net.parameters()]
    model.learn(256, callback=critic_warmup(10_000))
    actor_after = [p.detach() for layer in actor_layers(model) for p in layer.parameters()]
    assert all(torch.equal(a, b) for a, b in zip(actor_before, actor_after, strict=True))
    assert torch.equal(log_std_before, model.policy.log_std.detach())
    assert not all(
        torch.equal(a, p.detach()) for a, p in zip(critic_before, model.policy.value_net.parameters(), strict=True)
    )


def test_after_the_warmup_the_actor_trains_on_the_observation_scaling_it_started_with():
    import torch

    model, venv = _model_for("CFRParking-v1")
    warm_start(model, venv, shipped_policies()["ppo_parking"], "CFRParking-v1")
    shipped = load_policy(shipped_policies()["ppo_parking"])
    before = [p.detach().clone() for layer in actor_layers(model) for p in layer.parameters()]
    model.learn(256, callback=critic_warmup(128))  # frozen for the first rollout only
    after = [p.detach() for layer in actor_layers(model) for p in layer.parameters()]
    assert not all(torch.equal(a, b) for a, b in zip(before, after, strict=True))
    np.testing.assert_array_equal(venv.obs_rms.mean, shipped.obs_mean)  # the statistics did not drift
    np.testing.assert_array_equal(venv.obs_rms.var, shipped.obs_var)


def test_a_cloned_teacher_is_a_forward_only_policy_folder_that_a_run_starts_from(tmp_path):
    config = tmp_path / "ppo.yml"
    config.write_text(
        "CFRParking-v1:\n  n_envs: 4\n  n_timesteps: 1000\n  policy: MlpPolicy\n  normalize: true\n"
        "  env_kwargs: {forward_only: true}\n  n_steps: 64\n  batch_size: 64\n"
        '  policy_kwargs: "dict(net_arch=[32, 32])"\n'
    )
    folder = clone("dubins_track", "CFRParking-v1", tmp_path / "bc", config, steps=2048, epochs=5)
    record = json.loads((folder / "imitation.json").read_text())
    assert record["steps"] == 2048 and record["teacher"] == "dubins_track"
    assert record["losses"][-1] < record["losses"][0]
    env = gym.make("CFRParking-v1", forward_only=True)
    policy = load_policy(folder, env)
    assert policy.action_space.low[0] == 0.0
    obs = np.stack([env.reset(seed=s)[0] for s in range(16)])
    action, _ = policy.predict(obs, deterministic=True)
    assert env.action_space.contains(action[0]) and np.all(action[:, 0] >= 0.0)
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = load_config("CFRParking-v1", "ppo", config)
    venv = VecNormalize(make_sb3_vec_env("CFRParking-v1", 2, seed=0, **cfg.env_kwargs), norm_reward=False)
    model = _make_model(cfg, venv, 0, None)
    assert warm_start(model, venv, folder, "CFRParking-v1")["env"] == "CFRParking-v1"


def test_cloning_refuses_a_teacher_that_is_not_a_reference_policy(tmp_path):
    with pytest.raises(ValueError, match="--teacher must be a reference policy"):
        clone("no_such_law", "CFRParking-v1", tmp_path / "bc", steps=64, epochs=1)


def test_robustness_scenarios_change_one_factor_per_condition():
    scenarios = robustness_scenarios("parking", 3, ["nominal", "mu 0.3", "odometry 1 %"])
    assert len(scenarios) == 9
    names = [s.name for s in scenarios]
    assert names[0].endswith("[nominal]") and names[-1].endswith("[odometry 1 %]")
    assert "randomisation" not in scenarios[0].env_kwargs
    assert scenarios[3].env_kwargs["randomisation"] == CONDITIONS["mu 0.3"]
    assert scenarios[8].env_kwargs["randomisation"] == {"odometry_noise": 0.01}
    assert {s.name.split(" [")[0] for s in scenarios[:3]} == {s.name.split(" [")[0] for s in scenarios[3:6]}


def test_robustness_refuses_an_unknown_condition_or_too_many_starts():
    with pytest.raises(ValueError, match="conditions must be among"):
        robustness_scenarios("parking", 2, ["mud"])
    with pytest.raises(ValueError, match="starts must be an integer in"):
        robustness_scenarios("parking", 10_000, ["nominal"])


def test_the_robustness_table_averages_each_policy_per_condition():
    episodes = [
        {
            "task": "parking",
            "policy": "a",
            "scenario": "s1 [nominal]",
            "metrics": {"success": 1.0, "time_to_success": 10},
        },
        {
            "task": "parking",
            "policy": "a",
            "scenario": "s2 [nominal]",
            "metrics": {"success": 0.0, "time_to_success": None},
        },
        {
            "task": "parking",
            "policy": "a",
            "scenario": "s1 [mu 0.3]",
            "metrics": {"success": 0.0, "time_to_success": None},
        },
        {
            "task": "parking",
            "policy": "a",
            "scenario": "s2 [mu 0.3]",
            "metrics": {"success": 0.0, "time_to_success": None},
        },
    ]
    table = robustness_table(episodes, "parking", ["nominal", "mu 0.3"])
    assert "| a | 0.50 | 10.0 | 0.00 | - |" in table
    assert "Means over 2 standard-suite parking scenarios per condition" in table


def test_learning_curves_are_read_from_the_runs_tensorboard_logs_and_plotted(tmp_path):
    pytest.importorskip("tensorboard")
    from torch.utils.tensorboard import SummaryWriter

    from cfr_gym.agents.curves import main, steps_to, success_curve

    run = tmp_path / "run"
    writer = SummaryWriter(str(run / "tb" / "TQC_1"))
    for step, value in [(1000, 0.0), (2000, 0.5), (3000, 0.95), (4000, 0.92)]:
        writer.add_scalar("rollout/success_rate", value, step)
    writer.close()
    steps, success = success_curve(run)
    assert steps.tolist() == [1000, 2000, 3000, 4000]
    assert steps_to(steps, success) == 3000 and steps_to(steps, success, 0.99) is None
    # an early spike (only the episodes that ended by succeeding had finished) does not count
    assert steps_to(np.array([1000, 2000, 3000]), np.array([1.0, 0.3, 0.95])) == 3000
    assert main([f"tqc={run}", "--out", str(tmp_path / "curves.png")]) == 0
    assert (tmp_path / "curves.png").stat().st_size > 0
    with pytest.raises(ValueError, match="has no rollout/success_rate"):
        success_curve(tmp_path)
    # with its config, the steps before every env lived one time limit (2 envs x 1,200 steps) are dropped
    (run / "config.yml").write_text("env_id: CFRParking-v1\nn_envs: 2\nenv_kwargs: {}\n")
    assert success_curve(run)[0].tolist() == [3000, 4000]
    (run / "config.yml").write_text("env_id: CFRParking-v1\nn_envs: 64\nenv_kwargs: {}\n")  # 76,800 steps
    with pytest.raises(ValueError, match="only before step 76,800"):
        success_curve(run)
