"""``sim_config`` in a hyperparameter section: a mapping of SimConfig fields, checked when the file is read."""

import json

import pytest
import yaml

pytest.importorskip("stable_baselines3")

from cfr_gym.agents.train import load_config, train
from cfr_gym.sim import SimConfig


def config_file(tmp_path, section):
    file = tmp_path / "ppo_sim.yml"
    base = {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy", "normalize": False,
            "n_steps": 32, "batch_size": 64, "n_epochs": 1}  # fmt: skip
    file.write_text(yaml.safe_dump({"CFRParking-v1": {**base, **section}}))
    return file


def test_a_sim_config_mapping_in_env_kwargs_becomes_a_simconfig(tmp_path):
    file = config_file(tmp_path, {"env_kwargs": {"sim_config": {"threads": 1, "contact": "rolling"}}})
    config = load_config("CFRParking-v1", "ppo", file)
    assert config.sim_config == SimConfig(threads=1, contact="rolling")
    assert config.env_arguments()["sim_config"] == SimConfig(threads=1, contact="rolling")
    assert config.env_kwargs["sim_config"] == {"threads": 1, "contact": "rolling"}  # the record stays plain data
    assert "sim_config" not in config.algo_kwargs


def test_sim_config_as_a_section_key_goes_to_the_envs_not_to_the_algorithm(tmp_path):
    file = config_file(tmp_path, {"sim_config": {"contact": "friction"}})
    config = load_config("CFRParking-v1", "ppo", file)
    assert config.sim_config == SimConfig(contact="friction")
    assert config.env_kwargs == {"sim_config": {"contact": "friction"}}
    assert "sim_config" not in config.algo_kwargs


def test_a_section_without_sim_config_builds_the_default_simulator(tmp_path):
    config = load_config("CFRParking-v1", "ppo", config_file(tmp_path, {}))
    assert config.sim_config == SimConfig()
    assert "sim_config" not in config.env_arguments()


@pytest.mark.parametrize(
    ("sim_config", "message"),
    [
        ({"contact": "sticky"}, "SimConfig.contact"),
        ({"dt": 0.5}, "SimConfig.dt must lie in (0, 0.01] s"),
        ({"thread": 1}, "unknown SimConfig field(s) ['thread']; allowed: ['dt',"),
        ("threads=1", "must be a mapping of SimConfig fields"),
    ],
)
def test_a_bad_sim_config_is_refused_with_simconfigs_message_and_the_file(tmp_path, sim_config, message):
    file = config_file(tmp_path, {"env_kwargs": {"sim_config": sim_config}})
    with pytest.raises(ValueError, match="CFRParking-v1: 'sim_config'") as err:
        load_config("CFRParking-v1", "ppo", file)
    assert message in str(err.value) and str(file) in str(err.value)


def test_sim_config_given_twice_is_refused(tmp_path):
    file = config_file(tmp_path, {"sim_config": {"threads": 1}, "env_kwargs": {"sim_config": {"threads": 1}}})
    with pytest.raises(ValueError, match="'sim_config' is given twice"):
        load_config("CFRParking-v1", "ppo", file)


def test_a_run_with_a_sim_config_section_records_it_as_plain_data(tmp_path):
    file = config_file(tmp_path, {"sim_config": {"threads": 1, "contact": "rolling"}})
    run = train("CFRParking-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", eval_every=10_000,
                eval_episodes=1, progress_bar=False)  # fmt: skip
    recorded = {"threads": 1, "contact": "rolling"}
    assert yaml.safe_load((run / "config.yml").read_text())["env_kwargs"]["sim_config"] == recorded
    assert json.loads((run / "policy" / "manifest.json").read_text())["env_kwargs"]["sim_config"] == recorded
