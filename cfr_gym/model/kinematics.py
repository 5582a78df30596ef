"""Equivalent curvature kinematics of the compliant frame in pure bending, (16)-(21).

Pure bending ("Case 1"): the axles sit at ``delta_f = -delta_r = psi`` relative to the chord
joining their midpoints, and the equivalent centre ``O`` (the chord's midpoint) moves as a
unicycle of speed ``u`` [m/s] and curvature ``c`` [1/m]:

.. math::
    c = \\frac{2 \\psi}{l \\cos \\psi}\\ (16), \\qquad
    u_f = u_r = \\frac{u}{\\cos \\psi}\\ (19), \\qquad
    \\phi_f = \\phi + \\psi,\\ \\phi_r = \\phi - \\psi\\ (20)

and the four wheel speeds follow from the velocity Jacobian (21). Every function here is
vectorised over NumPy arrays and pure (no state).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from cfr_gym.model.parameters import FrameParams

FloatArray = NDArray[np.float64]

_NEWTON_ITERATIONS = 60


def curvature_from_deflection(psi: ArrayLike, length: float) -> FloatArray:
    """Equivalent curvature ``c = 2 psi / (l cos psi)`` [1/m] of a frame bent by ``psi`` [rad] (16).

    ``psi`` must lie in (-pi/2, pi/2); ``length`` is ``l`` [m].
    """
    psi_arr = np.asarray(psi, dtype=np.float64)
    if not np.all(np.abs(psi_arr) < math.pi / 2):
        raise ValueError("psi must lie in (-pi/2, pi/2) rad")
    return 2.0 * psi_arr / (length * np.cos(psi_arr))


def deflection_from_curvature(c: ArrayLike, length: float) -> FloatArray:
    """Deflection ``psi`` [rad] that gives equivalent curvature ``c`` [1/m]: solves (18).

    (18) is ``psi / cos(psi) = c l / 2``. Written as ``g(psi) = psi - y cos(psi) = 0`` with
    ``y = |c| l / 2``, ``g`` is increasing and convex on [0, pi/2), so Newton's method from
    ``min(y, pi/2)`` (where ``g >= 0``) converges monotonically for every finite ``c``; the sign
    is restored at the end. Accurate to machine precision over the whole range.
    """
    c_arr = np.asarray(c, dtype=np.float64)
    if not np.all(np.isfinite(c_arr)):
        raise ValueError("c must be finite")
    y = np.abs(c_arr) * (0.5 * length)
    psi = np.minimum(y, math.pi / 2)
    for _ in range(_NEWTON_ITERATIONS):
        step = (psi - y * np.cos(psi)) / (1.0 + y * np.sin(psi))
        psi = psi - step
        if np.all(np.abs(step) <= 1e-15 * np.maximum(1.0, psi)):
            break
    return np.copysign(psi, c_arr)


def axle_motion_from_command(
    u: ArrayLike, c: ArrayLike, psi_rate: ArrayLike, frame: FrameParams
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Axle speeds and heading rates for a pure-bending command, (17), (19), (20).

    Args:
        u: speed of ``O`` [m/s].
        c: equivalent curvature [1/m], ``|c| <= c_max``.
        psi_rate: ``psi'`` [rad/s], the rate at which the bend changes.
        frame: the frame parameters.

    Returns:
        ``(u_f, u_r, phi_f_rate, phi_r_rate)``: axle-midpoint speeds [m/s] and axle heading
        rates [rad/s], with ``phi_f' = u c + psi'`` and ``phi_r' = u c - psi'``.
    """
    u_arr = np.asarray(u, dtype=np.float64)
    c_arr = np.asarray(c, dtype=np.float64)
    psi = deflection_from_curvature(c_arr, frame.length)
    axle_speed = u_arr / np.cos(psi)
    heading_rate = u_arr * c_arr
    psi_rate_arr = np.asarray(psi_rate, dtype=np.float64)
    return axle_speed, axle_speed, heading_rate + psi_rate_arr, heading_rate - psi_rate_arr


def wheel_speeds_from_axles(
    u_f: ArrayLike, u_r: ArrayLike, phi_f_rate: ArrayLike, phi_r_rate: ArrayLike, frame: FrameParams
) -> FloatArray:
    """Wheel angular speeds [rad/s] from axle motion, the velocity Jacobian (21).

    Left wheel minus, right wheel plus: ``w_l = (u - a phi') / r_w``, ``w_r = (u + a phi') / r_w``.
    Returns an array whose last axis is ``(LF, RF, LR, RR)``.
    """
    a, r = frame.half_track, frame.wheel_radius
    uf, ur = np.asarray(u_f, dtype=np.float64), np.asarray(u_r, dtype=np.float64)
    wf, wr = np.asarray(phi_f_rate, dtype=np.float64), np.asarray(phi_r_rate, dtype=np.float64)
    return np.stack([(uf - a * wf) / r, (uf + a * wf) / r, (ur - a * wr) / r, (ur + a * wr) / r], axis=-1)


def wheel_speeds_from_command(u: ArrayLike, c: ArrayLike, frame: FrameParams, psi_rate: ArrayLike = 0.0) -> FloatArray:
    """The four wheel-speed set-points [rad/s] for a command ``(u, c)``: (18)-(21) chained."""
    return wheel_speeds_from_axles(*axle_motion_from_command(u, c, psi_rate, frame), frame)


def axles_from_wheel_speeds(
    wheel_speeds: ArrayLike, frame: FrameParams
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Inverse of (21): ``(u_f, u_r, phi_f', phi_r')`` from wheel speeds ``(..., 4)`` [rad/s].

    Each axle is a differential drive: ``u = r_w (w_l + w_r) / 2``, ``phi' = r_w (w_r - w_l) / (2 a)``.
    """
    w = np.asarray(wheel_speeds, dtype=np.float64)
    r, a = frame.wheel_radius, frame.half_track
    u_f = 0.5 * r * (w[..., 0] + w[..., 1])
    u_r = 0.5 * r * (w[..., 2] + w[..., 3])
    phi_f_rate = r * (w[..., 1] - w[..., 0]) / (2.0 * a)
    phi_r_rate = r * (w[..., 3] - w[..., 2]) / (2.0 * a)
    return u_f, u_r, phi_f_rate, phi_r_rate


def chord_length(delta_f: ArrayLike, delta_r: ArrayLike, length: float) -> FloatArray:
    """Distance ``d`` [m] between the axle midpoints for deflections ``delta_f``, ``delta_r`` [rad].

    Split the deflections into the symmetric bend ``psi_m = (delta_f - delta_r) / 2`` (pure
    bending, a circular arc under equal end moments: chord ``l sin(psi_m) / psi_m``, exact) and
    the antisymmetric S-shape ``beta = (delta_f + delta_r) / 2``. The inextensible cubic beam
    (docs/model.md, "The frame") gives ``d = l / (1 + psi_m^2 / 6 + beta^2 / 10)`` to second order; we take

    .. math::  d = l \\, \\frac{\\sin \\psi_m}{\\psi_m} \\, \\frac{1}{1 + \\beta^2 / 10}

    which is exact in pure bending (so the general model reduces exactly to (16)-(21)) and
    agrees with the cubic beam to second order otherwise.
    """
    df = np.asarray(delta_f, dtype=np.float64)
    dr = np.asarray(delta_r, dtype=np.float64)
    psi_m = 0.5 * (df - dr)
    beta = 0.5 * (df + dr)
    return length * np.sinc(psi_m / math.pi) / (1.0 + beta * beta / 10.0)
