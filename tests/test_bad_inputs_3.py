"""Third round of bad inputs: configs, YAML and sweep arguments, each refused in one line naming it."""

import pytest

pytest.importorskip("yaml")

from cfr_gym.cli import main
from cfr_gym.evaluation.scenarios import load_scenarios
from cfr_gym.evaluation.yaml_files import MAX_DEPTH, read_yaml


# ---------------------------------------------------------------- YAML: bounded
def test_a_yaml_alias_bomb_is_refused_before_it_expands(tmp_path):
    lines = ['a: &a ["x", "x", "x", "x", "x", "x", "x", "x", "x"]']
    for i in range(1, 9):  # nine levels of nine aliases each: 9**9 = 387 million strings
        lines.append(f"{chr(97 + i)}: &{chr(97 + i)} [" + ", ".join([f"*{chr(96 + i)}"] * 9) + "]")
    file = tmp_path / "bomb.yml"
    file.write_text("\n".join(lines) + "\n")
    with pytest.raises(ValueError, match=r"bomb\.yml'?: line 2: YAML aliases \(\*name\) are not allowed"):
        load_scenarios(file)


def test_yaml_nested_deeper_than_the_bound_is_refused():
    with pytest.raises(ValueError, match=rf"f: line 1: nested deeper than {MAX_DEPTH} levels"):
        read_yaml("[" * 10_000 + "]" * 10_000, "f")
    assert read_yaml("[" * 5 + "]" * 5, "f") == [[[[[]]]]]


def test_a_json_scenario_file_nested_without_bound_is_one_line(tmp_path, capsys):
    file = tmp_path / "deep.json"
    file.write_text("[" * 100_000 + "]" * 100_000)
    assert main(["benchmark", "--scenarios", str(file), "--out", str(tmp_path / "out"), "--no-progress",
                 "--no-plots"]) == 2  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "nested too deeply" in err


# ---------------------------------------------------------------- training configs: typed
def config_file(tmp_path, section):
    import yaml

    file = tmp_path / "ppo.yml"
    file.write_text(yaml.safe_dump({"CFRParking-v1": {"n_envs": 2, "n_timesteps": 64, "policy": "MlpPolicy",
                                                       **section}}))  # fmt: skip
    return file


@pytest.mark.parametrize(
    ("section", "message"),
    [
        ({"normalize": "false"}, r"'normalize' must be true, false or a mapping .* got 'false' \(str\)"),
        ({"normalize": {"norm_obz": True}}, r"'normalize' key\(s\) \['norm_obz'\] unknown"),
        ({"n_envs": "8"}, r"'n_envs' must be an integer >= 1, got '8' \(str\)"),
        ({"n_envs": True}, r"'n_envs' must be an integer >= 1, got True"),
        ({"n_timesteps": 0}, r"'n_timesteps' must be an integer >= 1, got 0"),
        ({"policy": 3}, r"'policy' must be a name such as MlpPolicy, got 3"),
        ({"env_kwargs": [1, 2]}, r"'env_kwargs' must be a mapping, got \[1, 2\]"),
        ({"device": "cuda"}, r"'device' may not be set in a config: cfr-gym trains on the CPU"),
        ({"seed": 3}, r"'seed' may not be set in a config: the seed is --seed"),
        ({"learning_rate": "lin_fast"}, r"'learning_rate' must be a number or lin_<number>, got 'lin_fast'"),
    ],
)
def test_a_training_config_value_of_the_wrong_type_is_refused(tmp_path, section, message):
    from cfr_gym.agents.train import load_config

    with pytest.raises(ValueError, match=message):
        load_config("CFRParking-v1", "ppo", config_file(tmp_path, section))


def test_rl_zoos_forms_are_honoured(tmp_path):
    from cfr_gym.agents.train import LinearSchedule, load_config

    section = {"normalize": {"norm_obs": True, "norm_reward": False}, "learning_rate": "lin_0.001", "n_timesteps": 1e4}
    config = load_config("CFRParking-v1", "ppo", config_file(tmp_path, section))
    assert config.normalize is True and config.normalize_kwargs == {"norm_obs": True, "norm_reward": False}
    assert config.algo_kwargs["learning_rate"] == LinearSchedule(0.001) and LinearSchedule(0.001)(0.5) == 0.0005
    assert config.n_timesteps == 10_000


