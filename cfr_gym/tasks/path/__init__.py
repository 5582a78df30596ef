"""Path following: follow a path at a desired speed (the thesis's path following, chapter IV).

The env is :mod:`cfr_gym.tasks.path.env`, the metrics :func:`cfr_gym.tasks.path.metrics.path_metrics`.
"""

from __future__ import annotations

from cfr_gym.tasks.spec import TaskSpec

_HERE = "cfr_gym.tasks.path"

TASK = TaskSpec(
    name="path",
    title="Path following",
    env_id="CFRPathFollow-v1",
    goal_env_id=None,
    module=f"{_HERE}.env",
    env_class="CFRPathFollowEnv",
    vector_class="CFRPathFollowVectorEnv",
    goal_env_class=None,
    goal_vector_class=None,
    max_episode_steps=2400,  # 120 s at the default 20 Hz; the env also truncates on its own time budget
    metrics=f"{_HERE}.metrics:path_metrics",
    columns=(
        ("success", "completed", 1.0, "{:.2f}"),
        ("rms_cross_track", "RMS cross-track [mm]", 1000.0, "{:.2f}"),
        ("max_cross_track", "max [mm]", 1000.0, "{:.2f}"),
        ("cvar90_cross_track", "CVaR90 [mm]", 1000.0, "{:.2f}"),
        ("time_to_converge", "converge [s]", 1.0, "{:.1f}"),
        ("speed_tracking_error", "speed error [m/s]", 1.0, "{:.3f}"),
        ("max_traction_usage", "max traction", 1.0, "{:.2f}"),
        ("slip_distance", "contact slide [mm]", 1000.0, "{:.1f}"),
        ("solve_ms", "solve [ms]", 1.0, "{:.1f}"),
    ),
    compact_columns=("success", "rms_cross_track", "max_cross_track", "slip_distance"),
    thesis_policies=("signed_polar",),
    render_policy="signed_polar",
    soak_runs=(("random", (("path", "random"),)), ("signed_polar", (("path", "circle"),))),
    info_keys=(
        ("lateral_error", "true signed distance to the path point, positive left of the path [m]"),
        ("heading_error", "true heading error, wrapped to [-pi, pi) [rad]"),
        ("along_error", "arc length of the path point minus that of the reference point s_ref [m]"),
        ("s", "arc length of the true nearest path point [m]"),
        ("s_ref", "arc length of the reference point moving at s_des from s_start [m]"),
        ("odometry_error", "distance between the odometry and the true position [m]"),
        ("path_length", "length of the episode's path [m] (the path itself: env.unwrapped.episode_path)"),
        ("s_start", "arc length the episode started at [m]"),
        ("start_pose", "the episode's start pose (x [m], y [m], phi [rad])"),
        ("s_des", "the episode's desired speed [m/s]"),
    ),
    suites=(
        ("thesis", f"{_HERE}.scenarios:thesis_paths"),
        ("standard", f"{_HERE}.scenarios:standard_paths"),
        ("quick", f"{_HERE}.scenarios:quick_paths"),
    ),
    robustness_columns=(("success", "completed", 1.0, "{:.2f}"), ("rms_cross_track", "RMS [mm]", 1000.0, "{:.1f}")),
    pareto=(
        (
            "speed_tracking_error",
            "rms_cross_track",
            "speed-tracking error [m/s] (median)",
            "RMS cross-track error [m] (median)",
        ),
    ),
)
