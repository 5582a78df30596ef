"""A model handed over runs no code of its own: trojaned SB3 zips and vecnormalize.pkl files, by every door.

Each trojan's payload creates a marker file; loading through any door cfr-gym offers (the
benchmark and evaluate commands, the Python API, the process pool's workers) must leave it
absent. With ``--allow-pickle`` the same files do run their payload: that proves the trojans are
live, so the tests above them could fail.
"""

import base64
import json
import multiprocessing
import pickle
import zipfile
from concurrent.futures import ProcessPoolExecutor

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from cfr_gym.cli import main
from cfr_gym.evaluation import benchmark as bench
from cfr_gym.evaluation import scenario_from_dict
from cfr_gym.evaluation.model_files import (
    MAX_MODEL_BYTES,
    UnsafePickleError,
    load_statistics,
    restricted_loads,
)
from cfr_gym.evaluation.policies import PolicySpec, load_sb3_model, parse_policies

PARK = {"name": "p", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0], "max_seconds": 2,
        "seed": 0}  # fmt: skip


class Payload:
    """Unpickled, it creates ``marker`` and then stands for ``value`` (so the model still works)."""

    def __init__(self, marker, value):
        self.marker, self.value = str(marker), pickle.dumps(value)

    def __reduce__(self):
        code = f"(open({self.marker!r}, 'a').close(), __import__('pickle').loads({self.value!r}))[1]"
        return eval, (code,)


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    """An untrained PPO saved with its statistics, as ``cfr-gym train`` saves a run."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    folder = tmp_path_factory.mktemp("clean")
    venv = VecNormalize(make_sb3_vec_env("CFRParking-v1", 1, seed=0), norm_obs=True)
    venv.obs_rms.mean = np.linspace(-1.0, 1.0, venv.observation_space.shape[0])
    venv.obs_rms.var = np.full(venv.observation_space.shape[0], 0.25)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=0)
    model.save(folder / "model.zip")
    venv.save(str(folder / "vecnormalize.pkl"))
    return folder, model, venv


def trojan_zip(clean_zip, out, marker, field):
    """``clean_zip`` with its pickled ``field`` replaced by a payload that yields the original value."""
    with zipfile.ZipFile(clean_zip) as source:
        entries = {name: source.read(name) for name in source.namelist()}
    data = json.loads(entries["data"])
    original = pickle.loads(base64.b64decode(data[field][":serialized:"]))
    data[field][":serialized:"] = base64.b64encode(pickle.dumps(Payload(marker, original))).decode()
    entries["data"] = json.dumps(data).encode()
    with zipfile.ZipFile(out, "w") as target:
        for name, content in entries.items():
            target.writestr(name, content)
    return out


def read_statistics(file):
    """A ``vecnormalize.pkl`` as an object that pickles again (SB3 drops what it does not save)."""
    statistics = pickle.loads(file.read_bytes())
    statistics.class_attributes, statistics.returns = {}, None
    return statistics


def trojan_statistics(clean_pkl, out, marker):
    """``clean_pkl`` whose ``clip_obs`` is a payload that yields the original value."""
    statistics = read_statistics(clean_pkl)
    statistics.clip_obs = Payload(marker, statistics.clip_obs)
    out.write_bytes(pickle.dumps(statistics))
    return out


@pytest.fixture
def trojans(clean_run, tmp_path):
    """Three run folders: a trojaned observation space, a trojaned schedule, clean zip + trojaned pkl."""
    folder, _, _ = clean_run
    marker = tmp_path / "payload-ran"
    runs = {}
    for name, field in (("space", "observation_space"), ("schedule", "lr_schedule")):
        run = tmp_path / name
        run.mkdir()
        trojan_zip(folder / "model.zip", run / "model.zip", marker, field)
        (run / "vecnormalize.pkl").write_bytes((folder / "vecnormalize.pkl").read_bytes())
        runs[name] = run / "model.zip"
    run = tmp_path / "pkl"
    run.mkdir()
    (run / "model.zip").write_bytes((folder / "model.zip").read_bytes())
    trojan_statistics(folder / "vecnormalize.pkl", run / "vecnormalize.pkl", marker)
    runs["pkl"] = run / "model.zip"
    return runs, marker


def test_the_trojans_are_live_they_run_with_full_unpickling(trojans, capsys):
    runs, marker = trojans
    env = gym.make("CFRParking-v1")
    for name in ("space", "schedule", "pkl"):
        marker.unlink(missing_ok=True)
        (spec,) = parse_policies(f"mine={runs[name]}", [], allow_pickle=True)
        spec.build(env).predict(env.reset(seed=0)[0])
        assert marker.exists(), name
    err = capsys.readouterr().err
    assert err.count("warning: --allow-pickle") == 3 and len(err.strip().splitlines()) == 3  # one line per model


def test_a_trojaned_observation_space_is_refused_by_the_api_naming_what_it_calls(trojans):
    runs, marker = trojans
    with pytest.raises(UnsafePickleError, match=r"field 'observation_space' names builtins\.eval.*--allow-pickle"):
        parse_policies(f"mine={runs['space']}", [])
    with pytest.raises(UnsafePickleError, match=r"builtins\.eval"):
        load_sb3_model(str(runs["space"]), "ppo")
    assert not marker.exists()


def test_a_trojaned_schedule_is_never_unpickled_and_the_model_acts_as_the_clean_one(trojans, clean_run):
    runs, marker = trojans
    _, model, venv = clean_run
    env = gym.make("CFRParking-v1")
    (spec,) = parse_policies(f"mine={runs['schedule']}", [])
    obs, _ = env.reset(seed=4)
    got, _ = spec.build(env).predict(obs)
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    assert np.array_equal(got, expected)
    assert not marker.exists()


def test_a_trojaned_vecnormalize_pkl_beside_a_clean_zip_is_refused(trojans):
    runs, marker = trojans
    (spec,) = parse_policies(f"mine={runs['pkl']}", [])  # the zip is clean: its spaces are read
    with pytest.raises(UnsafePickleError, match=r"vecnormalize\.pkl names builtins\.eval"):
        spec.build(gym.make("CFRParking-v1"))
    with pytest.raises(UnsafePickleError):
        load_statistics(runs["pkl"].parent / "vecnormalize.pkl")
    assert not marker.exists()


def test_the_process_pool_workers_run_no_payload(trojans):
    runs, marker = trojans
    scenario = scenario_from_dict(PARK)
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        spec = PolicySpec("mine", "sb3", str(runs["pkl"]), ("parking",))  # as the main process hands it over
        with pytest.raises(UnsafePickleError):
            pool.submit(bench.run_job, bench.Job(scenario, spec)).result()
        schedule = PolicySpec("mine (normalised)", "sb3", str(runs["schedule"]), ("parking",))
        episode = pool.submit(bench.run_job, bench.Job(scenario, schedule)).result()
    assert episode is not None and episode["steps"] > 0
    assert not marker.exists()


@pytest.mark.parametrize("trojan", ["space", "pkl"])
@pytest.mark.parametrize("command", ["benchmark", "evaluate"])
def test_the_commands_refuse_a_trojan_in_one_line_before_any_episode(trojans, tmp_path, command, trojan, capsys):
    runs, marker = trojans
    if command == "benchmark":
        argv = ["benchmark", "--suite", "quick", "--policies", f"mine={runs[trojan]}", "--out",
                str(tmp_path / "out"), "--no-plots", "--no-progress", "--workers", "2"]  # fmt: skip
    else:
        argv = ["evaluate", "--suite", "quick", "--policy", f"mine={runs[trojan]}", "--workers", "2"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "builtins.eval" in err and "--allow-pickle" in err
    assert not marker.exists()
    assert not (tmp_path / "out" / "episodes.jsonl").exists()


def test_a_benchmark_of_a_trojaned_schedule_with_two_workers_runs_no_payload(trojans, tmp_path):
    runs, marker = trojans
    out = tmp_path / "out"
    argv = ["benchmark", "--suite", "quick", "--policies", f"mine={runs['schedule']}", "--out", str(out),
            "--no-plots", "--no-progress", "--workers", "2"]  # fmt: skip
    assert main(argv) == 0
    assert not marker.exists()
    assert json.loads((out / "results.json").read_text())["episodes_done"] == 2  # the two parking scenarios


# ---------------------------------------------------------------- what the restricted reader allows
@pytest.mark.parametrize(
    "value",
    [
        __import__("os").system,
        __import__("subprocess").Popen,
        __import__("builtins").exec,
        getattr,
        __import__("importlib").import_module,
    ],
)
def test_the_restricted_reader_refuses_every_callable_outside_its_list(value):
    with pytest.raises(UnsafePickleError, match=r"does not load from a file it did not make"):
        restricted_loads(pickle.dumps(value), "f")


def test_the_restricted_reader_reads_what_models_hold():
    space = gym.spaces.Dict({"a": gym.spaces.Box(-1.0, 1.0, (3,)), "b": gym.spaces.Discrete(4)})
    space.seed(3)
    copy = restricted_loads(pickle.dumps(space), "f")
    drawn, expected = copy.sample(), space.sample()  # the random generator came across too
    assert copy == space and all(np.array_equal(drawn[k], expected[k]) for k in expected)


# ---------------------------------------------------------------- bounds and nonsense values
def test_an_sb3_zip_over_its_bounds_is_refused_before_it_is_read(clean_run, tmp_path):
    folder, _, _ = clean_run
    big = tmp_path / "big.zip"
    big.write_bytes((folder / "model.zip").read_bytes())
    with big.open("r+b") as file:
        file.truncate(MAX_MODEL_BYTES + 1)  # sparse: nothing is written
    with pytest.raises(ValueError, match=r"big\.zip: \d+ bytes, more than the \d+ an SB3 model file may have"):
        load_sb3_model(str(big), "ppo")
    bomb = tmp_path / "bomb.zip"
    with zipfile.ZipFile(bomb, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("data", b" " * (MAX_MODEL_BYTES + 1))  # deflates to a few hundred kB
    with pytest.raises(ValueError, match=r"bomb\.zip: 1 entries, \d+ bytes unpacked"):
        load_sb3_model(str(bomb), "ppo")


def test_an_sb3_zip_with_an_absurd_network_is_refused_before_it_is_built(clean_run, tmp_path):
    folder, _, _ = clean_run
    with zipfile.ZipFile(folder / "model.zip") as source:
        entries = {name: source.read(name) for name in source.namelist()}
    data = json.loads(entries["data"])
    data["policy_kwargs"] = {"net_arch": [2**20, 2**20]}
    entries["data"] = json.dumps(data).encode()
    wide = tmp_path / "wide.zip"
    with zipfile.ZipFile(wide, "w") as target:
        for name, content in entries.items():
            target.writestr(name, content)
    with pytest.raises(ValueError, match=r"wide\.zip: field 'policy_kwargs' net_arch .* at most 16 layers of 1 to"):
        load_sb3_model(str(wide), "ppo")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"clip_obs": -10.0}, r"field 'clip_obs' must be a finite number > 0, got -10\.0"),
        ({"clip_obs": float("nan")}, r"field 'clip_obs' must be a finite number > 0"),
        ({"epsilon": -1.0}, r"field 'epsilon' must be a finite number >= 0"),
        ({"var": -1.0}, r"field 'obs_rms\.var' must hold finite numbers >= 0"),
        ({"mean": float("nan")}, r"field 'obs_rms\.mean' must hold finite numbers"),
        ({"shape": 5}, r"field 'obs_rms\.mean' has shape \(5,\), the model's observations \(\d+,\)"),
    ],
)
def test_statistics_with_nonsense_values_are_refused_naming_the_file_and_field(clean_run, tmp_path, change, message):
    folder, _, _ = clean_run
    statistics = read_statistics(folder / "vecnormalize.pkl")
    if "shape" in change:
        statistics.obs_rms.mean, statistics.obs_rms.var = np.zeros(change["shape"]), np.ones(change["shape"])
    for key in ("mean", "var"):
        if key in change:
            getattr(statistics.obs_rms, key)[2] = change[key]
    for key in ("clip_obs", "epsilon"):
        if key in change:
            setattr(statistics, key, change[key])
    run = tmp_path / "run"
    run.mkdir()
    (run / "model.zip").write_bytes((folder / "model.zip").read_bytes())
    (run / "vecnormalize.pkl").write_bytes(pickle.dumps(statistics))
    (spec,) = parse_policies(f"mine={run / 'model.zip'}", [])
    with pytest.raises(ValueError, match=r"vecnormalize\.pkl: " + message):
        spec.build(gym.make("CFRParking-v1"))


def test_an_sb3_model_with_a_nan_weight_is_refused(clean_run, tmp_path):
    import torch

    _, model, _ = clean_run
    with torch.no_grad():
        saved = model.policy.action_net.weight[0, 0].item()
        model.policy.action_net.weight[0, 0] = float("nan")
        model.save(tmp_path / "nan.zip")
        model.policy.action_net.weight[0, 0] = saved
    with pytest.raises(ValueError, match=r"nan\.zip: weight 'action_net\.weight' holds NaN or infinite values"):
        load_sb3_model(str(tmp_path / "nan.zip"), "ppo")


# ---------------------------------------------------------------- which statistics a model runs with
def test_the_shipped_sb3_zip_runs_with_the_statistics_in_rl_zoos_sub_folder():
    from cfr_gym.evaluation.array_policy import load_policy, shipped_folder

    folder = shipped_folder("ppo_parking")
    zoo = folder / "sb3" / "ppo" / "CFRParking-v1_1" / "CFRParking-v1.zip"
    (spec,) = parse_policies(f"zoo={zoo}", [])
    assert spec.label == "zoo (normalised)"
    env = gym.make("CFRParking-v1")
    policy, npz = spec.build(env), load_policy(folder, env)
    for seed in range(3):
        obs, _ = env.reset(seed=seed)
        np.testing.assert_allclose(policy.predict(obs)[0], npz.predict(obs)[0], atol=1e-5, rtol=0)


def test_statistics_beside_a_model_trained_without_normalisation_are_refused(clean_run, tmp_path):
    folder, _, _ = clean_run
    (tmp_path / "model.zip").write_bytes((folder / "model.zip").read_bytes())
    (tmp_path / "vecnormalize.pkl").write_bytes((folder / "vecnormalize.pkl").read_bytes())
    (tmp_path / "config.yml").write_text("normalize: false\n")
    with pytest.raises(ValueError, match=r"trained with normalize: false .* belong to another run"):
        parse_policies(f"mine={tmp_path / 'model.zip'}", [])


# ---------------------------------------------------------------- labels
@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("indiveri,indiveri", r"policy 'indiveri' is given twice"),
        ("zero,signed_polar,zero", r"policy 'zero' is given twice"),
    ],
)
def test_a_policy_given_twice_is_refused(text, message):
    with pytest.raises(ValueError, match=message):
        parse_policies(text, [])


def test_a_model_file_may_not_take_the_label_of_another_policy(clean_run):
    folder, _, _ = clean_run
    for label in ("indiveri", "ppo_parking", "ppo_parking@1"):
        with pytest.raises(ValueError, match=rf"policy '{label}'=.*the label of a model file must be a new name"):
            parse_policies(f"{label}={folder / 'model.zip'}", [])
    with pytest.raises(ValueError, match=r"policy 'mine' is given twice"):
        parse_policies(f"mine={folder / 'model.zip'},mine={folder / 'model.zip'}", [])


# ---------------------------------------------------------------- the shipped (npz) format's bounds and values
def resigned_copy(tmp_path, manifest_change=None, arrays_change=None, weights_bytes=None):
    """A copy of a shipped policy folder, changed, with its hash recomputed (so only the checks can refuse it)."""
    from cfr_gym.evaluation.array_policy import policy_digest, shipped_folder

    source = shipped_folder("ppo_parking")
    folder = tmp_path / "policy"
    folder.mkdir()
    manifest = json.loads((source / "manifest.json").read_text())
    manifest.update(manifest_change or {})
    with np.load(source / "policy.npz") as data:
        arrays = {k: data[k] for k in data.files}
    for name, change in (arrays_change or {}).items():
        change(arrays[name])
    if weights_bytes is None:
        np.savez(folder / "policy.npz", **arrays)
    else:
        (folder / "policy.npz").write_bytes(weights_bytes)
    manifest["sha256"] = policy_digest(manifest, folder / "policy.npz")
    (folder / "manifest.json").write_text(json.dumps(manifest))
    return folder


@pytest.mark.parametrize(
    ("manifest_change", "arrays_change", "message"),
    [
        ({"clip_obs": -10.0}, None, r"manifest\.json: field 'clip_obs' must be a finite number > 0\.0, got -10\.0"),
        ({"epsilon": -1e-8}, None, r"manifest\.json: field 'epsilon' must be a finite number >= 0\.0"),
        ({"normalize_observations": "yes"}, None, r"field 'normalize_observations' must be true or false"),
        (None, {"w1": lambda a: a.__setitem__((0, 0), np.nan)}, r"policy\.npz: array 'w1' holds NaN or infinite"),
        (None, {"obs_var": lambda a: a.__setitem__(3, -0.5)}, r"policy\.npz: array 'obs_var' must hold variances"),
    ],
)
def test_a_signed_manifest_with_nonsense_values_is_refused_naming_the_file_and_field(
    tmp_path, manifest_change, arrays_change, message
):
    from cfr_gym.evaluation.array_policy import load_policy

    folder = resigned_copy(tmp_path, manifest_change, arrays_change)
    with pytest.raises(ValueError, match=message):
        load_policy(folder)


def test_an_npz_header_declaring_a_huge_array_is_refused_before_anything_is_allocated(tmp_path):
    import io

    from cfr_gym.evaluation.array_policy import load_policy

    header = io.BytesIO()
    np.lib.format.write_array_header_2_0(header, {"descr": "<f8", "fortran_order": False, "shape": (64, 2**33)})
    buffer = io.BytesIO()
    with zipfile.ZipFile(buffer, "w") as archive:
        archive.writestr("w0.npy", b"\x93NUMPY\x02\x00" + header.getvalue()[8:] + b"\0" * 64)
    folder = resigned_copy(tmp_path, weights_bytes=buffer.getvalue())
    with pytest.raises(ValueError, match=r"w0\.npy declares shape \(64, 8589934592\): more than the \d+ bytes"):
        load_policy(folder)


def test_a_sparse_8_gb_weights_file_is_refused_before_it_is_hashed(tmp_path):
    from cfr_gym.evaluation.array_policy import load_policy

    folder = resigned_copy(tmp_path)
    with (folder / "policy.npz").open("r+b") as file:
        file.truncate(8 * 2**30)  # sparse: the disk holds nothing more
    with pytest.raises(ValueError, match=r"policy\.npz: 8589934592 bytes, more than the \d+ allowed"):
        load_policy(folder)