def test_a_train_whose_setup_fails_leaves_no_run_folder(tmp_path):
    pytest.importorskip("stable_baselines3")
    from cfr_gym.agents.train import train

    file = config_file(tmp_path, {"n_stepz": 8})  # not a PPO argument
    runs = tmp_path / "runs"
    with pytest.raises(TypeError, match="n_stepz"):
        train("CFRParking-v1", "ppo", config_file=file, out_dir=runs, progress_bar=False)
    assert not runs.exists() or not any(runs.iterdir())


# ---------------------------------------------------------------- best_model.zip and its statistics
def test_best_model_runs_with_the_statistics_of_its_evaluation_not_those_at_the_end(tmp_path):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env
    from cfr_gym.evaluation.policies import normalisation_file, parse_policies

    venv = VecNormalize(make_sb3_vec_env("CFRParking-v1", 1, seed=0), norm_obs=True)
    PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu").save(tmp_path / "best_model.zip")
    venv.save(str(tmp_path / "vecnormalize.pkl"))
    (tmp_path / "config.yml").write_text("normalize: true\n")
    with pytest.raises(ValueError, match=r"saved at its best evaluation but .*best_vecnormalize\.pkl .* is missing"):
        parse_policies(f"best={tmp_path / 'best_model.zip'}", [])
    venv.save(str(tmp_path / "best_vecnormalize.pkl"))
    assert normalisation_file(str(tmp_path / "best_model.zip")) == tmp_path / "best_vecnormalize.pkl"


# ---------------------------------------------------------------- sweeps: no secrets, no paths
def test_a_storage_error_never_prints_the_database_password(tmp_path):
    pytest.importorskip("optuna")
    from cfr_gym.agents.sweep import storage_of

    with pytest.raises(ValueError) as refused:
        storage_of(tmp_path, "s", "nosuchdialect://ann:s3cr3t-pw@db.example:5432/cfr", None)
    assert "s3cr3t-pw" not in str(refused.value) and "ann:***@db.example" in str(refused.value)


@pytest.mark.parametrize("name", ["../outside", "a/b", "/etc/x", "..", ""])
def test_a_study_name_that_is_a_path_is_refused(name):
    from cfr_gym.agents.sweep import check_study_name

    with pytest.raises(ValueError, match=r"a study name may hold letters, digits"):
        check_study_name(name)
    assert check_study_name("CFRParking-v1_ppo") == "CFRParking-v1_ppo"


# ---------------------------------------------------------------- actions, seeds and starts: numbers only
@pytest.mark.parametrize(
    ("action", "shown"),
    [
        (__import__("numpy").array([0.1 + 1j, 0.0]), "dtype complex128"),
        (__import__("numpy").ma.masked_array([0.1, 0.2], mask=[True, False]), "a masked array"),
        (["0.1", "0.2"], "dtype <U3"),
        (__import__("numpy").array([True, False]), "dtype bool"),
    ],
)
def test_an_action_that_is_not_real_numbers_is_refused(action, shown):
    import gymnasium as gym

    env = gym.make("CFRParking-v1")
    env.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action must hold real numbers \(integers or floats\), got {shown}"):
        env.step(action)


def test_numpy_integers_are_accepted_as_actions_seeds_and_starts():
    import gymnasium as gym
    import numpy as np

    env = gym.make("CFRParking-v1")
    first, _ = env.reset(seed=np.int64(3), options={"start_pose": [np.int64(-1), 0, 0]})
    again, _ = env.reset(seed=3, options={"start_pose": [-1.0, 0.0, 0.0]})
    assert np.array_equal(first, again)
    env.step([np.int64(0), np.int64(1)])


