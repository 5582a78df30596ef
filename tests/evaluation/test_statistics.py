"""The aggregates on synthetic scores with known answers, and the IQM equal to rliable's to the last bit."""

import math

import numpy as np
import pytest

from cfr_gym.evaluation.statistics import _seeded as seeded_global_generator
from cfr_gym.evaluation.statistics import (
    incomplete_scores,
    iqm,
    iqm_intervals,
    normalised_score,
    performance_profiles,
    probability_of_improvement,
    score_matrices,
)


def test_normalised_score_is_bound_over_achieved_and_zero_on_failure():
    assert normalised_score(True, 20.0, 10.0) == 0.5
    assert normalised_score(False, 20.0, 10.0) == 0.0
    with pytest.raises(ValueError, match="bound_time"):
        normalised_score(True, 20.0, math.nan)
    with pytest.raises(ValueError, match="achieved_time"):
        normalised_score(True, 0.0, 10.0)


def test_iqm_is_the_mean_of_the_middle_half():
    scores = np.arange(100, dtype=float)[None, :]  # one run, 100 tasks: 0 ... 99
    assert iqm(scores) == pytest.approx(np.mean(np.arange(25, 75)))  # 49.5
    # outliers in the outer quartiles do not move it
    wild = scores.copy()
    wild[0, :10] = -1e6
    wild[0, -10:] = 1e6
    assert iqm(wild) == pytest.approx(49.5)


def test_iqm_interval_contains_the_value_and_shrinks_with_more_seeds():
    rng = np.random.default_rng(0)
    few = rng.normal(0.6, 0.1, (3, 20))
    many = rng.normal(0.6, 0.1, (30, 20))
    a, b = iqm_intervals({"few": few, "many": many}, reps=500).values()
    for est in (a, b):
        assert est.low <= est.value <= est.high
        assert est.low < 0.6 < est.high
    assert (b.high - b.low) < (a.high - a.low)


def test_the_iqm_and_its_intervals_equal_rliables_to_the_last_bit():
    rliable = pytest.importorskip("rliable.library")
    from rliable import metrics

    rng = np.random.default_rng(1)
    for shape in ((1, 50), (3, 50), (5, 7)):  # one run: the tasks are resampled too
        scores = rng.uniform(0, 1, shape) * (rng.uniform(0, 1, shape) > 0.3)
        with seeded_global_generator(0):  # rliable draws from NumPy's global generator
            point, ci = rliable.get_interval_estimates(
                {"x": scores}, lambda x: np.array([metrics.aggregate_iqm(x)]), reps=400, confidence_interval_size=0.95,
                task_bootstrap=shape[0] == 1, random_state=np.random.RandomState(0),
            )  # fmt: skip
        ours = iqm_intervals({"x": scores}, reps=400, seed=0)["x"]
        assert (ours.value, ours.low, ours.high) == (point["x"][0], ci["x"][0, 0], ci["x"][1, 0])


def test_bad_bootstrap_settings_are_refused():
    with pytest.raises(ValueError, match="reps must be an integer >= 1"):
        iqm_intervals({"x": np.ones((1, 4))}, reps=0)
    with pytest.raises(ValueError, match=r"level must lie in \(0, 1\)"):
        iqm_intervals({"x": np.ones((1, 4))}, level=1.0)


def test_probability_of_improvement_known_cases():
    pytest.importorskip("rliable")
    a = np.full((5, 10), 0.8)
    b = np.full((5, 10), 0.4)
    assert probability_of_improvement(a, b, reps=200).value == pytest.approx(1.0)
    assert probability_of_improvement(b, a, reps=200).value == pytest.approx(0.0)
    assert probability_of_improvement(a, a, reps=200).value == pytest.approx(0.5)  # ties count half
    # A better on 3 of 4 scenarios, by every seed: P = 3/4
    x = np.array([[1.0, 1.0, 1.0, 0.0]] * 4)
    y = np.array([[0.5, 0.5, 0.5, 0.5]] * 4)
    assert probability_of_improvement(x, y, reps=200).value == pytest.approx(0.75)


def test_performance_profile_is_the_fraction_above_tau():
    pytest.importorskip("rliable")
    scores = np.array([[0.1, 0.3, 0.5, 0.7, 0.9]])
    profiles, _ = performance_profiles({"p": scores}, [0.0, 0.4, 0.8, 1.0], reps=50)
    assert profiles["p"] == pytest.approx([1.0, 0.6, 0.2, 0.0])


def test_score_matrices_arrange_runs_by_scenario():
    episodes = [
        {"policy": "a", "scenario": s, "seed_run": r, "metrics": {"score": 10 * r + k}}
        for r in (0, 1)
        for k, s in enumerate(["s0", "s1", "s2"])
    ]
    episodes.append({"policy": "b", "scenario": "s0", "metrics": {"score": 1.0}})  # incomplete: left out
    matrices = score_matrices(episodes)
    assert list(matrices) == ["a"]
    assert matrices["a"].tolist() == [[0, 1, 2], [10, 11, 12]]
    assert incomplete_scores(episodes) == {"b": "2 of 3 (run, scenario) cells missing"}


def test_the_score_section_names_a_policy_it_leaves_out():
    from cfr_gym.evaluation.benchmark import score_section

    episodes = [
        {"policy": "a", "scenario": s, "motion_class": "forward", "metrics": {"score": 0.5 + 0.1 * k}}
        for k, s in enumerate(["s0", "s1", "s2", "s3"])
    ]
    episodes.append({"policy": "b", "scenario": "s0", "metrics": {"score": 1.0}})
    section = score_section(episodes)
    assert "| a | forward | 1 x 4 |" in section
    assert "- b: 3 of 4 (run, scenario) cells missing" in section
