"""A simulated thesis manoeuvre, open loop: drive an arc at the thesis speed and tabulate it.

The robot starts at rest at the origin and is commanded ``u = 0.3 m/s`` (the thesis's u_max) on
a 1 m radius arc (``c = 1 1/m``, inside c_max = 2.9 1/m). The table shows the true pose, what
odometry believes, what the robot measures, and what it costs (voltages, traction, slip).
"""

from __future__ import annotations

import numpy as np

from cfr_gym.sim import CFRSimulator


def arc_manoeuvre(
    speed: float = 0.3, curvature: float = 1.0, duration: float = 10.0, report_every: float = 1.0
) -> list[dict[str, float]]:
    """Rows of the open-loop arc, one every ``report_every`` [s]; ``duration`` [s] must cover one row."""
    if not report_every > 0 or not duration >= report_every:
        raise ValueError(f"duration must be >= report_every = {report_every} s (and both > 0), got {duration} s")
    sim = CFRSimulator(1)
    sim.reset()
    sim.command_motion(np.array([speed]), np.array([curvature]))
    ticks = round(report_every / sim.dt)
    rows = []
    for _ in range(round(duration / report_every)):
        sim.advance(ticks)
        x, y, phi = sim.true_pose[0]
        ox, oy, _ = sim.odometry_pose[0]
        rows.append(
            {
                "t [s]": float(sim.time[0]),
                "x [m]": x,
                "y [m]": y,
                "phi [rad]": phi,
                "odometry error [mm]": 1000.0 * float(np.hypot(ox - x, oy - y)),
                "u measured [m/s]": float(sim.measured_speed[0]),
                "c measured [1/m]": float(sim.measured_curvature[0]),
                "delta_f [rad]": float(sim.deflection[0, 0]),
                "delta_r [rad]": float(sim.deflection[0, 1]),
                "max |V| [V]": float(np.max(np.abs(sim.wheel_voltages[0]))),
                "traction usage": float(np.max(sim.traction_usage[0])),
                "slip [mm]": 1000.0 * float(sim.slip_distance[0]),
            }
        )
    return rows


def format_rows(rows: list[dict[str, float]]) -> str:
    """Rows as a markdown table."""
    header = list(rows[0])
    lines = ["| " + " | ".join(header) + " |", "|" + "---:|" * len(header)]
    for row in rows:
        lines.append("| " + " | ".join(f"{row[h]:.3f}" for h in header) + " |")
    return "\n".join(lines)
