"""Optuna sweeps over rl-zoo3's search space with cfr-gym's training: the study lives in a database
(SQLite by default, a journal file for machines that share a file system) and resumes from it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from cfr_gym.cli import main

optuna = pytest.importorskip("optuna", reason='sweeps need optuna (pip install "cfr-gym[sweep]")')
pytest.importorskip("rl_zoo3", reason='sweeps draw from rl-zoo3\'s search space (pip install "cfr-gym[sweep]")')
from cfr_gym.agents.sweep import config_expression, run_sweep, search_space  # noqa: E402
from cfr_gym.agents.train import load_config  # noqa: E402

#: a base config small enough for a test: four robots, 32-step rollouts (the sampled n_steps is fixed, below)
TINY_PPO = {"n_envs": 4, "n_timesteps": 256, "policy": "MlpPolicy", "normalize": True, "n_steps": 32,
            "batch_size": 32, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16, 16], log_std_init=-1.0)"}  # fmt: skip
#: the zoo's parameters that set a trial's cost, held so that each trial is a few seconds
CHEAP = {"n_steps_pow": 5, "batch_size_pow": 5, "n_epochs": 1, "net_arch": "tiny"}


@pytest.fixture
def tiny_config(tmp_path: Path) -> Path:
    config = tmp_path / "tiny.yml"
    config.write_text(yaml.safe_dump({"CFRParking-v1": TINY_PPO}))
    return config


def sweep(tmp_path: Path, config: Path, trials: int, **storage) -> optuna.Study:
    return run_sweep("CFRParking-v1", "ppo", trials, 256, out_dir=tmp_path / "sweep", config_file=config,
                     eval_episodes=2, fixed=CHEAP, **storage)  # fmt: skip


def test_a_sweep_of_two_trials_is_kept_in_sqlite_and_resumed_with_a_third(tmp_path, tiny_config):
    sweep(tmp_path, tiny_config, trials=2)
    database = tmp_path / "sweep" / "CFRParking-v1_ppo.db"
    stored = optuna.load_study(study_name="CFRParking-v1_ppo", storage=f"sqlite:///{database}")
    first_two = [(t.number, t.params, t.value) for t in stored.trials]
    assert [t.state for t in stored.trials] == [optuna.trial.TrialState.COMPLETE] * 2

    study = sweep(tmp_path, tiny_config, trials=3)  # the same command asking for three: one more runs
    resumed = optuna.load_study(study_name="CFRParking-v1_ppo", storage=f"sqlite:///{database}")
    assert len(resumed.trials) == 3 and len(study.trials) == 3
    assert [(t.number, t.params, t.value) for t in resumed.trials[:2]] == first_two  # kept as they were
    assert resumed.trials[2].state == optuna.trial.TrialState.COMPLETE
    assert resumed.trials[0].params["learning_rate"] != resumed.trials[1].params["learning_rate"]  # drawn

    # each trial is an ordinary config file (cfr-gym train --config reruns it) and a run folder
    for trial in resumed.trials:
        section = load_config("CFRParking-v1", "ppo", trial.user_attrs["config_file"])
        assert section.algo_kwargs["learning_rate"] == trial.params["learning_rate"]
        assert section.algo_kwargs["n_steps"] == 2 ** CHEAP["n_steps_pow"] and section.n_timesteps == 256
        assert section.algo_kwargs["policy_kwargs"]["log_std_init"] == -1.0  # the base's, kept beside the zoo's
        assert (Path(trial.user_attrs["run_folder"]) / "model.zip").is_file()

    sweep(tmp_path, tiny_config, trials=3)  # already there: nothing runs
    assert len(optuna.load_study(study_name="CFRParking-v1_ppo", storage=f"sqlite:///{database}").trials) == 3


def test_a_journal_file_holds_the_study_for_machines_that_share_a_file_system(tmp_path, tiny_config, capsys):
    journal = tmp_path / "shared" / "study.log"
    journal.parent.mkdir()
    fixes = [arg for name, value in CHEAP.items() for arg in ("--fix", f"{name}={value}")]
    argv = ["sweep", "--env", "CFRParking-v1", "--algo", "ppo", "--trials", "1", "--timesteps", "256", "--config",
            str(tiny_config), "--out", str(tmp_path / "sweep"), "--journal", str(journal), *fixes]  # fmt: skip
    assert main(argv) == 0
    assert capsys.readouterr().out.startswith("study 'CFRParking-v1_ppo': 1 finished trials; best: trial 0, value ")
    from optuna.storages.journal import JournalFileBackend

    stored = optuna.load_study(study_name="CFRParking-v1_ppo",
                               storage=optuna.storages.JournalStorage(JournalFileBackend(str(journal))))  # fmt: skip
    assert [t.state for t in stored.trials] == [optuna.trial.TrialState.COMPLETE]
    assert stored.trials[0].params["net_arch"] == "tiny"  # --fix read as YAML: held, not drawn
    assert stored.trials[0].params["n_steps_pow"] == 5
    assert not (tmp_path / "sweep" / "CFRParking-v1_ppo.db").exists()  # the journal, not SQLite


def test_the_search_space_is_rl_zoo3s_and_its_draws_become_config_expressions():
    assert {"learning_rate", "n_steps_pow", "net_arch", "activation_fn"} <= set(search_space("ppo"))
    assert {"learning_rate", "tau", "train_freq"} <= set(search_space("sac"))
    import torch

    assert config_expression({"net_arch": {"pi": [64], "vf": [64]}, "activation_fn": torch.nn.Tanh}) == (
        "dict(net_arch=dict(pi=[64], vf=[64]), activation_fn=nn.Tanh)"
    )
    with pytest.raises(ValueError, match="cannot be written to a config file"):
        config_expression(object())


def test_bad_sweep_arguments_are_refused_in_one_line(tmp_path, capsys):
    base = ["sweep", "--env", "CFRParking-v1", "--algo", "ppo", "--trials", "1", "--timesteps", "10",
            "--out", str(tmp_path)]  # fmt: skip
    assert main([*base, "--fix", "n_stepz=3"]) == 2
    assert "--fix 'n_stepz': rl-zoo3's ppo sampler draws" in capsys.readouterr().err
    assert main([*base, "--fix", "n_steps_pow"]) == 2
    assert "write NAME=VALUE" in capsys.readouterr().err
    assert main([*base, "--journal", str(tmp_path / "nowhere" / "j.log")]) == 2
    assert "the folder" in capsys.readouterr().err
    assert main([*base, "--storage", "nosuchdb://x"]) == 2
    assert "--storage 'nosuchdb://x'" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exited:  # one place for the study: argparse refuses both
        main([*base, "--storage", "sqlite:///a.db", "--journal", "j.log"])
    assert exited.value.code == 2