@pytest.mark.parametrize("seed", [True, "3", 3.0, -1])
def test_a_seed_that_is_not_an_integer_at_least_zero_is_refused(seed):
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"seed must be None or an integer >= 0, got"):
        gym.make("CFRParking-v1").reset(seed=seed)


def test_a_vector_envs_seeds_are_checked_one_by_one():
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    env = gym.make_vec("CFRParking-v1", num_envs=2, vectorization_mode="vector_entry_point")
    with pytest.raises(ValueError, match=r"seed\[1\] must be None or an integer >= 0, got True"):
        env.reset(seed=[0, True])


@pytest.mark.parametrize("start", [[True, 0, 0], ["0.1", 0, 0], [1 + 1j, 0, 0]])
def test_a_start_that_is_not_three_real_numbers_is_refused(start):
    import gymnasium as gym

    with pytest.raises(ValueError, match=r"options\['start_pose'\] must be three finite numbers"):
        gym.make("CFRParking-v1").reset(seed=0, options={"start_pose": start})
    masked = __import__("numpy").ma.masked_array([1.0, 0.0, 0.0], mask=[1, 0, 0])
    with pytest.raises(ValueError, match=r"not a masked array"):
        gym.make("CFRParking-v1").reset(seed=0, options={"start_pose": masked})


# ---------------------------------------------------------------- bounded work: an episode's recording
def test_an_episodes_recording_costs_its_numbers_not_an_object_per_entry():
    import tracemalloc

    import gymnasium as gym

    from cfr_gym.baselines import POLICIES
    from cfr_gym.evaluation.runner import run_episode

    env = gym.make("CFRParking-v1", max_episode_steps=10**7)
    policy = POLICIES["zero"](env)
    run_episode(env, policy, seed=0, max_steps=50)  # compiled, cached: only the recording is measured below
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        record = run_episode(env, policy, seed=0, max_steps=4000)
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    numbers = record.actions.nbytes + record.rewards.nbytes + record.observations.nbytes
    numbers += sum(values.nbytes for values in record.info.values())
    assert record.steps == 4000 and record.info["true_pose"].shape == (4001, 3)
    assert peak < 2.5 * numbers  # measured: 1.2 x (8.3 x as lists of per-step arrays)


def test_a_train_stopped_with_ctrl_c_saves_the_model_so_far(tmp_path, monkeypatch, capsys):
    pytest.importorskip("stable_baselines3")
    import yaml
    from stable_baselines3 import PPO

    def ctrl_c(self, *args, **kwargs):
        raise KeyboardInterrupt  # what Python raises in the main process on Ctrl-C

    monkeypatch.setattr(PPO, "learn", ctrl_c)
    config = config_file(tmp_path, {"n_steps": 32})  # its 64 steps are one rollout of 2 envs x 32 steps
    argv = ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--config", str(config),
            "--out", str(tmp_path / "runs"), "--no-progress"]  # fmt: skip
    assert main(argv) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("interrupted after 0 of 64 steps: the model so far is saved in ") and "\n" not in err
    (run,) = (tmp_path / "runs").iterdir()
    assert (run / "model.zip").is_file() and (run / "policy" / "manifest.json").is_file()
    assert yaml.safe_load((run / "config.yml").read_text())["interrupted"] is True


# ---------------------------------------------------------------- a Ray address that does not answer
def test_a_ray_address_that_does_not_answer_is_one_line_before_anything_runs(tmp_path, capsys):
    pytest.importorskip("ray")
    import socket

    with socket.socket() as free:  # a port nothing listens on
        free.bind(("127.0.0.1", 0))
        port = free.getsockname()[1]
    argv = ["benchmark", "--suite", "quick", "--backend", "ray", "--address", f"127.0.0.1:{port}", "--out",
            str(tmp_path / "out"), "--no-progress", "--no-plots"]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and f"--address '127.0.0.1:{port}' does not answer" in err
    assert not (tmp_path / "out").exists()
    with pytest.raises(ValueError, match=r"--address 'somewhere': give auto, HOST:PORT or ray://HOST:PORT"):
        __import__("cfr_gym.evaluation.ray_backend", fromlist=["check_answers"]).check_answers("somewhere")
