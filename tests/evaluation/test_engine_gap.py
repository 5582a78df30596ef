"""``cfr-gym engine-gap``: two engines' runs of one benchmark, compared episode by episode."""

import json

import pytest

from cfr_gym.cli import main
from cfr_gym.evaluation.engine_gap import engine_gap, format_gap, read_results


def episode(policy, scenario, success, time=None, seed_run=None):
    metrics = {"success": success, "time_to_success": time}
    return {"policy": policy, "scenario": scenario, "seed_run": seed_run, "metrics": metrics}


def run(engine, episodes, physics=3):
    return {"engine": engine, "physics_version": physics, "episodes": episodes}


FAST = run("fast", [episode("law", "a", True, 10.0), episode("law", "b", True, 20.0), episode("law", "c", False),
                    episode("agent", "a", True, 8.0, 0), episode("agent", "a", True, 9.0, 1)])  # fmt: skip
MUJOCO = run("mujoco", [episode("law", "a", True, 10.5), episode("law", "b", False), episode("law", "c", True, 30.0),
                        episode("agent", "a", True, 8.0, 0)])  # fmt: skip


def test_outcomes_are_matched_by_policy_scenario_and_seed():
    law, agent = engine_gap(FAST, MUJOCO)
    assert (law.policy, law.episodes, law.success_a, law.success_b, law.flips) == ("law", 3, 2, 2, 2)
    # only scenario a succeeds on both: 10.0 s against 10.5 s
    assert law.time_change_mean == pytest.approx(0.5) and law.time_change_max_percent == pytest.approx(5.0)
    assert (agent.episodes, agent.flips, agent.unmatched) == (1, 0, 1)  # seed 1 ran on the fast engine only
    assert agent.time_change_mean == 0.0


def test_the_table_says_the_success_difference_per_16_and_the_flips():
    table = format_gap(engine_gap(FAST, MUJOCO), "fast", "mujoco").splitlines()
    assert table[0].startswith("| policy | episodes | success, fast | success, mujoco | success difference per 16")
    assert table[2] == "| law | 3 | 2 | 2 | 0.00 | 2 | +0.50 s mean, at most 5.0 % | 0 |"


def test_runs_of_different_physics_are_refused():
    with pytest.raises(ValueError, match="different physics versions"):
        engine_gap(FAST, run("mujoco", MUJOCO["episodes"], physics=2))


def test_the_command_reads_two_finished_folders_and_refuses_others(tmp_path, capsys):
    for name, data in (("fast", FAST), ("mujoco", MUJOCO)):
        (tmp_path / name).mkdir()
        (tmp_path / name / "results.json").write_text(json.dumps(data))
    assert main(["engine-gap", "--fast", str(tmp_path / "fast"), "--mujoco", str(tmp_path / "mujoco")]) == 0
    assert "| law | 3 | 2 | 2 |" in capsys.readouterr().out
    (tmp_path / "unfinished").mkdir()
    with pytest.raises(ValueError, match=r"holds no results\.json: not a finished benchmark"):
        read_results(tmp_path / "unfinished")
    assert main(["engine-gap", "--fast", str(tmp_path / "fast"), "--mujoco", str(tmp_path / "fast")]) != 0
