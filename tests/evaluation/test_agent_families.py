"""A shipped agent is a family of training seeds: the benchmark runs every seed and pools them under one label."""

import json
import shutil

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.evaluation import array_policy
from cfr_gym.evaluation.array_policy import load_policy, policy_digest, shipped_families, shipped_policies
from cfr_gym.evaluation.benchmark import run_benchmark, summarise
from cfr_gym.evaluation.fair import motion_class_of
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.scenarios import suite


def _copy_policy(source, target, **env_kwargs):
    """A copy of a policy folder; ``env_kwargs`` added to its manifest (and its hash recomputed)."""
    shutil.copytree(source, target, ignore=shutil.ignore_patterns("sb3", "*.onnx", "MODEL_CARD.md"))
    if env_kwargs:
        manifest_file = target / "manifest.json"
        manifest = json.loads(manifest_file.read_text())
        manifest["env_kwargs"] = {**manifest.get("env_kwargs", {}), **env_kwargs}
        manifest["sha256"] = policy_digest(manifest, target / "policy.npz")
        manifest_file.write_text(json.dumps(manifest))
    return target


@pytest.fixture
def family_dir(tmp_path, monkeypatch):
    """A shipped folder holding ``fam`` (seeds 3 and 7, default 7) and a single-seed ``solo``."""
    source = shipped_policies()["ppo_parking"]
    shipped = tmp_path / "shipped"
    family = shipped / "fam"
    family.mkdir(parents=True)
    for seed in (3, 7):
        _copy_policy(source, family / f"seed_{seed}")
    (family / "family.json").write_text(
        json.dumps({"format": "cfr-gym-policy-family", "default_seed": 7, "seeds": {"3": "seed_3", "7": "seed_7"}})
    )
    (family / "MODEL_CARD.md").write_text("# fam\n")
    solo = _copy_policy(source, shipped / "solo")
    (solo / "MODEL_CARD.md").write_text("# solo\n")
    monkeypatch.setattr(array_policy, "shipped_dir", lambda: shipped)
    return shipped


def test_a_family_lists_its_seeds_and_its_folder_loads_the_default_seed(family_dir):
    families = shipped_families()
    assert sorted(families) == ["fam", "solo"]
    assert sorted(families["fam"].seeds) == [3, 7]
    assert families["fam"].default_folder == family_dir / "fam" / "seed_7"
    assert shipped_policies()["fam"] == family_dir / "fam" / "seed_7"
    default = load_policy(family_dir / "fam")
    assert default.manifest["sha256"] == load_policy(family_dir / "fam" / "seed_7").manifest["sha256"]


def test_a_missing_seed_folder_or_an_unknown_seed_is_refused_by_name(family_dir):
    with pytest.raises(ValueError, match="no training seed 5; seeds: \\[3, 7\\]"):
        array_policy.shipped_folder("fam@5")
    with pytest.raises(ValueError, match="must be a number"):
        array_policy.shipped_folder("fam@x")
    (family_dir / "fam" / "seed_3" / "policy.npz").unlink()
    with pytest.raises(ValueError, match=r"seed 3.*lacks \['policy.npz'\]"):
        shipped_families()


def test_the_benchmark_runs_every_seed_of_a_family_and_pools_them_under_its_name(family_dir):
    specs = parse_policies("fam,fam@3,solo", [])
    assert [(s.label, s.target, s.seed_run) for s in specs] == [
        ("fam", "fam@3", 3), ("fam", "fam@7", 7), ("fam@3", "fam@3", None), ("solo", "solo", None)
    ]  # fmt: skip
    scenarios = [s for s in suite("quick") if s.task == "parking"]
    episodes = run_benchmark(scenarios, specs, workers=1, progress=False)
    pooled = [e for e in episodes if e["policy"] == "fam"]
    assert sorted((e["seed_run"], e["scenario"]) for e in pooled) == sorted(
        (seed, s.name) for seed in (3, 7) for s in scenarios
    )
    assert all("seed_run" not in e for e in episodes if e["policy"] != "fam")
    summary = summarise(episodes)["parking"]
    assert summary["fam"]["success"]["n"] == 2 * len(scenarios)
    assert summary["fam@3"]["success"]["n"] == len(scenarios)


def test_the_seed_statistics_take_one_run_per_training_seed(family_dir):
    pytest.importorskip("ompl")
    from cfr_gym.evaluation.statistics import score_matrices

    scenarios = [s for s in suite("quick") if s.task == "parking"]
    episodes = run_benchmark(scenarios, parse_policies("fam,solo", []), workers=1, progress=False)
    matrices = score_matrices(episodes)
    assert matrices["fam"].shape == (2, len(scenarios))
    assert matrices["solo"].shape == (1, len(scenarios))


