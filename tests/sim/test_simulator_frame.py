"""The general two-axle frame kinematics, and its reduction to the equivalent model (16)-(21)."""

import math

import numpy as np
import pytest

from cfr_gym.model.kinematics import chord_length, deflection_from_curvature, wheel_speeds_from_command
from cfr_gym.sim import CFRSimulator, SimConfig

IDEAL = SimConfig(wheel_dynamics=False, encoder_quantisation=False, contact="rolling")  # the kinematic model


def _bent_robot(c: float, config: SimConfig = IDEAL) -> tuple[CFRSimulator, float]:
    sim = CFRSimulator(1, config=config)
    psi = float(deflection_from_curvature(c, sim.robot_params().frame.length))
    sim.reset(deflections=[[psi, -psi]])
    return sim, psi


@pytest.mark.parametrize("c", [2.5, 1.0, -0.4, 0.0])
def test_wheel_speeds_from_21_move_o_on_an_arc_of_curvature_c(c):
    sim, psi = _bent_robot(c)
    frame = sim.robot_params().frame
    sim.command_wheels(wheel_speeds_from_command(0.3, c, frame)[None, :])
    points = []
    for _ in range(40):
        sim.advance(100)
        points.append(sim.true_pose[0])
    points = np.array(points)
    # heading turns at u c, and O stays on the circle of radius 1/c through the start
    np.testing.assert_allclose(np.diff(points[:, 2]) / 0.1, 0.3 * c, rtol=1e-9, atol=1e-12)
    if c != 0.0:
        centre = np.array([0.0, 1.0 / c])
        np.testing.assert_allclose(np.hypot(*(points[:, :2] - centre).T), 1.0 / abs(c), rtol=1e-9)
    else:
        np.testing.assert_allclose(points[:, 1], 0.0, atol=1e-12)
    np.testing.assert_allclose(sim.deflection[0], [psi, -psi], atol=1e-12)
    assert sim.chord_mismatch_rate[0] == pytest.approx(0.0, abs=1e-9)
    assert sim.chord_mismatch_distance[0] == pytest.approx(0.0, abs=1e-9)
    assert sim.slip_distance[0] == 0.0
    assert sim.distance_travelled[0] == pytest.approx(0.3 * 4.0, rel=1e-9)


def test_motion_command_reaches_pure_bending_at_the_commanded_curvature():
    sim = CFRSimulator(1, config=IDEAL)
    sim.reset()
    sim.command_motion(0.3, 1.0)
    sim.advance(10000)  # the bend feedback (2 1/s) removes the ramp's lag within a few seconds
    psi = float(deflection_from_curvature(1.0, 0.5))
    np.testing.assert_allclose(sim.deflection[0], [psi, -psi], atol=1e-9)
    assert sim.measured_curvature[0] == pytest.approx(1.0, abs=1e-8)
    assert sim.measured_speed[0] == pytest.approx(0.3, abs=1e-12)


def _axle_midpoints(pose: np.ndarray, deflection: np.ndarray, length: float) -> tuple[np.ndarray, np.ndarray]:
    d = chord_length(deflection[0], deflection[1], length)
    t = np.array([math.cos(pose[2]), math.sin(pose[2])])
    return pose[:2] + 0.5 * d * t, pose[:2] - 0.5 * d * t


