"""The stiff contact at the 1 kHz tick: no energy gain, coming to rest, no chatter."""

import itertools

import numpy as np
import pytest

from cfr_gym.model.motor import motor_model
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, layout


def _energy(sim: CFRSimulator) -> float:
    """Beam strain energy plus kinetic energy of the four contacts' quarter masses and wheels [J]."""
    robot = sim.robot_params()
    frame, motor = robot.frame, motor_model(robot)
    s = sim.state_array()[0]
    psi_f, psi_r = s[layout.DELTA_F], -s[layout.DELTA_R]
    # the strain energy whose derivatives are the end moments (9)
    strain = 2.0 * frame.bending_stiffness / frame.length * (psi_f * psi_f - psi_f * psi_r + psi_r * psi_r)
    omega = s[layout.WHEEL_SPEED : layout.WHEEL_SPEED + 4]
    along = frame.wheel_radius * omega + s[layout.SLIP_ALONG : layout.SLIP_ALONG + 4]
    across = s[layout.SLIP_ACROSS : layout.SLIP_ACROSS + 4]
    kinetic = 0.5 * motor.quarter_mass * np.sum(along**2 + across**2) + 0.5 * motor.wheel_inertia * np.sum(omega**2)
    return float(strain + kinetic)


def _supply_off(mu: float):
    """The robot with its motor supply (practically) off: the PI saturates at 1 nV."""
    return pctr_robot().replace(friction_coefficient=mu, supply_voltage=1e-9)


def test_a_released_bend_springs_back_without_energy_gain():
    """Bent to 0.8 rad at mu = 0.2 (the couple is 2.7 mu N), supply off: the wheels slide, the strain
    energy goes into motion and friction, and the total never rises, tick by tick."""
    sim = CFRSimulator(1, _supply_off(0.2))
    sim.reset(deflections=[[0.8, -0.8]])
    sim.command_wheels(np.zeros((1, 4)))
    energy = [_energy(sim)]
    for _ in range(3000):
        sim.advance(1)
        energy.append(_energy(sim))
    energy = np.array(energy)
    assert np.diff(energy).max() <= 1e-12 * energy[0]
    assert energy[-1] < 0.2 * energy[0]
    assert sim.wheel_slip_distance[0].min() > 0.01  # it did slide
    # it stops inside the friction-limited band |psi| <= mu N a l / EI
    delta_f, delta_r = sim.deflection[0]
    frame = sim.robot_params().frame
    band = frame.traction_limit_per_wheel * frame.half_track * frame.length / frame.bending_stiffness
    assert abs(0.5 * (delta_f - delta_r)) <= band
    assert np.all(sim.wheel_slip_velocity[0] == 0.0)


def test_a_sliding_robot_comes_to_rest_when_the_supply_goes_off():
    robot = pctr_robot().replace(friction_coefficient=0.3)
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_motion(0.3, robot.frame.c_max)
    sim.advance(3000)
    assert sim.wheel_slip_velocity[0].max() > 0.01  # sliding at the friction limit
    sim.set_robot_params(robot.replace(supply_voltage=1e-9))  # the supply switched off mid-run
    sim.advance(1000)
    assert np.all(sim.wheel_slip_velocity[0] == 0.0)  # the slide has ended
    # the gearboxes are back-drivable: the bent frame relaxes through the motors' damping, its
    # strain energy falling every second (time constant about 0.6 s), until the robot stands
    strain = [sim.energy["strain_energy"][0]]
    for _ in range(7):
        sim.advance(1000)
        strain.append(sim.energy["strain_energy"][0])
    assert all(later < earlier for earlier, later in itertools.pairwise(strain))
    assert np.all(np.abs(sim.wheel_speeds[0]) < 1e-4)
    before = sim.true_pose.copy()
    sim.advance(1000)
    np.testing.assert_allclose(sim.true_pose, before, atol=1e-6)


def test_the_slip_velocity_does_not_chatter_in_a_sustained_slide():
    """At the friction limit in a turn at mu = 0.3 the slip velocity evolves smoothly: it never
    reverses from one tick to the next, and the contacts switch between stick and slide rarely."""
    robot = pctr_robot().replace(friction_coefficient=0.3)
    sim = CFRSimulator(1, robot)
    sim.reset()
    sim.command_motion(0.3, robot.frame.c_max)
    slip = []
    for _ in range(4000):
        sim.advance(1)
        slip.append(sim.wheel_slip_velocity_components[0].copy())
    slip = np.array(slip)  # (ticks, wheel, along/across)
    sliding = np.any(slip != 0.0, axis=2)
    assert sliding.sum() > 1000  # a sustained slide
    for w in range(4):
        along = slip[:, w, 0]
        reversals = np.sum(along[1:] * along[:-1] < 0.0)
        toggles = np.sum(sliding[1:, w] != sliding[:-1, w])
        assert reversals <= 4, (w, reversals)
        assert toggles <= 20, (w, toggles)
        # no tick-to-tick jumps: the slip acceleration stays within what mu N and the loads give
        assert np.abs(np.diff(along)).max() < 0.05, w


@pytest.mark.parametrize("mu", [0.2, 5.0])
def test_batch_of_robots_equals_single_robots_bit_for_bit_with_sliding(mu):
    robot = pctr_robot().replace(friction_coefficient=mu)
    batch = CFRSimulator(3, robot)
    batch.reset()
    u = np.array([0.3, 0.1, 0.2])
    c = np.array([2.9, -1.0, 0.5])
    batch.command_motion(u, c)
    batch.advance(2000)
    for i in range(3):
        single = CFRSimulator(1, robot)
        single.reset()
        single.command_motion(u[i : i + 1], c[i : i + 1])
        single.advance(2000)
        np.testing.assert_array_equal(single.state_array()[0], batch.state_array()[i])
