"""Odometry: the pose the robot integrates from its encoder counts alone."""

import numpy as np
import pytest

from cfr_gym.sim import CFRSimulator, SimConfig


def _drive(sim: CFRSimulator, u: float, c: float, seconds: float) -> float:
    """Drive and return the largest odometry position error seen [m]."""
    sim.command_motion(u, c)
    worst = 0.0
    for _ in range(round(seconds / 0.05)):
        sim.advance(50)
        worst = max(worst, float(np.hypot(*(sim.odometry_pose[0, :2] - sim.true_pose[0, :2]))))
    return worst


def _quantisation_bound(sim: CFRSimulator) -> float:
    """Worst-case position error from encoder quantisation after the run [m].

    Every wheel's counted travel is short of its true travel by less than one count
    (``r_w 2 pi / counts``), so each axle heading is off by less than ``r_w step / a``; a heading
    error integrates into at most (distance x heading error) of position error.
    """
    robot = sim.robot_params()
    count_travel = robot.frame.wheel_radius * robot.wheels.encoder_step
    heading_bound = count_travel / robot.frame.half_track
    return count_travel + float(sim.distance_travelled[0]) * heading_bound


@pytest.mark.parametrize(("u", "c", "seconds"), [(0.2, 0.0, 10.0), (0.2, 1.0, 2 * np.pi / 0.2)])
def test_odometry_is_exact_with_ideal_encoders(u, c, seconds):
    sim = CFRSimulator(1, config=SimConfig(encoder_quantisation=False))
    sim.reset()
    assert _drive(sim, u, c, seconds) < 1e-9


@pytest.mark.parametrize(("u", "c", "seconds"), [(0.2, 0.0, 10.0), (0.2, 1.0, 2 * np.pi / 0.2)])
def test_odometry_stays_within_the_quantisation_bound_on_a_straight_run_and_a_circle(u, c, seconds):
    sim = CFRSimulator(1)
    sim.reset(poses=[[0.3, -0.2, 0.7]])
    worst = _drive(sim, u, c, seconds)
    bound = _quantisation_bound(sim)
    assert sim.distance_travelled[0] == pytest.approx(u * seconds, rel=0.02)
    assert worst <= bound
    assert worst > 0.0  # the counts really are quantised


def test_a_wrongly_believed_wheel_radius_shows_up_as_odometry_drift():
    sim = CFRSimulator(1)
    sim.reset()
    sim.set_odometry_scale([[1.01, 1.01, 1.01, 1.01]])
    _drive(sim, 0.2, 0.0, 10.0)
    assert sim.odometry_pose[0, 0] - sim.true_pose[0, 0] == pytest.approx(0.01 * 2.0, rel=0.05)


def test_measured_speed_and_curvature_settle_on_the_command():
    sim = CFRSimulator(1)
    sim.reset()
    sim.command_motion(0.25, -1.5)
    sim.advance(5000)
    assert sim.measured_speed[0] == pytest.approx(0.25, abs=0.005)
    assert sim.measured_curvature[0] == pytest.approx(-1.5, abs=0.03)
