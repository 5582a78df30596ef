"""The contact: each wheel transmits at most mu N (a friction circle) and slides beyond it."""

import math

import numpy as np
import pytest

from cfr_gym.model.kinematics import deflection_from_curvature
from cfr_gym.model.parameters import RobotParams, WheelLoopParams
from cfr_gym.model.wheel_loop import calibrate_wheel_loops, pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig


def _robot(mu: float):
    return pctr_robot().replace(friction_coefficient=mu)


def _psi(sim: CFRSimulator) -> float:
    delta_f, delta_r = sim.deflection[0]
    return 0.5 * (delta_f - delta_r)


def friction_limited_deflection(robot) -> float:
    """Pure bending at rest: the couple EI psi / (a l) per wheel meets mu N (no lateral load, R = 0)."""
    frame = robot.frame
    return frame.traction_limit_per_wheel * frame.half_track * frame.length / frame.bending_stiffness


def test_c_max_at_mu_0_2_bends_only_to_the_friction_limited_deflection():
    """Commanded slowly (quasi-static: the frame's inertia does not carry it past), c_max at rest
    bends the frame to mu N a l / EI = 0.392 rad, not to psi_max = 0.6 rad, and the wheels slide."""
    robot = _robot(0.2)
    sim = CFRSimulator(1, robot, SimConfig(deflection_rate_limit=0.05))
    sim.reset()
    sim.command_motion(0.0, robot.frame.c_max)
    sim.advance(15000)
    expected = friction_limited_deflection(robot)
    assert expected == pytest.approx(0.3923, abs=1e-4)
    assert _psi(sim) == pytest.approx(expected, rel=0.05)
    # the wheels turned on through the rest of the commanded bend, about a (psi_max - psi_lim) each
    # (4.2 cm), and the contacts slid (measured 2.8-5.6 cm)
    assert sim.wheel_slip_distance[0].min() > 0.5 * robot.frame.half_track * (robot.frame.psi_max - expected)
    # odometry cannot see it: it believes the commanded bend
    odo = sim.odometry_deflection[0]
    assert 0.5 * (odo[0] - odo[1]) == pytest.approx(0.6, abs=0.01)


def test_rolling_ablation_bends_to_psi_max_whatever_mu():
    robot = _robot(0.2)
    sim = CFRSimulator(1, robot, SimConfig(deflection_rate_limit=0.05, contact="rolling"))
    sim.reset()
    sim.command_motion(0.0, robot.frame.c_max)
    sim.advance(15000)
    assert _psi(sim) == pytest.approx(0.6, abs=0.01)
    assert np.all(sim.wheel_slip_distance[0] == 0.0)
    assert np.all(sim.wheel_slip_velocity[0] == 0.0)


def test_at_mu_0_6_c_max_is_reached_without_slip():
    robot = _robot(0.6)
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_motion(0.3, robot.frame.c_max)
    sim.advance(10000)
    assert _psi(sim) == pytest.approx(0.6, abs=0.005)
    assert sim.wheel_slip_distance[0].max() == 0.0
    assert sim.traction_usage[0].max() <= 0.85


def test_at_mu_0_3_the_robot_visibly_cannot_make_its_tightest_turn():
    """Same command, mu = 0.3: the wheels slide, the frame does not hold psi_max, the true path
    leaves the circle odometry believes in by decimetres within 10 s."""
    robot = _robot(0.3)
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_motion(0.3, robot.frame.c_max)
    sim.advance(10000)
    assert _psi(sim) < 0.5 * robot.frame.psi_max
    assert sim.wheel_slip_distance[0].min() > 0.5
    assert sim.odometry_error[0] > 0.3
    assert sim.traction_usage[0].max() > 1.0


