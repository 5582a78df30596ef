"""The shipped agents and hyperparameter files found by name from any directory (``cfr_gym.agents.locate``,
``cfr-gym agents``, ``train --init-from NAME --config NAME``), as after a wheel install where no checkout
path exists."""

import json

import pytest
import yaml

from cfr_gym.agents import hyperparams_files, hyperparams_path, shipped_path
from cfr_gym.agents.locate import config_file_path, policy_folder_path
from cfr_gym.cli import main
from cfr_gym.evaluation.array_policy import load_policy, shipped_families
from cfr_gym.tasks import task_of


@pytest.fixture
def elsewhere(tmp_path, monkeypatch):
    """A working directory with no agents/ folder in it."""
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_shipped_path_gives_an_agents_folder_and_with_a_seed_that_seeds_policy_folder(elsewhere):
    for name, family in shipped_families().items():
        folder = shipped_path(name)
        assert folder.is_absolute() and (folder / "MODEL_CARD.md").is_file()
        assert load_policy(folder).manifest == load_policy(family.default_folder).manifest
        for seed, seed_folder in family.seeds.items():
            assert shipped_path(f"{name}@{seed}") == seed_folder
            assert (seed_folder / "policy.npz").is_file()


def test_shipped_path_refuses_an_unknown_agent_or_seed_listing_what_there_is(elsewhere):
    with pytest.raises(ValueError, match=r"no shipped agent 'ppo_nothing'; shipped: ppo_parking, "):
        shipped_path("ppo_nothing")
    with pytest.raises(ValueError, match=r"no training seed 9; seeds: \[0, 1, 2\]"):
        shipped_path("ppo_parking@9")


def test_hyperparams_path_takes_an_algorithm_or_a_file_name(elsewhere):
    assert hyperparams_path("ppo") == hyperparams_path("ppo.yml") == hyperparams_files()["ppo.yml"]
    assert hyperparams_path("ppo_finetune").is_file()
    assert {"ppo.yml", "sac.yml", "td3.yml", "tqc.yml", "ppo_finetune.yml"} <= set(hyperparams_files())
    with pytest.raises(ValueError, match=r"no packaged hyperparameter file 'dqn'; packaged: ppo.yml, "):
        hyperparams_path("dqn")


def test_a_config_name_finds_the_packaged_file_and_a_file_of_that_name_here_wins(elsewhere):
    assert config_file_path("ppo_finetune.yml") == hyperparams_path("ppo_finetune")
    own = elsewhere / "ppo.yml"
    own.write_text(yaml.safe_dump({"CFRParking-v1": {"n_envs": 3}}))
    assert config_file_path("ppo.yml") == own.relative_to(elsewhere)  # as given: the user's own file
    with pytest.raises(ValueError, match=r"--config 'nowhere/ppo.yml': no such file.*packaged: ppo.yml"):
        config_file_path("nowhere/ppo.yml", "--config")  # a path is never looked up by name


def test_an_init_from_name_finds_the_shipped_agent_and_a_folder_is_taken_as_it_is(elsewhere):
    assert policy_folder_path("ppo_parking") == shipped_path("ppo_parking")
    assert policy_folder_path("ppo_parking@2") == shipped_path("ppo_parking@2")
    assert policy_folder_path(str(shipped_path("ppo_path"))) == shipped_path("ppo_path")
    with pytest.raises(ValueError, match=r"--init-from 'ppo_nothing': no such folder.*shipped: ppo_parking"):
        policy_folder_path("ppo_nothing", "--init-from")


def test_cfr_gym_agents_lists_every_shipped_agent_and_hyperparameter_file_with_its_path(elsewhere, capsys):
    assert main(["agents"]) == 0
    out = capsys.readouterr().out
    for name, family in shipped_families().items():
        (line,) = [row for row in out.splitlines() if row.startswith(name + " ")]
        trained_on = json.loads((family.default_folder / "manifest.json").read_text())["env"]
        assert line.split()[1] == task_of(trained_on, older_versions=True).name  # the task its seeds were trained on
        assert line.endswith(str(family.folder))
    for name, file in hyperparams_files().items():
        assert f"{name}  " in out and str(file) in out


def test_cfr_gym_agents_path_prints_one_path_for_a_shell_to_use(elsewhere, capsys):
    for name, expected in [("ppo_parking", shipped_path("ppo_parking")), ("ppo_path@1", shipped_path("ppo_path@1")),
                           ("ppo_finetune.yml", hyperparams_path("ppo_finetune"))]:  # fmt: skip
        assert main(["agents", "--path", name]) == 0
        assert capsys.readouterr().out == f"{expected}\n"
    assert main(["agents", "--path", "nothing"]) == 2
    err = capsys.readouterr().err
    assert "'nothing' is neither a shipped agent (ppo_parking" in err and "hyperparameter file (ppo.yml" in err


def test_train_refuses_an_unknown_config_or_init_from_name_in_one_line(elsewhere, capsys):
    pytest.importorskip("stable_baselines3")
    argv = ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--no-progress"]
    assert main([*argv, "--config", "ppo_nothing.yml"]) == 2
    assert "ppo_nothing.yml': no such file, and no packaged hyperparameter file" in capsys.readouterr().err
    assert main([*argv, "--init-from", "ppo_nothing"]) == 2
    assert "--init-from 'ppo_nothing': no such folder, and no shipped agent" in capsys.readouterr().err
    assert not (elsewhere / "runs").exists()


def test_train_starts_from_a_shipped_agent_by_name_with_a_config_found_by_name(elsewhere, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    from cfr_gym.agents import locate

    # the packaged fine-tuning section, small enough to run here, in a folder standing in for the packaged one
    packaged = elsewhere / "packaged"
    packaged.mkdir()
    section = yaml.safe_load(hyperparams_path("ppo_finetune").read_text())["CFRParking-v1"]
    section.update(n_envs=2, n_steps=16, batch_size=32, n_epochs=1)
    (packaged / "tiny_finetune.yml").write_text(yaml.safe_dump({"CFRParking-v1": section}))
    monkeypatch.setattr(locate, "hyperparams_dir", lambda: packaged)
    work = elsewhere / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--timesteps", "32", "--no-progress"]
    assert main([*argv, "--config", "tiny_finetune.yml", "--init-from", "ppo_parking@1"]) == 0, capsys.readouterr()
    (config_file,) = (work / "runs").glob("*/config.yml")
    started = yaml.safe_load(config_file.read_text())["init_from"]
    assert started["folder"] == str(shipped_path("ppo_parking@1"))
    manifest = json.loads((shipped_path("ppo_parking@1") / "manifest.json").read_text())
    assert started["sha256"] == manifest["sha256"]