def test_general_kinematics_agree_with_finite_differences_of_the_geometry():
    """Under arbitrary wheel speeds each axle midpoint moves along its own heading, up to the chord mismatch.

    Ideal wheels turn at their set-points whatever the frame asks, so the strip's tension cannot
    act on them: the along-chord mismatch is what the kinematic frame drops, bookkept (not slip).
    """
    sim = CFRSimulator(1, config=IDEAL)
    sim.reset(deflections=[[0.2, 0.1]])  # an S-shaped start, far from pure bending
    frame = sim.robot_params().frame
    r, a = frame.wheel_radius, frame.half_track
    wheels = np.array([[3.0, 4.5, 4.2, 3.1]])
    sim.command_wheels(wheels)
    u_f, w_f = r * (wheels[0, 0] + wheels[0, 1]) / 2, r * (wheels[0, 1] - wheels[0, 0]) / (2 * a)
    u_r, w_r = r * (wheels[0, 2] + wheels[0, 3]) / 2, r * (wheels[0, 3] - wheels[0, 2]) / (2 * a)
    for _ in range(5):
        pose0, defl0 = sim.true_pose[0], sim.deflection[0]
        front0, rear0 = _axle_midpoints(pose0, defl0, frame.length)
        sim.advance(1)
        pose1, defl1 = sim.true_pose[0], sim.deflection[0]
        front1, rear1 = _axle_midpoints(pose1, defl1, frame.length)
        dt = sim.dt
        heading_f = 0.5 * (pose0[2] + defl0[0] + pose1[2] + defl1[0])
        heading_r = 0.5 * (pose0[2] + defl0[1] + pose1[2] + defl1[1])
        v_f, v_r = (front1 - front0) / dt, (rear1 - rear0) / dt
        driven_f = u_f * np.array([math.cos(heading_f), math.sin(heading_f)])
        driven_r = u_r * np.array([math.cos(heading_r), math.sin(heading_r)])
        normal = np.array(
            [-math.sin(pose0[2] + 0.5 * (pose1[2] - pose0[2])), math.cos(pose0[2] + 0.5 * (pose1[2] - pose0[2]))]
        )
        # across the chord the frame is rigid: the axle midpoints move exactly as their wheels drive them
        assert normal @ v_f == pytest.approx(normal @ driven_f, abs=1e-5)
        assert normal @ v_r == pytest.approx(normal @ driven_r, abs=1e-5)
        # axle headings turn as their wheels say: phi_f' = phi' + delta_f'
        assert (pose1[2] + defl1[0] - pose0[2] - defl0[0]) / dt == pytest.approx(w_f, rel=1e-9)
        assert (pose1[2] + defl1[1] - pose0[2] - defl0[1]) / dt == pytest.approx(w_r, rel=1e-9)
        # along the chord the mismatch is the reported chord mismatch
        tangent = np.array([normal[1], -normal[0]])
        mismatch = tangent @ (driven_f - driven_r) - tangent @ (v_f - v_r)
        assert mismatch == pytest.approx(sim.chord_mismatch_rate[0], abs=1e-5)
    assert abs(sim.chord_mismatch_rate[0]) > 1e-3  # an S-shaped frame driven like this does not fit its chord
    assert sim.slip_distance[0] == 0.0  # and no contact slides (rolling contact)


def test_wheel_commands_cannot_bend_the_frame_past_its_stop():
    sim = CFRSimulator(1, config=IDEAL)
    sim.reset()
    sim.command_wheels(np.array([[-5.0, 5.0, 5.0, -5.0]]))  # axles spun in opposite senses
    sim.advance(5000)
    stop = sim.robot_params().frame.deflection_stop
    np.testing.assert_allclose(np.abs(sim.deflection[0]), stop)
    assert sim.chord_mismatch_distance[0] > 0.1  # the motion lost at the stop


def test_steady_pure_bending_uses_the_traction_of_table_1_case_1(pctr):
    sim, psi = _bent_robot(1.0)
    frame = pctr.frame
    sim.command_wheels(wheel_speeds_from_command(0.3, 1.0, frame)[None, :])
    sim.advance(10)  # the first tick accelerates the wheels from rest; after it the demand is steady
    sim.advance(100)
    # along the wheel the steering couple of Case 1; across it the centripetal force of the
    # wheel's quarter of the mass, carried at the wheel's speed round the turn (u c)
    couple = frame.bending_stiffness * psi / (frame.half_track * frame.length)
    wheel_speed = frame.wheel_radius * wheel_speeds_from_command(0.3, 1.0, frame)
    centripetal = frame.mass / 4.0 * wheel_speed * 0.3 * 1.0
    expected = np.hypot(couple, centripetal) / frame.traction_limit_per_wheel
    np.testing.assert_allclose(sim.traction_usage[0], expected, rtol=1e-9)


def test_tightest_turn_at_the_assumed_parameters_keeps_inside_the_friction_limit(pctr):
    """On ideal wheels the tightest turn at 0.1 m/s asks the couple: EI = 1.5 N m^2, 12 kg, mu = 0.6 take
    0.51 mu N at psi_max (the loaded wheels add the strip's tension: test_contact_friction.py)."""
    sim, _ = _bent_robot(pctr.frame.c_max)
    sim.command_wheels(wheel_speeds_from_command(0.1, pctr.frame.c_max, pctr.frame)[None, :])
    sim.advance(10)
    sim.advance(10)
    assert sim.traction_usage[0].max() == pytest.approx(0.51, abs=0.01)
