"""Parking: drive to a goal pose and stop there (the thesis's point stabilisation, chapter IV).

The env is :mod:`cfr_gym.tasks.parking.env`, the metrics :func:`cfr_gym.tasks.parking.metrics.parking_metrics`,
the bound and fair time limit :mod:`cfr_gym.evaluation.fair`.
"""

from __future__ import annotations

import math

from cfr_gym.tasks.spec import TaskSpec

_HERE = "cfr_gym.tasks.parking"

TASK = TaskSpec(
    name="parking",
    title="Parking",
    env_id="CFRParking-v1",
    goal_env_id="CFRParkingGoal-v1",
    module=f"{_HERE}.env",
    env_class="CFRParkingEnv",
    vector_class="CFRParkingVectorEnv",
    goal_env_class="CFRParkingGoalEnv",
    goal_vector_class="CFRParkingGoalVectorEnv",
    max_episode_steps=1200,  # 60 s at the default 20 Hz
    metrics=f"{_HERE}.metrics:parking_metrics",
    columns=(
        ("success", "success rate", 1.0, "{:.2f}"),
        ("final_position_error", "final error [cm]", 100.0, "{:.2f}"),
        ("final_heading_error", "final heading [deg]", 180.0 / math.pi, "{:.1f}"),
        ("time_to_success", "time to goal [s]", 1.0, "{:.1f}"),
        ("path_length", "path [m]", 1.0, "{:.2f}"),
        ("reversals", "reversals", 1.0, "{:.1f}"),
        ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
        # against the bound of the policy's motion class (cfr_gym.evaluation.fair)
        ("time_ratio", "time / bound", 1.0, "{:.2f}"),
        ("length_ratio", "path / bound", 1.0, "{:.2f}"),
        # against the achievable limit (cfr_gym.evaluation.achievable): a locally optimal time, not a bound
        ("time_over_achievable", "time / achievable", 1.0, "{:.2f}"),
        ("score", "score", 1.0, "{:.2f}"),
        ("slip_distance", "contact slide [mm]", 1000.0, "{:.1f}"),
        ("time_above_friction", "above mu N [s]", 1.0, "{:.1f}"),
        ("longest_above_friction", "longest [s]", 1.0, "{:.1f}"),
        ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
    ),
    compact_columns=("success", "final_position_error", "time_ratio", "time_above_friction", "score"),
    thesis_policies=("indiveri", "signed_polar_parking"),
    render_policy="indiveri",
    soak_runs=(("random", ()), ("indiveri", ())),
    info_keys=(
        ("start_pose", "the episode's start pose (x [m], y [m], phi [rad])"),
        ("goal_pose", "the goal pose (x [m], y [m], phi [rad])"),
        ("position_error", "true distance from O to the goal [m]"),
        ("heading_error", "true heading error, wrapped to [-pi, pi) [rad]"),
        ("speed", "true speed of O [m/s]"),
        ("odometry_error", "distance between the odometry and the true position [m]"),
    ),
    suites=(
        ("thesis", f"{_HERE}.scenarios:thesis_parking"),
        ("standard", f"{_HERE}.scenarios:standard_parking"),
        ("quick", f"{_HERE}.scenarios:quick_parking"),
    ),
    robustness_columns=(("success", "success", 1.0, "{:.2f}"), ("time_to_success", "time [s]", 1.0, "{:.1f}")),
    episode_hook="cfr_gym.evaluation.fair:parking_episode_hook",
    class_column=True,
    score_title="Normalised parking score (bound time / time to goal, 0 on failure)",
    pareto=(
        (
            "max_traction_usage",
            "time_ratio",
            "peak traction usage [mu N]",
            "time to goal / bound of its class (median)",
        ),
        ("slip_distance", "time_ratio", "slip distance [m]", "time to goal / bound of its class (median)"),
    ),
)
