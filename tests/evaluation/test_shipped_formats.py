"""The shipped agents in every published form, and the safe loader's guards."""

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.evaluation.array_policy import ACTION_FIELDS, MAX_LAYERS, load_policy, policy_digest, shipped_policies
from cfr_gym.tasks import current_env_id

SHIPPED = sorted(shipped_policies())


def random_observations(folder, n=200):
    """Observations around the policy's normalisation statistics (and far outside, to exercise clipping)."""
    with np.load(folder / "policy.npz") as data:
        mean, std = data["obs_mean"], np.sqrt(data["obs_var"])
    rng = np.random.default_rng(0)
    return (mean + std * rng.normal(scale=3.0, size=(n, mean.size))).astype(np.float32)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_onnx_export_gives_the_npz_policys_actions(name):
    onnxruntime = pytest.importorskip("onnxruntime")
    folder = shipped_policies()[name]
    obs = random_observations(folder)
    session = onnxruntime.InferenceSession(str(folder / "policy.onnx"), providers=["CPUExecutionProvider"])
    (onnx_actions,) = session.run(["action"], {"observation": obs})
    npz_actions, _ = load_policy(folder).predict(obs)
    np.testing.assert_allclose(onnx_actions, npz_actions, atol=1e-5, rtol=0)
    assert np.abs(npz_actions).max() > 0.1  # the policy does act (the comparison is not of zeros)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_sb3_zip_and_vecnormalize_give_the_npz_policys_actions(name):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    folder = shipped_policies()[name]
    manifest = json.loads((folder / "manifest.json").read_text())
    env_id = current_env_id(manifest["env"])  # trained on -v0: the zoo folder carries this release's id
    zoo = folder / "sb3" / "ppo" / f"{env_id}_1"
    model = PPO.load(zoo / f"{env_id}.zip", device="cpu")
    venv = make_sb3_vec_env(env_id, 1, seed=0, **manifest["env_kwargs"])
    normalizer = VecNormalize.load(str(zoo / env_id / "vecnormalize.pkl"), venv)
    obs = random_observations(folder)
    sb3_actions, _ = model.predict(normalizer.normalize_obs(obs), deterministic=True)
    npz_actions, _ = load_policy(folder).predict(obs)
    np.testing.assert_allclose(sb3_actions, npz_actions, atol=1e-5, rtol=0)
    published = manifest["published"]["sha256"]
    assert set(published) >= {"policy.onnx", f"sb3/ppo/{env_id}_1/{env_id}.zip"}


@pytest.fixture
def copy_of_ppo_parking(tmp_path):
    return shutil.copytree(shipped_policies()["ppo_parking"], tmp_path / "ppo_parking")


def edit_manifest(folder, **changes):
    file = folder / "manifest.json"
    manifest = json.loads(file.read_text())
    manifest.update(changes)
    file.write_text(json.dumps(manifest))
    return manifest


@pytest.mark.parametrize(
    ("field", "value"),
    [("activation", "relu"), ("squash", "tanh"), ("normalize_observations", False), ("clip_obs", 1.0),
     ("epsilon", 1.0), ("env_kwargs", {})],
)  # fmt: skip
def test_editing_any_field_that_changes_the_actions_is_detected(copy_of_ppo_parking, field, value):
    assert field in ACTION_FIELDS
    edit_manifest(copy_of_ppo_parking, **{field: value})
    with pytest.raises(ValueError, match="SHA-256 does not match the manifest"):
        load_policy(copy_of_ppo_parking)


def test_editing_a_field_that_does_not_change_the_actions_is_allowed(copy_of_ppo_parking):
    edit_manifest(copy_of_ppo_parking, training={"note": "edited"})
    load_policy(copy_of_ppo_parking)


def test_a_missing_field_is_named(copy_of_ppo_parking):
    manifest = json.loads((copy_of_ppo_parking / "manifest.json").read_text())
    del manifest["activation"]
    (copy_of_ppo_parking / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=r"missing field\(s\) \['activation'\]"):
        load_policy(copy_of_ppo_parking)


def test_an_absurd_layer_count_is_refused_before_anything_is_read(copy_of_ppo_parking):
    manifest = edit_manifest(copy_of_ppo_parking, layers=100_000_000)
    manifest["sha256"] = policy_digest(manifest, copy_of_ppo_parking / "policy.npz")  # even with a valid hash
    (copy_of_ppo_parking / "manifest.json").write_text(json.dumps(manifest))
    with pytest.raises(ValueError, match=rf"field 'layers' must be an integer in \[1, {MAX_LAYERS}\]"):
        load_policy(copy_of_ppo_parking)


def test_an_oversized_array_file_is_refused(copy_of_ppo_parking, monkeypatch):
    import cfr_gym.evaluation.array_policy as array_policy

    monkeypatch.setattr(array_policy, "MAX_ARRAY_BYTES", 1000)
    with pytest.raises(ValueError, match="more than the 1000 allowed"):
        load_policy(copy_of_ppo_parking)


def test_a_shipped_folder_missing_a_file_is_an_error_naming_it(tmp_path, monkeypatch):
    import cfr_gym.evaluation.array_policy as array_policy

    shipped = tmp_path / "shipped"
    for name in ("ppo_parking", "ppo_path"):
        shutil.copytree(array_policy.shipped_families()[name].folder, shipped / name)
    (shipped / "ppo_path" / "seed_0" / "policy.npz").unlink()
    monkeypatch.setattr(array_policy, "shipped_dir", lambda: shipped)
    with pytest.raises(ValueError, match=r"shipped policy 'ppo_path', seed 0: .* lacks \['policy.npz'\]"):
        array_policy.shipped_policies()
    from cfr_gym.evaluation.policies import default_policy_names

    with pytest.raises(ValueError, match="ppo_path"):
        default_policy_names()


def test_every_shipped_agent_is_in_the_default_benchmark_list():
    from cfr_gym.evaluation.policies import default_policy_names

    assert set(SHIPPED) == {"ppo_parking", "ppo_parking_forward", "ppo_path", "ppo_trajectory"}
    assert set(SHIPPED) <= set(default_policy_names())


def test_the_onnx_policy_drives_the_env():
    onnxruntime = pytest.importorskip("onnxruntime")
    folder = shipped_policies()["ppo_parking"]
    session = onnxruntime.InferenceSession(str(folder / "policy.onnx"), providers=["CPUExecutionProvider"])
    env = gym.make("CFRParking-v1")
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        (action,) = session.run(["action"], {"observation": obs[None].astype(np.float32)})
        obs, *_ = env.step(action[0])
    assert np.all(np.isfinite(obs))


def test_the_default_benchmark_runs_the_plan_then_track_peers_where_ompl_is_installed(monkeypatch):
    import importlib.util

    from cfr_gym.evaluation import policies

    real_find_spec = importlib.util.find_spec
    if real_find_spec("ompl") is not None:
        names = policies.default_policy_names()
        assert {"dubins_track", "reeds_shepp_track"} <= set(names)
        assert names.index("reeds_shepp_track") < names.index("ppo_parking")  # the laws and peers, then the agents
    without_ompl = lambda name, *rest: None if name == "ompl" else real_find_spec(name, *rest)  # noqa: E731
    monkeypatch.setattr(importlib.util, "find_spec", without_ompl)
    assert not {"dubins_track", "reeds_shepp_track"} & set(policies.default_policy_names())
