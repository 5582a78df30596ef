"""Fixes of the v1 audit: chord feedforward, bend feedback at rest, anti-windup, long horizons."""

import math

import numpy as np
import pytest

from cfr_gym.model.kinematics import chord_length
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig
from cfr_gym.sim.long_horizon import circle

KINEMATIC = SimConfig(wheel_dynamics=False, encoder_quantisation=False, contact="rolling")


def _bend_while_driving(config: SimConfig) -> tuple[CFRSimulator, list[np.ndarray]]:
    """Bend 0 -> 0.6 rad at 1.5 rad/s while driving at 0.3 m/s (the audit's manoeuvre)."""
    sim = CFRSimulator(1, config=config)
    sim.reset()
    c = 2.0 * 0.6 / (0.5 * math.cos(0.6))
    sim.command_motion(0.3, c)
    states = []
    for _ in range(500):  # 0.4 s of ramp and 0.1 s after
        sim.advance(1)
        states.append(np.concatenate([sim.true_pose[0], sim.deflection[0]]))
    return sim, states


def test_chord_feedforward_removes_the_spurious_slip_of_bending():
    """v1 slid 2.95 cm here (the chord change); with u_f,r = (u +- d'/2)/cos psi it does not."""
    sim, _ = _bend_while_driving(KINEMATIC)
    assert sim.slip_distance[0] < 1e-4
    delta_f, delta_r = sim.deflection[0]
    assert 0.5 * (delta_f - delta_r) == pytest.approx(0.6, abs=1e-3)


def test_while_bending_o_moves_sideways_at_half_d_dot_tan_psi():
    _, states = _bend_while_driving(KINEMATIC)
    s = np.array(states)
    k = 200  # mid-ramp: psi about 0.3 rad, rising at 1.5 rad/s
    psi = 0.5 * (s[k, 3] - s[k, 4])
    velocity = (s[k + 1, :2] - s[k - 1, :2]) / 0.002
    normal = np.array([-math.sin(s[k, 2]), math.cos(s[k, 2])])
    d_dot = (chord_length(s[k + 1, 3], s[k + 1, 4], 0.5) - chord_length(s[k - 1, 3], s[k - 1, 4], 0.5)) / 0.002
    assert d_dot < -0.05  # the chord shortens as the frame bends
    # each axle's speed is over the cosine of its own deflection, so the S-shape beta of the ramp
    # (1e-4 rad here) adds u beta / cos^2 psi (0.3 % of the sideways speed) to (d'/2) tan psi
    beta = 0.5 * (s[k, 3] + s[k, 4])
    expected = 0.5 * d_dot * math.tan(psi) + 0.3 * beta / math.cos(psi) ** 2
    assert velocity @ normal == pytest.approx(expected, rel=2e-3)


def test_chord_feedforward_with_real_wheel_loops_leaves_only_the_loops_lag():
    sim, _ = _bend_while_driving(SimConfig(contact="rolling"))
    assert sim.slip_distance[0] < 0.01  # v1: 2.95 cm; what is left is the wheel loops' lag


@pytest.mark.parametrize("park", ["motion", "wheels"])
def test_a_parked_robot_keeps_its_wheels_still(park):
    """v1's bend feedback ran on quantised odometry at u = 0: the counts toggled, slip grew 1.1 cm in 30 s."""
    sim = CFRSimulator(1)
    sim.reset()
    sim.command_motion(0.2, 1.5)
    sim.advance(3000)
    if park == "motion":
        sim.command_motion(0.0, 1.5)
    else:
        sim.command_wheels(np.zeros((1, 4)))
    sim.advance(3000)  # come to rest
    counts = sim.encoder_counts.copy()
    slip = sim.slip_distance.copy()
    for _ in range(30):
        sim.advance(1000)
        np.testing.assert_array_equal(sim.encoder_counts, counts)
    assert np.all(np.abs(sim.wheel_speeds) < 1e-6)
    assert sim.slip_distance[0] - slip[0] < 1e-6


def _step_overshoot(sim: CFRSimulator, target: float, ticks: int) -> np.ndarray:
    """Largest excursion past ``target`` per wheel, as a fraction of the step size."""
    start = sim.wheel_speeds[0].copy()
    extreme = start.copy()
    sim.command_wheels(np.full((1, 4), target))
    for _ in range(ticks):
        sim.advance(1)
        w = sim.wheel_speeds[0]
        extreme = np.where(target >= start, np.maximum(extreme, w), np.minimum(extreme, w))
    return np.abs(extreme - target) / np.abs(target - start)


def test_anti_windup_recovers_from_saturation_like_an_unsaturated_step():
    """After 3 s at the 24 V limit, a step down to 4 rad/s undershoots about as much as the
    unsaturated 4 rad/s step overshoots (v1 with conditional integration: 14.5-20.5 % per wheel).

    On the loaded robot the four loops share their transients through the strip (the unsaturated
    step: 6.2, 5.1, 6.2, 5.2 %; MuJoCo 6.2, 5.1, 6.2, 5.1 %), and after running at their four
    different no-load speeds the robot is turning, so the recovery spreads further between the
    sides (8.4, 3.7, 7.8, 3.5 %): the four-wheel mean is what anti-windup sets, 5.8 % against 5.7 %.
    """
    robot = pctr_robot().replace(friction_coefficient=5.0)
    sim = CFRSimulator(1, robot)
    sim.reset()
    unsaturated = _step_overshoot(sim, 4.0, 2000)
    assert abs(unsaturated.mean() - 0.054) < 0.005
    sim.command_wheels(np.full((1, 4), robot.max_wheel_speed))
    sim.advance(3000)
    assert np.all(np.abs(sim.wheel_voltages[0]) == robot.wheels.supply_voltage)  # saturated
    recovery = _step_overshoot(sim, 4.0, 3000)
    assert abs(recovery.mean() - unsaturated.mean()) <= 0.01, (recovery, unsaturated)
    assert np.all(recovery < 0.10), recovery  # far from v1's windup


def test_long_circling_keeps_the_s_bend_bounded_and_odometry_explained():
    """A cheaper cousin of ``python -m cfr_gym.sim.long_horizon`` (10^6 env-steps, in docs/model.md)."""
    for row in circle(20_000):
        assert row["max_abs_s_bend"] < 0.1, row
        count_travel = 0.073 * 2 * math.pi / 500
        # odometry error: what slip explains, plus the quantisation bound (a count of travel plus
        # the distance times a count's heading error)
        heading_quantum = count_travel / 0.2
        assert row["odometry_error"] <= row["slip_distance"] + count_travel + row["distance"] * heading_quantum