def test_the_nominal_robot_holds_steady_pure_bending_at_c_max_and_0_3_m_s_with_margin():
    """The defaults (EI 1.5 N m^2, 12 kg, mu 0.6) are chosen for at most 0.85 mu N per wheel here.

    Each axle's pair carries its end moment as a couple, ``EI psi / (a l)`` = 9 N (0.51 mu N) per
    wheel; the strip's tension adds to one wheel of the pair what it takes from the other, so the
    pair's mean demand is at least the couple. Measured: 0.83, 0.35, 0.81, 0.35 (MuJoCo at most 0.73).
    """
    robot = pctr_robot()
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_motion(0.3, robot.frame.c_max)
    sim.advance(9000)  # the start, the bend ramp and the wheel-loop transient are over
    sim.advance(1000)
    psi = float(deflection_from_curvature(robot.frame.c_max, robot.frame.length))
    assert _psi(sim) == pytest.approx(psi, abs=0.005)
    usage = sim.traction_usage[0]
    assert usage.max() <= 0.85
    frame = robot.frame
    couple = frame.bending_stiffness * psi / (frame.half_track * frame.length) / frame.traction_limit_per_wheel
    assert usage[:2].mean() >= couple and usage[2:].mean() >= couple
    assert sim.wheel_slip_distance[0].max() == 0.0


def _symmetric_robot(mu: float):
    """Four identical wheel loops, so that a straight command drives straight."""
    wheels = calibrate_wheel_loops(WheelLoopParams(plant_poles=(13.8,) * 4, k_c=(93.0,) * 4))
    return RobotParams(frame=_robot(mu).frame, wheels=wheels)


def test_odometry_error_equals_accumulated_slip_within_the_quantisation_bound():
    """A full-voltage straight start at mu = 0.3: the wheels spin ahead of the body. Odometry counts
    wheel rotation, so it runs ahead of the truth by exactly the distance the contacts slid."""
    robot = _symmetric_robot(0.3)
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_wheels(np.full((1, 4), robot.max_wheel_speed))
    sim.advance(3000)
    slid = sim.wheel_slip_distance[0]
    assert slid.min() > 0.02
    count_travel = robot.frame.wheel_radius * robot.wheels.encoder_step
    assert sim.odometry_error[0] == pytest.approx(slid.mean(), abs=count_travel)
    assert sim.odometry_pose[0, 0] > sim.true_pose[0, 0]  # odometry is ahead


def test_mu_5_all_wheel_step_overshoots_about_5_percent_on_average():
    """A 4 rad/s step of all four wheels overshoots by the calibrated loops' 5 % on average.

    The wheels are not independent on the loaded model: the strip does not stretch, so front and
    rear axle move together and the four loops (poles 12.6-15 1/s) share their transients through
    its tension. LF and LR overshoot 6.2 %, RF and RR 5.1-5.2 % (MuJoCo: 6.2, 5.1, 6.2, 5.1 %;
    test_engine_agreement.py); each loop alone is calibrated to 5.00 % (test_wheel_loop.py).
    """
    sim = CFRSimulator(1, _robot(5.0))
    sim.reset()
    sim.command_wheels(np.full((1, 4), 4.0))
    peak = np.zeros(4)
    for _ in range(1500):
        sim.advance(1)
        peak = np.maximum(peak, sim.wheel_speeds[0])
    overshoot = peak / 4.0 - 1.0
    assert abs(overshoot.mean() - 0.05) <= 0.01, overshoot


def test_contact_model_is_validated():
    with pytest.raises(ValueError, match=r"SimConfig.contact must be one of \('friction', 'rolling'\)"):
        SimConfig(contact="brush")


def test_readings_are_batch_first_with_their_shapes():
    sim = CFRSimulator(3, _robot(0.2))
    sim.reset()
    sim.command_motion(np.full(3, 0.3), np.full(3, 2.9))
    sim.advance(500)
    assert sim.wheel_slip_velocity.shape == (3, 4)
    assert sim.wheel_slip_velocity_components.shape == (3, 4, 2)
    assert sim.wheel_slip_distance.shape == (3, 4)
    assert sim.traction_usage.shape == (3, 4)
    assert sim.odometry_error.shape == (3,)
    np.testing.assert_allclose(
        sim.odometry_error, np.hypot(*(sim.odometry_pose[:, :2] - sim.true_pose[:, :2]).T), rtol=0, atol=0
    )
    assert math.isfinite(float(sim.slip_distance.sum()))