def test_a_forward_only_policy_never_reverses_wherever_it_runs(family_dir, tmp_path):
    forward = load_policy(_copy_policy(family_dir / "solo", tmp_path / "fwd", forward_only=True))
    reversing = load_policy(family_dir / "solo")
    assert forward.action_space.low.tolist() == [0.0, -1.0]
    assert reversing.action_space.low.tolist() == [-1.0, -1.0]
    env = gym.make("CFRParking-v1")  # the unrestricted env: the policy keeps its own class
    observations = np.stack([env.reset(seed=s)[0] for s in range(64)])
    a_forward, a_reversing = forward.predict(observations)[0], reversing.predict(observations)[0]
    assert np.any(a_reversing[:, 0] < 0.0)  # the reversing agent does back up from some starts
    assert np.all(a_forward[:, 0] >= 0.0)
    np.testing.assert_array_equal(a_forward[:, 0], np.maximum(a_reversing[:, 0], 0.0))
    np.testing.assert_array_equal(a_forward[:, 1], a_reversing[:, 1])

    class Spec:
        kind = "shipped"

    assert motion_class_of(Spec(), forward, env) == "forward"
    assert motion_class_of(Spec(), reversing, env) == "reversing"


def test_a_run_ships_its_best_evaluated_policy_unless_its_final_one_is_asked_for(tmp_path):
    from cfr_gym.agents.ship import chosen_policy

    run = tmp_path / "run"
    for name in ("best_policy", "policy"):
        (run / name).mkdir(parents=True)
        (run / name / "manifest.json").write_text("{}")
    assert chosen_policy(run) == run / "best_policy"
    assert chosen_policy(run, "final") == run / "policy"
    (run / "best_policy" / "manifest.json").unlink()
    assert chosen_policy(run) == run / "policy"
    with pytest.raises(ValueError, match="choice must be 'best' or 'final'"):
        chosen_policy(run, "latest")


def test_every_shipped_agent_is_a_family_of_at_least_three_seeds_that_the_benchmark_expands():
    families = shipped_families()
    assert {"ppo_parking", "ppo_parking_forward", "ppo_path"} <= set(families)
    for name, family in families.items():
        assert len(family.seeds) >= 3, name
        specs = parse_policies(name, [])
        assert [s.label for s in specs] == [name] * len(family.seeds)
        assert sorted(s.seed_run for s in specs) == sorted(family.seeds)
        digests = {load_policy(folder).manifest["sha256"] for folder in family.seeds.values()}
        assert len(digests) == len(family.seeds), f"{name}: two seeds ship the same policy"


def test_the_forward_only_family_is_in_the_forward_class():
    for folder in shipped_families()["ppo_parking_forward"].seeds.values():
        policy = load_policy(folder)
        assert policy.action_space.low[0] == 0.0
        assert motion_class_of(None, policy) == "forward"


#: thesis-suite scenarios every training seed of each family was measured to pass (the main command's
#: run, seeds pooled: ppo_parking 44 of 48, ppo_parking_forward 28 of 48, ppo_path 9 of 9): a floor that
#: fails if re-training or a simulator change makes a seed lose one
FAMILY_SCENARIOS = {
    "ppo_parking": ["park-phi0pi/4-theta3pi/4", "park-phi2pi/4-theta5pi/4", "park-phi4pi/4-theta7pi/4"],
    "ppo_parking_forward": ["park-phi2pi/4-theta5pi/4", "park-phi4pi/4-theta1pi/4", "park-phi6pi/4-theta1pi/4"],
    "ppo_path": ["path-line", "path-sine", "path-circle"],
}


#: the families trained on physics v2 that lose a floor scenario on the loaded robot (physics v3),
#: measured: kept as strict expected failures until they are re-trained on it
TRAINED_ON_V2_LOSES = {
    "ppo_parking": "on physics v3 seed 0 no longer parks park-phi4pi/4-theta7pi/4 (trained on v2)",
    "ppo_parking_forward": "on physics v3 seeds 1 and 2 no longer park park-phi2pi/4-theta5pi/4 (trained on v2)",
}


@pytest.mark.parametrize(
    "name",
    [
        pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=TRAINED_ON_V2_LOSES[name]))
        if name in TRAINED_ON_V2_LOSES
        else name
        for name in sorted(FAMILY_SCENARIOS)
    ],
)
def test_every_seed_of_each_family_parks_or_follows_on_thesis_scenarios(name):
    scenarios = [s for s in suite("thesis") if s.name in FAMILY_SCENARIOS[name]]
    assert len(scenarios) == 3
    episodes = run_benchmark(scenarios, parse_policies(name, []), workers=1, progress=False)
    seeds = set(shipped_families()[name].seeds)
    assert {e["seed_run"] for e in episodes} == seeds and len(episodes) == 3 * len(seeds)
    failed = [(e["scenario"], e["seed_run"]) for e in episodes if e["metrics"]["success"] != 1.0]
    assert not failed, failed


def test_the_trajectory_family_tracks_the_circle_with_the_seeds_that_learned_it():
    # measured: seeds 0 and 2 track all 17 trajectory references, seed 1 two of them (docs/training.md)
    scenarios = [s for s in suite("trajectory") if s.name == "track-circle-left"]
    policies = parse_policies("ppo_trajectory@0,ppo_trajectory@2", [])
    episodes = run_benchmark(scenarios, policies, workers=1, progress=False)
    assert len(episodes) == 2
    for episode in episodes:
        assert episode["metrics"]["success"] == 1.0, episode["policy"]
        assert episode["metrics"]["rms_position_error"] < 0.03, episode["policy"]  # 12.5 and 24.7 mm measured
