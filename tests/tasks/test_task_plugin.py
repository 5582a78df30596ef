"""A task registered from outside the package is taken by every part that loops over tasks, with no edit.

The beacon task (``tests/tasks/plugins/beacon_task.py``) has a trivial NumPy kernel; registered with
``cfr_gym.register_task``, it gets its ids and both env classes, and the conformance checks over
every id, the benchmark, ``evaluate``, ``soak``, ``speed`` and the docs generator take it.
"""

import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym
from cfr_gym import tasks

PLUGINS = Path(__file__).parent / "plugins"
sys.path.insert(0, str(PLUGINS))
import beacon_task  # noqa: E402


@pytest.fixture
def beacon():
    """The beacon task registered for one test, then taken out of the registry again."""
    spec = beacon_task.register()
    yield spec
    tasks.remove_task(spec.name)


def test_registering_a_task_gives_its_ids_and_both_env_classes(beacon):
    from gymnasium.utils.env_checker import check_env

    assert tasks.task_of("CFRBeaconTest-v1") is beacon
    env = gym.make("CFRBeaconTest-v1")
    check_env(env.unwrapped, skip_render_check=True)
    envs = gym.make_vec("CFRBeaconTest-v1", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (3, env.observation_space.shape[0])


def test_a_task_name_or_id_cannot_be_taken_twice(beacon):
    from dataclasses import replace

    with pytest.raises(ValueError, match="a task named 'beacon' is already registered"):
        cfr_gym.register_task(replace(beacon, env_id="CFRBeaconOther-v1"))
    with pytest.raises(ValueError, match=r"ids \['CFRParking-v1'\] are already registered"):
        cfr_gym.register_task(replace(beacon, name="other", env_id="CFRParking-v1"))


def test_the_checks_over_every_id_take_a_registered_task_with_no_edit(tmp_path):
    # the conformance modules, collected with the beacon task registered first (tests/conftest.py)
    files = ["tests/envs/test_envs_common.py", "tests/envs/test_vector_env.py", "tests/envs/test_clients.py"]
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--basetemp={tmp_path}", "-k", "Beacon"]
    done = subprocess.run(
        [*command, *files],
        cwd=Path(__file__).parents[2],
        env={**os.environ, "CFR_GYM_TEST_PLUGIN_TASKS": "1"},
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    passed = int(done.stdout.strip().splitlines()[-1].split(" passed")[0].split()[-1])
    assert passed >= 30  # the checkers, seeding, bad input, vector-env equality, autoreset modes, clients


def test_the_benchmark_runs_a_registered_task_and_reports_it(beacon):
    from cfr_gym.evaluation.benchmark import run_benchmark, summarise, summary_markdown
    from cfr_gym.evaluation.policies import parse_policies
    from cfr_gym.evaluation.scenarios import suite, suite_names

    assert "beacon" in suite_names()
    policies = parse_policies("head_for_beacon,zero", [])
    episodes = run_benchmark(suite("beacon"), policies, progress=False)
    assert {(e["task"], e["policy"]) for e in episodes} == {("beacon", "head_for_beacon"), ("beacon", "zero")}
    table = summary_markdown(summarise(episodes), "beacon")
    assert "## Beacon" in table and "final [m]" in table
    closer = [e["metrics"]["final_distance"] for e in episodes if e["policy"] == "head_for_beacon"]
    still = [e["metrics"]["final_distance"] for e in episodes if e["policy"] == "zero"]
    assert max(closer) < min(still)  # the task's own policy drove towards the beacon


def test_evaluate_runs_a_registered_task(beacon, capsys):
    from cfr_gym.cli import main

    assert main(["evaluate", "--policy", "head_for_beacon", "--env", "CFRBeaconTest-v1", "--suite", "beacon"]) == 0
    assert "Beacon" in capsys.readouterr().out


def test_soak_plans_and_runs_a_registered_task(beacon):
    from cfr_gym.soak import soak, soak_plan

    planned = {(env_id, policy) for env_id, policy, _, _ in soak_plan(100)}
    assert {("CFRBeaconTest-v1", "random"), ("CFRBeaconTest-v1", "head_for_beacon")} <= planned
    result = soak("CFRBeaconTest-v1", "head_for_beacon", 200, num_envs=8)
    assert result.anomalies == [] and result.steps >= 200


def test_speed_measures_a_registered_task(beacon, monkeypatch):
    from cfr_gym import speed

    measured = []

    def fake(kind):
        def rate(env_id=None, *args, **kwargs):
            measured.append((kind, env_id))
            return speed.SpeedResult(f"{kind} {env_id}", 1.0, "env-steps/s", 1, 0.0)

        return rate

    monkeypatch.setattr(speed, "env_rate", fake("single"))
    monkeypatch.setattr(speed, "vector_env_rate", fake("vector"))
    monkeypatch.setattr(speed, "simulator_rate", fake("simulator"))
    monkeypatch.setattr(speed, "highway_parking_rate", lambda **kwargs: None)
    monkeypatch.setattr(speed, "sb3_ppo_rate", lambda **kwargs: None)
    speed.run_speed_suite(quick=True)
    assert ("single", "CFRBeaconTest-v1") in measured and ("vector", "CFRBeaconTest-v1") in measured


def test_the_docs_generator_documents_a_registered_task(beacon):
    from cfr_gym.envs.docs import environments_markdown

    page = environments_markdown()
    assert "## CFRBeaconTest-v1" in page and "Drive towards a beacon" in page
    assert "| `beacon_distance` | float64 scalar | true distance from O to the beacon [m] |" in page


def test_a_removed_task_is_gone_from_the_registry(beacon):
    tasks.remove_task("beacon")
    with pytest.raises(ValueError, match="unknown env id 'CFRBeaconTest-v1'"):
        tasks.task_of("CFRBeaconTest-v1")
    assert np.all([name != "beacon" for name in tasks.TASKS])
