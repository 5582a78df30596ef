"""The numbers mean what they say: the normalised score is defined everywhere, intervals do not drift."""

import math

import numpy as np
import pytest

from cfr_gym.evaluation import benchmark as bench
from cfr_gym.evaluation import scenario_from_dict
from cfr_gym.evaluation.metrics import aggregate, bootstrap_interval
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.statistics import normalised_score

PARK = {"name": "p", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0], "max_seconds": 3,
        "seed": 0}  # fmt: skip


def test_the_score_is_capped_at_one_and_undefined_for_a_start_at_the_goal():
    assert normalised_score(True, 0.05, 7.15) == 1.0  # succeeding inside the tolerance before the exact-pose bound
    assert normalised_score(True, 20.0, 10.0) == 0.5
    with pytest.raises(ValueError, match=r"bound_time must be a finite number > 0 \[s\], got 0\.0: a start at"):
        normalised_score(True, 1.0, 0.0)


def test_a_start_inside_the_success_region_is_marked_and_left_out_of_the_score():
    pytest.importorskip("ompl")
    pytest.importorskip("rliable")
    runs = [scenario_from_dict({**PARK, "name": name, "start_pose": start}) for name, start in
            (("at-goal", [0.0, 0.0, 0.0]), ("inside", [0.01, 0.0, 0.05]), ("away", [-1.0, 0.5, 0.0]))]  # fmt: skip
    episodes = bench.run_benchmark(runs, parse_policies("zero,indiveri", []), progress=False)
    for e in episodes:
        inside = e["scenario"] != "away"
        assert e["metrics"].get("start_in_success_region") == (1.0 if inside else None)
        assert math.isnan(e["metrics"]["score"]) == inside
        assert 0.0 <= e["metrics"]["score"] <= 1.0 or inside
    section = bench.score_section(episodes)
    assert "| zero | forward | 1 x 1 | 0.00 (0.00-0.00) |" in section  # the do-nothing policy scores 0
    assert "Left out" not in section


def test_a_parking_scenario_with_a_random_start_keeps_the_summary(tmp_path):
    runs = [scenario_from_dict({**PARK, "name": "random", "start_pose": None}), scenario_from_dict(PARK)]
    episodes = bench.run_benchmark(runs, parse_policies("zero", []), progress=False)
    markdown = bench.write_outputs(tmp_path, "mine", 0, episodes, runs, plots=False)
    assert "| zero |" in markdown and (tmp_path / "results.json").is_file()


def test_intervals_do_not_depend_on_the_order_the_episodes_arrive_in():
    rng = np.random.default_rng(3)
    rows = [{"x": float(v)} for v in rng.normal(size=40)]
    assert aggregate(rows) == aggregate(rows[::-1]) == aggregate(rows[5:] + rows[:5])
    assert bootstrap_interval(np.arange(9.0)) == bootstrap_interval(np.arange(9.0)[::-1])


def test_the_rliable_intervals_are_the_same_from_run_to_run():
    pytest.importorskip("rliable")
    from cfr_gym.evaluation.statistics import iqm_intervals, performance_profiles

    scores = np.random.default_rng(1).uniform(0, 1, (3, 20))
    assert iqm_intervals({"a": scores}, reps=300) == iqm_intervals({"a": scores}, reps=300)
    assert iqm_intervals({"b": scores[:1]}, reps=300) == iqm_intervals({"b": scores[:1]}, reps=300)
    _, first = performance_profiles({"a": scores}, [0.2, 0.5], reps=100)
    _, again = performance_profiles({"a": scores}, [0.2, 0.5], reps=100)
    assert np.array_equal(first["a"], again["a"])


def test_the_episode_runner_hands_a_recurrent_policys_state_back():
    import gymnasium as gym

    from cfr_gym.evaluation.runner import run_episode

    class Counting:
        """Returns as its state the number of steps it has seen: a recurrent policy's memory."""

        seen: list

        def __init__(self):
            self.seen = []

        def predict(self, observation, state=None, episode_start=None, deterministic=True):
            self.seen.append(state)
            return np.zeros(2, dtype=np.float32), (0 if state is None else state) + 1

    policy = Counting()
    run_episode(gym.make("CFRParking-v1"), policy, seed=0, max_steps=5)
    assert policy.seen == [None, 1, 2, 3, 4]
