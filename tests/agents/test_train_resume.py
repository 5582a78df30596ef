"""`cfr-gym train --resume`: a run stopped with Ctrl-C goes on to its planned steps, with what it had."""

import json

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")
import yaml

from cfr_gym.agents import progress as progress_module
from cfr_gym.agents.train import RESUME_FILE, TrainingInterrupted, resume_training, train
from cfr_gym.cli import main

SECTION = {"n_envs": 2, "n_timesteps": 256, "policy": "MlpPolicy", "normalize": True, "n_steps": 32,
           "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[8, 8])",
           "env_kwargs": {"max_episode_steps": 20},
           "curriculum": {"stages": [[5.0, 180.0, 10.0]], "window": 2, "threshold": 0.5}}  # fmt: skip


def config_file(tmp_path, section=SECTION):
    file = tmp_path / "tiny_ppo.yml"
    file.write_text(yaml.safe_dump({"CFRParking-v1": section}))
    return file


def interrupted_run(tmp_path, monkeypatch, after_evaluations=2):
    """A run of 4 collections of 64 steps, evaluated every 64, stopped by Ctrl-C after its 2nd evaluation."""
    clock_step = progress_module.EvaluationClock._on_step

    def ctrl_c_after(self):
        go_on = clock_step(self)
        if len(self.cpu_seconds) == after_evaluations:
            raise KeyboardInterrupt  # what Python raises in the main process on Ctrl-C
        return go_on

    with monkeypatch.context() as patch:
        patch.setattr(progress_module.EvaluationClock, "_on_step", ctrl_c_after)
        with pytest.raises(TrainingInterrupted) as stop:
            train("CFRParking-v1", "ppo", config_file=config_file(tmp_path), out_dir=tmp_path / "runs",
                  eval_every=64, eval_episodes=1, progress_bar=False, curriculum=True)  # fmt: skip
    return stop.value


def test_an_interrupted_run_resumes_to_its_planned_steps_keeping_its_evaluations_and_stage(tmp_path, monkeypatch):
    stop = interrupted_run(tmp_path, monkeypatch)
    run = stop.run
    assert stop.planned == 256 and 0 < stop.done < 256
    record = json.loads((run / RESUME_FILE).read_text())
    assert record["done"] == stop.done and record["curriculum_state"]["stage"] >= 1  # a 5 m test: it moved on
    before = np.load(run / "evaluations.npz")["timesteps"].tolist()
    assert len(before) == 2

    assert resume_training(run, progress_bar=False) == run
    summary = json.loads((run / "summary.json").read_text())
    assert summary["timesteps"] == 256
    after = np.load(run / "evaluations.npz")["timesteps"].tolist()
    assert after[:2] == before and len(after) > 2 and after == sorted(after)  # continued, not started over
    assert len(summary["evaluation_cpu_seconds"]) == len(after)
    assert summary["cpu_seconds"] >= record["cpu_seconds"]
    config = yaml.safe_load((run / "config.yml").read_text())
    assert config["interrupted"] is False and config["resumed_from_steps"] == [stop.done]
    assert (
        config["curriculum"]["history"][: len(record["curriculum_state"]["history"])]
        == (record["curriculum_state"]["history"])
    )
    assert not (run / RESUME_FILE).exists()
    with pytest.raises(ValueError, match="the run finished; nothing to resume"):
        resume_training(run)


def test_a_resume_uses_the_saved_weights_not_fresh_ones(tmp_path, monkeypatch):
    import torch
    from stable_baselines3 import PPO

    stop = interrupted_run(tmp_path, monkeypatch)
    saved = PPO.load(stop.run / "model.zip", device="cpu").policy.state_dict()
    seen = {}
    learn = PPO.learn

    def remember_start(self, *args, **kwargs):
        seen["weights"] = {k: v.clone() for k, v in self.policy.state_dict().items()}
        seen["timesteps"] = self.num_timesteps
        return learn(self, *args, **kwargs)

    monkeypatch.setattr(PPO, "learn", remember_start)
    resume_training(stop.run, progress_bar=False)
    assert seen["timesteps"] == stop.done
    assert all(torch.equal(seen["weights"][k], v) for k, v in saved.items())


def test_a_run_whose_config_changed_since_is_not_resumed(tmp_path, monkeypatch):
    stop = interrupted_run(tmp_path, monkeypatch)
    config_file(tmp_path, {**SECTION, "n_epochs": 2})
    with pytest.raises(ValueError, match=r"tiny_ppo\.yml changed since the run began; restore it or start a new run"):
        resume_training(stop.run)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--timesteps", "5"], "--resume continues a run with its own settings: drop --timesteps"),
        (["--env", "CFRParking-v1"], "--resume continues a run with its own settings: drop --env"),
        (["--seed", "3"], "--resume continues a run with its own settings: drop --seed"),
    ],
)
def test_resume_refuses_settings_of_its_own_in_one_line(tmp_path, capsys, argv, message):
    assert main(["train", "--resume", str(tmp_path), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(message) and "\n" not in err


def test_resuming_a_folder_that_was_not_interrupted_says_why(tmp_path, capsys):
    assert main(["train", "--resume", str(tmp_path / "nowhere")]) == 2
    assert "no such run folder" in capsys.readouterr().err
    assert main(["train", "--resume", str(tmp_path)]) == 2
    assert "only a run stopped with Ctrl-C can be resumed" in capsys.readouterr().err
