"""Beam end loads and the traction that steering takes from each wheel, (9), (10), Table 1.

The frame strip is an Euler-Bernoulli beam clamped square to each axle. With the thesis's beam
convention ``psi_f = delta_f`` and ``psi_r = -delta_r`` (so pure bending is ``psi_f = psi_r``):

.. math::
    M_f = \\frac{2 EI}{l} (2 \\psi_f - \\psi_r), \\quad
    M_r = \\frac{2 EI}{l} (2 \\psi_r - \\psi_f), \\quad
    R = \\frac{M_f - M_r}{l}\\ (9)

    F_m = \\frac{M}{2 a}, \\quad R_a = \\frac{R}{2}, \\quad F_T = \\sqrt{F_m^2 + R_a^2}\\ (10)
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.parameters import FrameParams

FloatArray = NDArray[np.float64]


class BeamLoads(NamedTuple):
    """End loads of the frame strip (9). Moments [N m], transverse force [N]."""

    moment_front: FloatArray
    moment_rear: FloatArray
    transverse_force: FloatArray


class SteeringTraction(NamedTuple):
    """Ground forces that holding the bend takes from each wheel of an axle (10), [N]."""

    longitudinal_front: FloatArray
    longitudinal_rear: FloatArray
    lateral: FloatArray
    total_front: FloatArray
    total_rear: FloatArray


def beam_end_loads(psi_f: ArrayLike, psi_r: ArrayLike, frame: FrameParams) -> BeamLoads:
    """Slope-deflection end moments and the transverse reaction of the frame strip (9).

    ``psi_f``, ``psi_r`` [rad] in the thesis's beam convention (``psi_f = delta_f``,
    ``psi_r = -delta_r``).
    """
    pf = np.asarray(psi_f, dtype=np.float64)
    pr = np.asarray(psi_r, dtype=np.float64)
    scale = 2.0 * frame.bending_stiffness / frame.length
    m_f = scale * (2.0 * pf - pr)
    m_r = scale * (2.0 * pr - pf)
    return BeamLoads(m_f, m_r, (m_f - m_r) / frame.length)


def steering_traction(psi_f: ArrayLike, psi_r: ArrayLike, frame: FrameParams) -> SteeringTraction:
    """Per-wheel traction forces needed to hold the bend (10).

    ``F_m = M / (2a)`` is the longitudinal force at each wheel of an axle (a couple: one wheel
    pushes, the other pulls), ``R_a = R / 2`` the lateral force at each wheel, and
    ``F_T = sqrt(F_m^2 + R_a^2)`` the net traction steering alone takes from a wheel.
    """
    loads = beam_end_loads(psi_f, psi_r, frame)
    two_a = 2.0 * frame.half_track
    fm_f = loads.moment_front / two_a
    fm_r = loads.moment_rear / two_a
    lateral = loads.transverse_force / 2.0
    return SteeringTraction(fm_f, fm_r, lateral, np.hypot(fm_f, lateral), np.hypot(fm_r, lateral))


def wheel_longitudinal_steering_forces(delta_f: ArrayLike, delta_r: ArrayLike, frame: FrameParams) -> FloatArray:
    """Signed longitudinal steering force at each wheel (LF, RF, LR, RR) [N], forward positive.

    To hold ``delta_f > 0`` (front axle turned left of the chord) the strip pushes the axle back
    clockwise, so the ground must turn it anticlockwise: the right wheel pushes, the left pulls.
    The rear axle's couple has the opposite sense, in the thesis's convention ``psi_r = -delta_r``.
    """
    df = np.asarray(delta_f, dtype=np.float64)
    dr = np.asarray(delta_r, dtype=np.float64)
    traction = steering_traction(df, -dr, frame)
    f, r = traction.longitudinal_front, traction.longitudinal_rear
    return np.stack([-f, f, r, -r], axis=-1)
