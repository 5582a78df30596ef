"""Trajectory tracking: follow a reference pose x_r(t), y_r(t), phi_r(t) in time (the thesis's third case).

The thesis tracks a speed and curvature trajectory (u_t(t), c_t(t)) through the dynamic extension
(45); this task gives the robot a time-parameterised reference pose with that feedforward, so a
tracker is judged by where it is, not only by what it commands. The folder holds everything of
the task: the references (``references.py``), the env and its kernel (``env.py``), the metrics
(``metrics.py``), the scenarios (``scenarios.py``) and the reference policies (``policies.py``).
"""

from __future__ import annotations

from cfr_gym.tasks.spec import TaskSpec

_HERE = "cfr_gym.tasks.trajectory"

TASK = TaskSpec(
    name="trajectory",
    title="Trajectory tracking",
    env_id="CFRTrajectoryTrack-v1",
    goal_env_id=None,
    module=f"{_HERE}.env",
    env_class="CFRTrajectoryTrackEnv",
    vector_class="CFRTrajectoryTrackVectorEnv",
    goal_env_class=None,
    goal_vector_class=None,
    max_episode_steps=2400,  # 120 s at the default 20 Hz; the env also ends with its reference
    metrics=f"{_HERE}.metrics:trajectory_metrics",
    columns=(
        ("success", "tracked", 1.0, "{:.2f}"),
        ("rms_position_error", "RMS error [mm]", 1000.0, "{:.2f}"),
        ("max_position_error", "max [mm]", 1000.0, "{:.2f}"),
        ("rms_heading_error", "heading RMS [deg]", 57.29577951308232, "{:.2f}"),
        ("time_to_converge", "converge [s]", 1.0, "{:.1f}"),
        ("final_position_error", "final [mm]", 1000.0, "{:.2f}"),
        ("speed_tracking_error", "u - u_r RMS [mm/s]", 1000.0, "{:.1f}"),
        ("curvature_tracking_error", "c - c_r RMS [1/m]", 1.0, "{:.3f}"),
        ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
        ("time_above_friction", "above mu N [s]", 1.0, "{:.1f}"),
        ("slip_distance", "contact slide [mm]", 1000.0, "{:.1f}"),
        ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
    ),
    compact_columns=("success", "rms_position_error", "max_position_error", "time_to_converge", "time_above_friction"),
    thesis_policies=("feedforward_tracker", "lyapunov_tracker"),
    render_policy="lyapunov_tracker",
    soak_runs=(("random", (("reference", "random"),)), ("lyapunov_tracker", (("reference", "figure_eight"),))),
    info_keys=(
        ("position_error", "true distance from O to the reference position [m]"),
        ("heading_error", "true heading minus the reference heading, wrapped to [-pi, pi) [rad]"),
        ("along_error", "tracking error along the reference heading, reference minus robot [m]"),
        ("cross_error", "tracking error across the reference heading, reference minus robot, left positive [m]"),
        ("reference_pose", "the reference pose now (x [m], y [m], phi [rad])"),
        ("reference_speed", "the reference's feedforward speed u_r now [m/s]"),
        ("reference_curvature", "the reference's feedforward curvature c_r now [1/m]"),
        ("odometry_error", "distance between the odometry and the true position [m]"),
        ("start_pose", "the episode's start pose (x [m], y [m], phi [rad])"),
        (
            "reference_duration",
            "how long the episode's reference lasts [s] (the reference: env.unwrapped.episode_reference)",
        ),
    ),
    policies=(
        ("feedforward_tracker", f"{_HERE}.policies:FeedforwardTracker"),
        ("lyapunov_tracker", f"{_HERE}.policies:LyapunovTracker"),
    ),
    suites=(
        ("trajectory", f"{_HERE}.scenarios:trajectory_suite"),
        ("standard", f"{_HERE}.scenarios:trajectory_suite"),  # so robustness and the standard run include it
        ("quick", f"{_HERE}.scenarios:quick_trajectories"),
    ),
    robustness_columns=(("success", "tracked", 1.0, "{:.2f}"), ("rms_position_error", "RMS [mm]", 1000.0, "{:.1f}")),
    pareto=(
        (
            "max_traction_usage",
            "rms_position_error",
            "peak traction usage [mu N] (median)",
            "RMS position error [m] (median)",
        ),
    ),
    first_version=1,
)
