"""The achievable limit of a parking scenario: feasible under the robot's limits, never below the bound, cached."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.evaluation.achievable import (
    CACHE_FILE,
    ENVELOPE_STEP,
    INTERVALS,
    TRACTION_TARGET,
    RobotLimits,
    cache_key,
    cached_achievable_time,
    drive_peak_traction,
    solve_achievable_trajectory,
    solve_in_envelope,
)
from cfr_gym.evaluation.scenarios import suite, suite_names
from cfr_gym.paths.bounded_curvature import parking_bound
from cfr_gym.sim import SimConfig

pytest.importorskip("ompl", reason="the lower bound needs OMPL (the bench extra)")

CACHE = json.loads(CACHE_FILE.read_text())


def fixed_start_parking_scenarios():
    seen = {}
    for name in suite_names():
        for scenario in suite(name):
            if scenario.task == "parking" and scenario.start_pose is not None:
                seen[scenario.name] = scenario
    return list(seen.values())


def test_the_limits_are_the_default_robots():
    env = gym.make("CFRParking-v1")
    assert RobotLimits.of_env(env) == RobotLimits()
    assert RobotLimits().psi_rate == SimConfig().deflection_rate_limit
    assert RobotLimits().c_max == pytest.approx(env.unwrapped.action_scaling.c_max, rel=1e-12)
    assert CACHE["limits"] == {k: getattr(RobotLimits(), k) for k in CACHE["limits"]}
    settings = (CACHE["intervals"], CACHE["traction_target"], CACHE["envelope_step"])
    assert settings == (INTERVALS, TRACTION_TARGET, ENVELOPE_STEP)  # the cache was built by this code


def test_every_fixed_start_parking_scenario_is_cached_for_both_classes():
    scenarios = fixed_start_parking_scenarios()
    assert len(scenarios) >= 66  # the thesis suite's 16 and the standard suite's 50
    for scenario in scenarios:
        goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
        for motion_class in ("forward", "reversing"):
            assert cache_key(scenario.start_pose, goal, RobotLimits(), motion_class) in CACHE["entries"], scenario.name


def test_the_achievable_time_never_lies_below_the_lower_bound():
    limits = RobotLimits()
    ratios = []
    for scenario in fixed_start_parking_scenarios():
        goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
        for motion_class in ("forward", "reversing"):
            entry = CACHE["entries"][cache_key(scenario.start_pose, goal, limits, motion_class)]
            assert entry["time"] is not None, entry.get("error")  # every scenario has its limit
            bound = parking_bound(scenario.start_pose, goal, limits.u_max, limits.c_max, motion_class).time
            assert entry["lower_bound"] == pytest.approx(bound, rel=1e-9)  # the bound, recomputed
            assert entry["time"] >= bound, (scenario.name, motion_class)
            assert entry["peak_traction"] <= TRACTION_TARGET, (scenario.name, motion_class)
            ratios.append(entry["time"] / bound)
    # starting and ending at rest with a finite bending rate costs something on every start
    assert min(ratios) > 1.0


def test_a_solved_trajectory_keeps_every_limit_and_arrives_at_rest():
    pytest.importorskip("casadi")
    limits = RobotLimits()
    start = (-2.0, 1.0, 1.5)
    for motion_class in ("forward", "reversing"):
        solved = solve_achievable_trajectory(start, (0.0, 0.0, 0.0), limits, motion_class)
        states, controls = solved.states, solved.controls
        low = 0.0 if motion_class == "forward" else -limits.u_max
        assert np.all(states[:, 3] >= low - 1e-7) and np.all(states[:, 3] <= limits.u_max + 1e-7)
        assert np.all(np.abs(states[:, 4]) <= limits.psi_max + 1e-7)
        assert np.all(np.abs(controls[:, 0]) <= limits.accel + 1e-7)
        assert np.all(np.abs(controls[:, 1]) <= limits.psi_rate + 1e-7)
        # the controls, integrated again on a grid 20 times finer, land on the goal at rest
        z = np.array([*start, 0.0, 0.0])
        h = solved.step / 20
        for a, w in controls:
            for _ in range(20):
                c = 2.0 * z[4] / (limits.length * math.cos(z[4]))
                z = z + h * np.array([z[3] * math.cos(z[2]), z[3] * math.sin(z[2]), z[3] * c, a, w])
        assert math.hypot(z[0], z[1]) < 0.01 and abs(math.remainder(z[2], math.tau)) < 0.01 and abs(z[3]) < 1e-6
        assert abs(z[4]) < 1e-6  # the frame straight again
        assert solved.result.peak_traction <= TRACTION_TARGET
        assert drive_peak_traction(solved, start, limits) == solved.result.peak_traction


def test_a_trajectory_that_loads_the_wheels_past_grip_is_solved_again_inside_a_tighter_envelope():
    pytest.importorskip("casadi")
    start, limits = (1.0, 1.0, 3.0), RobotLimits()
    unchecked = solve_in_envelope(start, limits, "reversing")
    assert drive_peak_traction(unchecked, start, limits) > TRACTION_TARGET  # the limits alone are not enough here
    checked = solve_achievable_trajectory(start, (0.0, 0.0, 0.0), limits, "reversing").result
    assert checked.envelope < 1.0 and checked.peak_traction <= TRACTION_TARGET
    assert checked.time > unchecked.result.time  # staying inside grip costs time


def test_a_fresh_solve_reproduces_the_cached_time():
    pytest.importorskip("casadi")
    scenario = fixed_start_parking_scenarios()[0]
    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    entry = CACHE["entries"][cache_key(scenario.start_pose, goal, RobotLimits(), "reversing")]
    fresh = solve_achievable_trajectory(scenario.start_pose, goal, RobotLimits(), "reversing").result
    assert fresh.time == pytest.approx(entry["time"], rel=1e-6)
    assert cached_achievable_time(scenario.start_pose, goal, RobotLimits(), "reversing") == entry["time"]


@pytest.mark.parametrize(
    ("field", "value"), [("u_max", 0.0), ("accel", -1.0), ("psi_rate", math.inf), ("psi_max", 2.0)]
)
def test_bad_limits_are_refused_by_name(field, value):
    with pytest.raises(ValueError, match=f"RobotLimits.{field}"):
        RobotLimits(**{field: value})


def test_a_start_on_the_goal_is_refused():
    pytest.importorskip("casadi")
    with pytest.raises(ValueError, match="is the goal"):
        solve_achievable_trajectory((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), RobotLimits(), "forward")


def test_the_benchmark_reports_each_parking_episode_against_its_achievable_limit():
    from cfr_gym.evaluation.benchmark import run_benchmark
    from cfr_gym.evaluation.policies import parse_policies

    scenarios = [s for s in suite("thesis") if s.task == "parking"][:3]
    episodes = run_benchmark(scenarios, parse_policies("indiveri", []), workers=1, progress=False)
    parked = 0
    for episode in episodes:
        m = episode["metrics"]
        scenario = next(s for s in scenarios if s.name == episode["scenario"])
        key = cache_key(scenario.start_pose, (0.0, 0.0, 0.0), RobotLimits(), "forward")  # indiveri's class
        assert m["achievable_time"] == CACHE["entries"][key]["time"]
        assert m["achievable_time"] >= m["bound_time"]
        if m["success"]:
            parked += 1
            assert m["time_over_achievable"] == pytest.approx(m["time_to_success"] / m["achievable_time"])
            assert m["time_over_achievable"] <= m["time_ratio"]  # the achievable time is never below the bound
        else:
            assert math.isnan(m["time_over_achievable"])
    assert parked >= 1
