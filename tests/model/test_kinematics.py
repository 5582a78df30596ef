"""Equivalent curvature kinematics (16)-(21) and the chord of the bent frame."""

import math

import numpy as np
import pytest

from cfr_gym.model.kinematics import (
    axle_motion_from_command,
    axles_from_wheel_speeds,
    chord_length,
    curvature_from_deflection,
    deflection_from_curvature,
    wheel_speeds_from_axles,
    wheel_speeds_from_command,
)
from cfr_gym.model.parameters import FrameParams

FRAME = FrameParams()


def test_deflection_inverts_curvature_over_the_whole_range():
    psi = np.linspace(-1.5707, 1.5707, 20001)
    c = curvature_from_deflection(psi, FRAME.length)
    np.testing.assert_allclose(deflection_from_curvature(c, FRAME.length), psi, rtol=1e-13, atol=1e-15)


def test_deflection_solves_18_for_any_curvature():
    c = np.concatenate([np.linspace(-1e4, 1e4, 1001), [0.0, 1e-12, -1e-9]])
    psi = deflection_from_curvature(c, FRAME.length)
    assert np.all(np.abs(psi) < math.pi / 2)
    np.testing.assert_allclose(psi / np.cos(psi), c * FRAME.length / 2, rtol=1e-12, atol=1e-15)
    # far past any real frame, psi -> pi/2 and the Newton iteration still lands on the root
    huge = float(deflection_from_curvature(1e8, FRAME.length))
    assert 0 < math.pi / 2 - huge < 1e-7
    assert huge - 2.5e7 * math.cos(huge) == pytest.approx(0.0, abs=1e-8)


def test_curvature_and_deflection_reject_bad_values():
    with pytest.raises(ValueError, match="psi must lie in"):
        curvature_from_deflection(1.6, 0.5)
    with pytest.raises(ValueError, match="c must be finite"):
        deflection_from_curvature(np.nan, 0.5)


def test_c_max_is_the_curvature_at_psi_max():
    assert FRAME.c_max == pytest.approx(float(curvature_from_deflection(FRAME.psi_max, FRAME.length)))
    assert float(deflection_from_curvature(FRAME.c_max, FRAME.length)) == pytest.approx(FRAME.psi_max)


def test_axle_speeds_and_headings_19_20():
    u, c = 0.3, 1.5
    psi = float(deflection_from_curvature(c, FRAME.length))
    u_f, u_r, wf, wr = axle_motion_from_command(u, c, 0.2, FRAME)
    assert u_f == pytest.approx(u / math.cos(psi))
    assert u_r == pytest.approx(u / math.cos(psi))
    assert wf == pytest.approx(u * c + 0.2)
    assert wr == pytest.approx(u * c - 0.2)


def test_wheel_jacobian_21_round_trips():
    rng = np.random.default_rng(1)
    axles = rng.normal(size=(4, 100))
    wheels = wheel_speeds_from_axles(*axles, FRAME)
    assert wheels.shape == (100, 4)
    np.testing.assert_allclose(np.array(axles_from_wheel_speeds(wheels, FRAME)), axles, rtol=1e-12, atol=1e-15)


def test_straight_command_turns_all_wheels_alike_and_a_left_turn_speeds_the_right_wheels():
    straight = wheel_speeds_from_command(0.3, 0.0, FRAME)
    np.testing.assert_allclose(straight, 0.3 / FRAME.wheel_radius)
    left = wheel_speeds_from_command(0.3, 1.0, FRAME)
    assert left[1] > left[0] and left[3] > left[2]


def test_chord_is_the_arc_chord_in_pure_bending_and_the_cubic_beam_to_second_order():
    psi = np.linspace(-0.9, 0.9, 101)
    np.testing.assert_allclose(chord_length(psi, -psi, 0.5), 0.5 * np.sinc(psi / np.pi), rtol=1e-14)
    # an S-shaped frame: compare with the inextensible cubic beam d = l / (1 + (2 dr^2 - dr df + 2 df^2) / 30)
    df, dr = 0.02, 0.03
    cubic = 0.5 / (1 + (2 * dr**2 - dr * df + 2 * df**2) / 30)
    assert float(chord_length(df, dr, 0.5)) == pytest.approx(cubic, rel=1e-6)
