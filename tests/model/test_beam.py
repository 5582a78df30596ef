"""Beam end loads and steering traction, (9), (10) and the three cases of Table 1."""

import numpy as np
import pytest

from cfr_gym.model.beam import beam_end_loads, steering_traction, wheel_longitudinal_steering_forces
from cfr_gym.model.parameters import FrameParams

FRAME = FrameParams()
EI, L, A = FRAME.bending_stiffness, FRAME.length, FRAME.half_track
PSI = 0.3


def test_case_1_pure_bending_equal_opposite_moments_no_transverse_force():
    loads = beam_end_loads(PSI, PSI, FRAME)
    assert loads.moment_front == pytest.approx(2 * EI * PSI / L)
    assert loads.moment_rear == pytest.approx(2 * EI * PSI / L)
    assert loads.transverse_force == pytest.approx(0.0)
    traction = steering_traction(PSI, PSI, FRAME)
    assert traction.total_front == pytest.approx(EI * PSI / (A * L))
    assert traction.total_rear == pytest.approx(EI * PSI / (A * L))


def test_case_2_car_like_steering():
    loads = beam_end_loads(PSI, 0.0, FRAME)
    assert loads.moment_front == pytest.approx(4 * EI * PSI / L)
    assert loads.transverse_force == pytest.approx(6 * EI * PSI / L**2)
    k = A / L
    traction = steering_traction(PSI, 0.0, FRAME)
    assert traction.total_front == pytest.approx(EI * PSI / (k * L**2) * np.sqrt(4 + 9 * k**2))


def test_case_3_both_axles_aimed_at_the_goal():
    loads = beam_end_loads(PSI, -PSI, FRAME)
    assert abs(loads.moment_front) == pytest.approx(6 * EI * PSI / L)
    assert loads.transverse_force == pytest.approx(12 * EI * PSI / L**2)
    k = A / L
    traction = steering_traction(PSI, -PSI, FRAME)
    assert traction.total_front == pytest.approx(3 * EI * PSI / (k * L**2) * np.sqrt(1 + 4 * k**2))


def test_pure_bending_takes_the_least_traction():
    case1 = steering_traction(PSI, PSI, FRAME).total_front
    case2 = steering_traction(PSI, 0.0, FRAME).total_front
    case3 = steering_traction(PSI, -PSI, FRAME).total_front
    assert case1 < case2 < case3


def test_steering_couples_push_one_wheel_and_pull_the_other():
    forces = wheel_longitudinal_steering_forces(PSI, -PSI, FRAME)
    assert forces[0] == pytest.approx(-forces[1])
    assert forces[2] == pytest.approx(-forces[3])
    assert forces[1] > 0  # front axle turned left of the chord: the right front wheel pushes
    assert forces[3] < 0
