"""Chapter V: the wheel loops, their calibration, the filter and the encoder."""

import dataclasses
import math

import numpy as np
import pytest
from scipy import signal

from cfr_gym.model import wheel_loop
from cfr_gym.model.parameters import WheelLoopParams
from cfr_gym.model.wheel_loop import (
    calibrate_wheel_loops,
    closed_loop_step_metrics,
    pctr_robot,
    step_metrics,
    wheel_transfer_functions,
)
from cfr_gym.sim import CFRSimulator, SimConfig
from cfr_gym.sim.sim_config import speed_sensor_zoh

WHEELS = pctr_robot().wheels


def test_calibration_reproduces_5_percent_overshoot_with_each_wheels_own_k_c():
    for metrics in closed_loop_step_metrics(WHEELS):
        assert metrics.overshoot == pytest.approx(0.05, abs=1e-6)
        assert metrics.settling_time < 1.0


def test_calibration_sets_the_mean_no_load_speed():
    assert WHEELS.plant_gains is not None
    no_load = [b * WHEELS.supply_voltage / p for b, p in zip(WHEELS.plant_gains, WHEELS.plant_poles, strict=True)]
    assert np.mean(no_load) == pytest.approx(WHEELS.no_load_speed)
    assert len(set(np.round(no_load, 6))) == 4  # the four wheels differ, as on the robot


def test_calibration_follows_its_inputs():
    slower = calibrate_wheel_loops(WheelLoopParams(plant_poles=(15.0, 15.0, 15.0, 15.0), target_overshoot=0.10))
    for metrics in closed_loop_step_metrics(slower):
        assert metrics.overshoot == pytest.approx(0.10, abs=1e-6)


def test_plant_has_poles_at_zero_and_minus_p():
    for wheel in range(4):
        _, den = wheel_transfer_functions(WHEELS, wheel).plant
        poles = np.sort(np.roots(den).real)
        np.testing.assert_allclose(poles, [-WHEELS.plant_poles[wheel], 0.0], atol=1e-12)
        assert 12.0 <= WHEELS.plant_poles[wheel] <= 15.5


def test_filter_attenuates_40_db_at_the_encoder_rate_of_3_cm_per_s():
    num, den = wheel_transfer_functions(WHEELS, 0).encoder_filter
    target = 2 * math.pi * 32.7  # [rad/s], (96)
    _, response = signal.freqs(num, den, worN=[target])
    assert 20 * np.log10(abs(response[0])) == pytest.approx(-40.0, abs=0.5)
    _, at_cutoff = signal.freqs(num, den, worN=[20.5])
    assert 20 * np.log10(abs(at_cutoff[0])) == pytest.approx(-6.02, abs=0.01)  # zeta = 1: two poles at omega_f


def test_encoder_step_is_2_pi_over_500():
    assert WHEELS.encoder_step == pytest.approx(2 * math.pi / 500)
    assert WHEELS.encoder_step * pctr_robot().frame.wheel_radius == pytest.approx(0.917e-3, abs=1e-6)


def test_transfer_functions_are_accepted_by_python_control():
    control = pytest.importorskip("control")
    tfs = wheel_transfer_functions(WHEELS, 2)
    closed = control.tf(*tfs.closed_loop)
    # the same loop assembled by python-control from its pieces (figure 9)
    forward = control.tf(*tfs.controller) * control.tf(*tfs.plant) * control.tf([1.0, 0.0], [1.0])
    assembled = control.minreal(control.feedback(forward, control.tf(*tfs.encoder_filter)), verbose=False)
    t = np.linspace(0, 4, 4001)
    ours = control.step_response(closed, T=t).outputs
    theirs = control.step_response(assembled, T=t).outputs
    np.testing.assert_allclose(ours, theirs, atol=1e-6)
    assert np.max(ours) == pytest.approx(1.05, abs=1e-3)


def test_step_metrics_knows_a_second_order_answer():
    zeta, wn = 0.5, 10.0
    metrics = step_metrics(np.array([wn**2]), np.array([1.0, 2 * zeta * wn, wn**2]))
    assert metrics.overshoot == pytest.approx(math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2)), rel=1e-4)
    assert metrics.peak_time == pytest.approx(math.pi / (wn * math.sqrt(1 - zeta**2)), abs=2e-4)


@pytest.mark.parametrize("quantise", [False, True])
def test_simulated_wheels_overshoot_5_percent_to_a_speed_step(quantise):
    """The 1 kHz nonlinear loop (saturation, encoder counts) against the thesis's 5 % +/- 2 %."""
    sim = CFRSimulator(1, config=SimConfig(encoder_quantisation=quantise))
    sim.reset()
    sim.command_wheels(np.full((1, 4), 4.0))  # 0.29 m/s, the thesis's working speed
    speeds = []
    for _ in range(3000):
        sim.advance(1)
        speeds.append(sim.wheel_speeds[0])
    speeds = np.array(speeds)
    final = speeds[-1000:].mean(axis=0)
    overshoot = speeds.max(axis=0) / final - 1
    np.testing.assert_allclose(final, 4.0, rtol=2e-3)
    assert np.all(np.abs(overshoot - 0.05) <= 0.02), overshoot
    assert np.all(np.abs(sim.wheel_voltages) < WHEELS.supply_voltage)


def test_the_stored_pctr_calibration_is_what_calibration_returns():
    # pctr_robot() skips the one-second calibration by using the stored result; it must be the same
    # loops (to the root search's own tolerance, xtol 1e-10, should another LAPACK round differently)
    calibrated = calibrate_wheel_loops(WheelLoopParams())
    stored = wheel_loop.PCTR_CALIBRATED_WHEELS
    assert stored.plant_gains == pytest.approx(calibrated.plant_gains, rel=1e-9)
    assert stored.k_c_scale == pytest.approx(calibrated.k_c_scale, rel=1e-9)
    assert dataclasses.replace(stored, plant_gains=None, k_c_scale=None) == WheelLoopParams()
    assert pctr_robot().wheels is stored


def test_pctr_robot_calibrates_afresh_when_the_stored_result_is_for_other_defaults(monkeypatch):
    stale = dataclasses.replace(wheel_loop.PCTR_CALIBRATED_WHEELS, pi_zero=12.0)
    monkeypatch.setattr(wheel_loop, "PCTR_CALIBRATED_WHEELS", stale)
    fresh = wheel_loop.pctr_robot.__wrapped__()  # past the process-wide cache
    assert fresh.wheels == calibrate_wheel_loops(WheelLoopParams())
    assert fresh.wheels.pi_zero == WheelLoopParams().pi_zero


@pytest.mark.parametrize(("omega_f", "dt"), [(20.5, 0.01), (20.5, 0.002), (7.3, 0.05)])
def test_the_speed_sensor_discretisation_is_scipy_signal_cont2discrete_zoh(omega_f, dt):
    a, b, c = speed_sensor_zoh(omega_f, dt)
    system = signal.tf2ss([omega_f * omega_f, 0.0], [1.0, 2.0 * omega_f, omega_f * omega_f])
    ad, bd, cd, dd, _ = signal.cont2discrete(system, dt, method="zoh")
    np.testing.assert_array_equal(a, ad)
    np.testing.assert_array_equal(b, bd[:, 0])
    np.testing.assert_array_equal(c, cd[0, :])
    assert dd[0, 0] == 0.0  # strictly proper: no direct term to drop
