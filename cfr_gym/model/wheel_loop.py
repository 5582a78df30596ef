"""The wheel-speed loop of chapter V as linear transfer functions, and the plant calibration.

Per wheel (figure 9), with the speed error fed to the PI and the encoder angle filtered and
differentiated for feedback:

.. math::
    G_P(s) = \\frac{b}{s (s + p)}, \\quad
    G_C(s) = K_C \\frac{s + z}{s}\\ (99), \\quad
    G_F(s) = \\frac{\\omega_f^2}{(s + \\omega_f)^2}\\ (97)

The closed loop from the speed set-point to the true wheel speed is

.. math::
    T(s) = \\frac{G_C G_P s}{1 + G_C G_P G_F s}
         = \\frac{K b (s + z)(s + \\omega_f)^2}{s (s + p)(s + \\omega_f)^2 + K b \\omega_f^2 (s + z)}

The transfer functions are returned as ``(num, den)`` coefficient arrays (highest power first),
the form ``scipy.signal.TransferFunction(num, den)`` and ``control.tf(num, den)`` take.

Calibration. The thesis's plant gains (its table 2) are lost and its K_C values are in units it
does not state, so the loop gain ``G = K_C b`` of each wheel is found from the behaviour the
thesis reports: with the PI zero at -11 and the filter at omega_f, each wheel's closed loop
overshoots 5 % to a speed step. That fixes ``G_i`` per wheel (given its pole ``p_i``). The one
remaining unknown, the SI size of the thesis's K_C unit, is set so that the four wheels' mean
no-load speed at the supply voltage (``b_i V / p_i``) equals the assumed no-load speed.

The calibration takes about a second (a root search over step responses per wheel), so the
PCTR's default loops (:func:`pctr_robot`) come from a stored result of it; a test checks that the
stored figures are what :func:`calibrate_wheel_loops` returns, and any other loop set is
calibrated when asked. SciPy's ``signal`` and ``optimize`` are imported by the functions that
use them, so that making an environment does not load them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from cfr_gym.model.parameters import WHEEL_NAMES, FrameParams, RobotParams, WheelLoopParams, per_wheel

FloatArray = NDArray[np.float64]
Polynomial = FloatArray
TransferFunctionData = tuple[Polynomial, Polynomial]


@dataclass(frozen=True)
class WheelTransferFunctions:
    """The linear pieces of one wheel loop, each ``(num, den)`` in descending powers of ``s``.

    Attributes:
        plant: ``G_P`` [rad/V]: motor voltage to wheel angle.
        controller: ``G_C`` [V/(rad/s)]: speed error to voltage (PI).
        encoder_filter: ``G_F`` (dimensionless): encoder angle to filtered angle.
        speed_sensor: ``G_F s`` [1/s]: encoder angle to sensed wheel speed.
        open_loop: ``G_C G_P G_F s``: the loop gain (the integrator cancelled by the derivative).
        closed_loop: set-point speed to true wheel speed.
        closed_loop_sensed: set-point speed to sensed wheel speed.
    """

    plant: TransferFunctionData
    controller: TransferFunctionData
    encoder_filter: TransferFunctionData
    speed_sensor: TransferFunctionData
    open_loop: TransferFunctionData
    closed_loop: TransferFunctionData
    closed_loop_sensed: TransferFunctionData


def _loop_polynomials(loop_gain: float, pole: float, zero: float, omega_f: float) -> tuple[Polynomial, Polynomial]:
    """Numerator and denominator of the closed loop T(s) for loop gain ``G = K_C b``."""
    filter_den = np.array([1.0, 2.0 * omega_f, omega_f * omega_f])
    num = loop_gain * np.polymul([1.0, zero], filter_den)
    closing = loop_gain * omega_f * omega_f * np.array([1.0, zero])
    den = np.asarray(np.polyadd(np.polymul([1.0, pole, 0.0], filter_den), closing), dtype=np.float64)
    return num, den


def wheel_transfer_functions(wheels: WheelLoopParams, wheel: int) -> WheelTransferFunctions:
    """Transfer functions of wheel ``wheel`` (0..3 = LF, RF, LR, RR) of a calibrated loop set."""
    if wheel not in range(4):
        raise ValueError(f"wheel must be one of 0..3 ({WHEEL_NAMES}), got {wheel!r}")
    if not wheels.is_calibrated:
        raise ValueError("wheel loops are not calibrated: call calibrate_wheel_loops() first")
    assert wheels.plant_gains is not None
    b, p = wheels.plant_gains[wheel], wheels.plant_poles[wheel]
    k = wheels.k_c_si[wheel]
    z, wf = wheels.pi_zero, wheels.filter_cutoff
    filter_den = np.array([1.0, 2.0 * wf, wf * wf])
    plant = (np.array([b]), np.array([1.0, p, 0.0]))
    controller = (np.array([k, k * z]), np.array([1.0, 0.0]))
    encoder_filter = (np.array([wf * wf]), filter_den)
    speed_sensor = (np.array([wf * wf, 0.0]), filter_den)
    open_loop = (k * b * wf * wf * np.array([1.0, z]), np.polymul([1.0, p, 0.0], filter_den))
    num, den = _loop_polynomials(k * b, p, z, wf)
    sensed = (k * b * wf * wf * np.array([1.0, z]), den)
    return WheelTransferFunctions(plant, controller, encoder_filter, speed_sensor, open_loop, (num, den), sensed)


@dataclass(frozen=True)
class StepMetrics:
    """Unit-step response figures of a closed wheel loop.

    Attributes:
        overshoot: peak over final value, minus 1 (0.05 = 5 %).
        peak_time: [s] time of the peak.
        settling_time: [s] last time the response is outside +/- 2 % of its final value.
    """

    overshoot: float
    peak_time: float
    settling_time: float


def step_response(num: Polynomial, den: Polynomial, t: FloatArray) -> FloatArray:
    """Unit-step response of a stable, strictly proper or proper ``num/den`` at times ``t`` [s].

    Uses the partial-fraction (modal) form ``y(t) = k + sum_i r_i exp(p_i t)`` of ``num / (s den)``,
    which is exact and vectorised; falls back to ``scipy.signal.step`` for repeated poles.
    """
    from scipy import signal  # deferred: about a second of imports that making an env does not need

    poles = np.roots(den)
    gaps = np.abs(poles[:, None] - poles[None, :]) + np.eye(poles.size)
    if poles.size and np.min(gaps) < 1e-6 * max(1.0, float(np.max(np.abs(poles)))):
        return np.asarray(signal.step((num, den), T=t)[1], dtype=np.float64)
    residues, step_poles, direct = signal.residue(num, np.polymul(den, [1.0, 0.0]))
    y = np.real(np.exp(np.outer(t, step_poles)) @ residues)
    if direct.size:
        y = y + np.real(direct[-1]) * (t == 0.0)
    return np.asarray(y, dtype=np.float64)


def step_metrics(num: Polynomial, den: Polynomial, horizon: float = 4.0, samples: int = 40001) -> StepMetrics:
    """Overshoot, peak time and 2 % settling time of a stable ``num/den`` with non-zero DC gain."""
    if np.any(np.roots(den).real >= 0.0):
        return StepMetrics(math.inf, math.nan, math.inf)
    t = np.linspace(0.0, horizon, samples)
    y = step_response(num, den, t)
    final = float(np.polyval(num, 0.0) / np.polyval(den, 0.0))
    peak = int(np.argmax(y))
    outside = np.nonzero(np.abs(y - final) > 0.02 * abs(final))[0]
    settling = float(t[outside[-1]]) if outside.size else 0.0
    return StepMetrics(float(y[peak] / final - 1.0), float(t[peak]), settling)


def loop_gain_for_overshoot(pole: float, zero: float, omega_f: float, overshoot: float) -> float:
    """Loop gain ``G = K_C b`` [rad/(s^2 (rad/s))] at which the closed loop overshoots ``overshoot``.

    The overshoot rises monotonically with ``G`` over the stable range (the root-locus branches
    from -p and -omega_f leave the real axis along the +/-60 degree asymptotes), so the root is
    bracketed by doubling and found by Brent's method.
    """

    def excess(gain: float) -> float:
        return step_metrics(*_loop_polynomials(gain, pole, zero, omega_f)).overshoot - overshoot

    from scipy import optimize  # deferred with scipy.signal (see step_response)

    low, high = 1e-3, 1.0
    while excess(high) < 0.0:
        low, high = high, 2.0 * high
        if high > 1e9:
            raise ValueError(f"no loop gain reaches {overshoot:.1%} overshoot for pole {pole}")
    return float(optimize.brentq(excess, low, high, xtol=1e-10, rtol=1e-12))


def calibrate_wheel_loops(wheels: WheelLoopParams) -> WheelLoopParams:
    """Fill in ``plant_gains`` and ``k_c_scale`` from the behaviour the thesis reports.

    1. For each wheel, ``G_i = K_C,i b_i`` such that the closed loop (pole ``p_i``, PI zero,
       filter) overshoots ``target_overshoot`` to a speed step.
    2. The K_C unit: ``K_C,i[SI] = s K_C,i[thesis]`` with ``s`` chosen so that the mean
       no-load speed ``b_i V_supply / p_i`` over the wheels equals ``no_load_speed``.
    3. ``b_i = G_i / (s K_C,i)``.

    Returns a copy with both fields set; fields already set are recomputed.
    """
    gains = [
        loop_gain_for_overshoot(p, wheels.pi_zero, wheels.filter_cutoff, wheels.target_overshoot)
        for p in wheels.plant_poles
    ]
    speed_per_scale = [
        g * wheels.supply_voltage / (k * p) for g, k, p in zip(gains, wheels.k_c, wheels.plant_poles, strict=True)
    ]
    scale = float(np.mean(speed_per_scale)) / wheels.no_load_speed
    plant_gains = per_wheel(g / (scale * k) for g, k in zip(gains, wheels.k_c, strict=True))
    return replace(wheels, plant_gains=plant_gains, k_c_scale=scale)


def closed_loop_step_metrics(wheels: WheelLoopParams) -> tuple[StepMetrics, ...]:
    """Linear step-response figures of the four wheels' closed loops (true wheel speed)."""
    return tuple(step_metrics(*wheel_transfer_functions(wheels, i).closed_loop) for i in range(4))


PCTR_CALIBRATED_WHEELS = WheelLoopParams(
    plant_gains=(4.865321348657722, 5.784056916166753, 6.01768217470472, 6.3765536750334615),
    k_c_scale=0.013187049355643344,
)
"""``calibrate_wheel_loops(WheelLoopParams())``, stored: the default loops with ``plant_gains``
[rad/(V s^2)] and ``k_c_scale`` [V s/rad per thesis unit] filled in."""


@lru_cache(maxsize=1)
def pctr_robot() -> RobotParams:
    """The PCTR as modelled here: the thesis and assumed values of docs/model.md, wheel loops calibrated.

    Uses :data:`PCTR_CALIBRATED_WHEELS` while the default loop parameters are the ones it was
    calibrated from, and calibrates afresh when they have been changed.
    """
    defaults = WheelLoopParams()
    stored = PCTR_CALIBRATED_WHEELS
    if replace(stored, plant_gains=None, k_c_scale=None) == defaults:
        return RobotParams(frame=FrameParams(), wheels=stored)
    return RobotParams(frame=FrameParams(), wheels=calibrate_wheel_loops(defaults))
