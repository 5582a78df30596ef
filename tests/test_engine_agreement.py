"""The fast kernel against an independent engine: the same robot built in MuJoCo (``cfr_gym.sim.mujoco_engine``).

Both engines run the same robot software (wheel loops, set-point generator, odometry) on the
same parameters; they differ in the physics: MuJoCo has a strip of hinged segments, soft
contacts with an elliptic friction cone and motors that feel every load; the fast model has the
closed-form frame, a per-wheel friction circle and wheels that follow their calibrated plant.

Where the tolerances come from:

* MuJoCo's own discretisation (``tools/engine_agreement.py --convergence``: twice the segments,
  a contact twice as stiff, no noslip pass) moves the pose after 6 s by at most 7 mm and
  0.004 rad, the deflections by at most 0.003 rad: negligible against everything below;
* without friction in play the engines already differ: the fast model's rolling wheels do not
  feel the beam's end loads, MuJoCo's motors do (at c_max and 0.3 m/s MuJoCo's right front motor
  saturates at 24 V carrying the beam couple). On the steady turn at c_max, mu = 0.6, where both
  roll, O ends 0.09 m and the heading 0.19 rad apart after 10 s. The friction limit must not add
  more than that: 0.1 m and 0.2 rad are the pose tolerances of the friction-limited runs;
* deflections within 0.05 rad, a sixth of the friction-limited bend mu N a l / EI (0.29 rad at
  mu = 0.2); the summed slip distance within 10 %; the slip onset within two 10 ms samples;
* the test must tell a friction limit from none: the rolling ablation
  (``SimConfig(contact="rolling")``) misses MuJoCo at mu = 0.2 by 0.6 rad of bend, 1 to 5 rad of
  heading and all of the slip, and is asserted to fail the same agreement.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

pytest.importorskip("mujoco")

from cfr_gym.model.parameters import RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig
from cfr_gym.sim.mujoco_engine import MujocoRobot, Scenario, Trace, run_fast, run_mujoco, standard_scenarios

DURATION = 10.0  # [s] simulated per turning scenario
STRAIGHT_DURATION = 6.0  # [s] of the straight rolling run
ONSET_THRESHOLD = 0.005  # [m/s] a contact "slides": 10x MuJoCo's creep of a sticking contact

# agreement in the friction-limited regime (mu = 0.2), see the module docstring
POSITION_TOLERANCE = 0.10  # [m] of O after the run: the engines' gap on the rolling turn at c_max
HEADING_TOLERANCE = 0.20  # [rad] after the run: likewise
DEFLECTION_TOLERANCE = 0.05  # [rad] on psi_m and beta: a sixth of mu N a l / EI at mu = 0.2
SLIP_TOLERANCE = 0.10  # relative, on the slip distance summed over the wheels
ONSET_TOLERANCE = 0.02  # [s] two samples of the 10 ms traces


def _robot(mu: float) -> RobotParams:
    return pctr_robot().replace(friction_coefficient=mu)


@cache
def _runs(name: str, mu: float) -> tuple[Trace, Trace, Trace]:
    """(MuJoCo, fast, fast rolling ablation) traces of a scenario; computed once per test run."""
    scenario = _scenario(name)
    robot = _robot(mu)
    return run_mujoco(scenario, robot), run_fast(scenario, robot, "friction"), run_fast(scenario, robot, "rolling")


def _scenario(name: str) -> Scenario:
    if name == "straight_0.3":
        return Scenario(name, ((STRAIGHT_DURATION, "motion", (0.3, 0.0)),))
    if name == "straight_full_voltage":
        return standard_scenarios(pctr_robot(), STRAIGHT_DURATION)[name]
    return standard_scenarios(pctr_robot(), DURATION)[name]


def _bend(trace: Trace) -> tuple[float, float]:
    """(psi_m, beta) [rad] at the end of a trace."""
    d = trace.deflection[-1]
    return 0.5 * (d[0] - d[1]), 0.5 * (d[0] + d[1])


def _pose_gap(a: Trace, b: Trace) -> tuple[float, float]:
    """(distance [m], |heading difference| [rad]) between the final poses."""
    return math.hypot(*(a.pose[-1, :2] - b.pose[-1, :2])), abs(a.pose[-1, 2] - b.pose[-1, 2])


def _total_slip(trace: Trace) -> float:
    return float(trace.slip_distance[-1].sum())


# ----------------------------------------------------------------------------- same software


@pytest.mark.parametrize(
    ("mode", "command"),
    [
        ("motion", (0.3, 2.9)),
        ("motion", (1.0, -1.0)),
        ("wheels", (3.5, 4.5, -2.0, 15.0)),
        ("wheels", (0.0, 0.0, 1.0, 0.0)),
    ],
)
@pytest.mark.parametrize("chord_feedforward", [True, False])
def test_the_mujoco_robot_runs_the_fast_models_controller(
    mode: str, command: tuple[float, ...], chord_feedforward: bool
) -> None:
    """From rest, the first tick's set-points and motor voltages are the fast model's exactly.

    The MuJoCo runner carries its own copy of the robot's software (set-point generator with
    the chord feedforward and bend feedback, PI with anti-windup); this catches the copy
    drifting from ``cfr_gym.sim.kernels``.
    """
    robot = pctr_robot()
    config = SimConfig(chord_feedforward=chord_feedforward)
    engine = MujocoRobot(robot, config=config)
    sim = CFRSimulator(1, robot, config)
    sim.reset(np.zeros((1, 3)))
    if mode == "motion":
        command = (command[0], min(command[1], robot.frame.c_max))
        engine.command_motion(*command)
        sim.command_motion(np.array([command[0]]), np.array([command[1]]))
    else:
        engine.command_wheels(command)
        sim.command_wheels(np.array([command]))
    engine.advance(1)
    sim.advance(1)
    np.testing.assert_allclose(engine.setpoints, sim.wheel_setpoints[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(engine.wheel_voltages, sim.wheel_voltages[0], rtol=1e-12, atol=1e-12)


def test_the_mujoco_robot_stands_on_the_fast_models_normal_loads() -> None:
    """At rest every wheel carries m g / 4, as the fast model's friction limit mu N assumes."""
    robot = pctr_robot()
    engine = MujocoRobot(robot)
    normal = engine.contact_forces()[:, 0]
    np.testing.assert_allclose(normal, robot.frame.normal_load_per_wheel, rtol=1e-3)


# ----------------------------------------------------------------------------- rolling regime


def test_rolling_regime_straight_run_agrees_to_millimetres() -> None:
    """mu = 5, 0.3 m/s straight for 6 s: O within 1 cm and the heading within 0.01 rad.

    The loops stay far from saturation and the frame straight, so only numerics separate the
    engines: MuJoCo's own spread (7 mm, 0.004 rad) plus one encoder count that the two runs'
    odometry feedback may read differently (0.92 mm of travel, ``r_w step / a`` = 0.0046 rad of
    heading). Measured: 1.2 mm, 0.004 rad.
    """
    mujoco_run, fast, _ = _runs("straight_0.3", 5.0)
    distance, heading = _pose_gap(fast, mujoco_run)
    assert distance < 0.01
    assert heading < 0.01


def test_steady_turn_at_c_max_rolls_and_bends_alike_at_mu_0_6() -> None:
    """0.3 m/s at c_max on the nominal floor: mu N holds the bend, so both engines roll and bend alike.

    No contact of either engine slides faster than the onset threshold, the fast model holds
    psi_max (within 0.01 rad: its bend feedback's deadband is 0.0023 rad), and the final bend and
    S-shape agree within the deflection tolerance (measured after 10 s: bend 0.006 rad, S-shape
    0.016 rad, MuJoCo's S-shape drifting while its right front motor saturates). The pose is not
    asserted here: this run's pose gap is what the pose tolerances of the friction-limited runs
    are made of (module docstring).
    """
    mujoco_run, fast, _ = _runs("turn_c_max", 0.6)
    assert math.isinf(mujoco_run.slip_onset(ONSET_THRESHOLD))
    assert math.isinf(fast.slip_onset(ONSET_THRESHOLD))
    psi_mj, beta_mj = _bend(mujoco_run)
    psi_fast, beta_fast = _bend(fast)
    assert psi_fast == pytest.approx(pctr_robot().frame.psi_max, abs=0.01)
    assert abs(psi_fast - psi_mj) < DEFLECTION_TOLERANCE
    assert abs(beta_fast - beta_mj) < DEFLECTION_TOLERANCE


# ----------------------------------------------------------------------------- friction limit


def _assert_friction_limited_agreement(mujoco_run: Trace, other: Trace) -> None:
    distance, heading = _pose_gap(other, mujoco_run)
    assert distance < POSITION_TOLERANCE, f"O {distance:.3f} m from MuJoCo's"
    assert heading < HEADING_TOLERANCE, f"heading {heading:.3f} rad from MuJoCo's"
    _assert_slides_alike(mujoco_run, other)


def _assert_slides_alike(mujoco_run: Trace, other: Trace) -> None:
    psi_mj, beta_mj = _bend(mujoco_run)
    psi, beta = _bend(other)
    assert abs(psi - psi_mj) < DEFLECTION_TOLERANCE, f"bend {psi:.3f} rad, MuJoCo {psi_mj:.3f} rad"
    assert abs(beta - beta_mj) < DEFLECTION_TOLERANCE, f"S-shape {beta:.3f} rad, MuJoCo {beta_mj:.3f} rad"
    assert _total_slip(other) == pytest.approx(_total_slip(mujoco_run), rel=SLIP_TOLERANCE)
    onset, onset_mj = other.slip_onset(ONSET_THRESHOLD), mujoco_run.slip_onset(ONSET_THRESHOLD)
    assert abs(onset - onset_mj) <= ONSET_TOLERANCE, f"slip onset {onset:.3f} s, MuJoCo {onset_mj:.3f} s"


def test_friction_limited_turn_agrees_with_mujoco() -> None:
    """mu = 0.2: 2 s straight at 0.15 m/s, then c_max for 8 s. Both engines start to slide as the
    bend starts, neither gets near psi_max, and pose, bend, slip and onset agree.

    Measured (10 s): O 4.0 cm apart, heading 0.129 rad, bend 0.004 rad, S-shape 0.030 rad, slip
    2.34 m (fast) and 2.30 m (MuJoCo), onset 2.02 s and 2.01 s.
    """
    mujoco_run, fast, _ = _runs("turn_c_max_after_cruise", 0.2)
    assert mujoco_run.slip_onset(ONSET_THRESHOLD) == pytest.approx(2.0, abs=0.05)
    _assert_friction_limited_agreement(mujoco_run, fast)


def test_without_the_friction_limit_the_fast_model_disagrees_with_mujoco() -> None:
    """The rolling ablation of the same mu = 0.2 run fails the agreement: it bends to psi_max,
    never slides and ends 1 m and 2 rad from MuJoCo."""
    mujoco_run, _, rolling = _runs("turn_c_max_after_cruise", 0.2)
    with pytest.raises(AssertionError):
        _assert_friction_limited_agreement(mujoco_run, rolling)
    psi_mj, _ = _bend(mujoco_run)
    psi_rolling, _ = _bend(rolling)
    assert psi_rolling - psi_mj > 10 * DEFLECTION_TOLERANCE
    assert math.isinf(rolling.slip_onset(ONSET_THRESHOLD))
    assert _pose_gap(rolling, mujoco_run)[1] > 5 * HEADING_TOLERANCE


def test_turn_at_c_max_from_rest_on_a_slippery_floor_slides_as_in_mujoco() -> None:
    """mu = 0.2, 0.3 m/s at c_max from rest: both engines slide from the first ticks, slide the
    same distance and keep the same small bend; the rolling ablation slides none.

    The pose is not asserted: after 10 s O is 0.47 m and the heading 0.36 rad from MuJoCo's,
    beyond the tolerance (a disagreement reported in docs/model.md). Measured (10 s): slip 5.21 m
    (fast) and 5.23 m (MuJoCo); bend 0.037 and 0.013 rad, S-shape 0.071 and 0.067 rad; the
    rolling ablation ends 1.8 m and 5.3 rad from MuJoCo.
    """
    mujoco_run, fast, rolling = _runs("turn_c_max", 0.2)
    _assert_slides_alike(mujoco_run, fast)
    assert _total_slip(rolling) == 0.0
    with pytest.raises(AssertionError):
        _assert_slides_alike(mujoco_run, rolling)


# ----------------------------------------------------------------------------- the loaded motors


def test_straight_start_at_full_voltage_keeps_the_frame_straight_as_in_mujoco() -> None:
    """mu = 0.6, every loop at 24 V for 6 s: in both engines the strip loads the saturated motors
    (the fast model's wheels carry the beam since physics v3), so the frame's S-shape agrees.

    Measured (6 s, ``tools/engine_agreement.py --scenario straight_full_voltage --mu 0.6
    --duration 6``): S-shape -0.0243 rad (fast) and -0.0251 rad (MuJoCo), bend 0.0695 and
    0.0709 rad, O 3.8 cm and the heading 0.021 rad apart. Before the wheels carried the beam the
    fast model bent into an S of about -0.2 rad here.
    """
    mujoco_run, fast, _ = _runs("straight_full_voltage", 0.6)
    _, beta_mj = _bend(mujoco_run)
    _, beta = _bend(fast)
    assert abs(beta - beta_mj) < DEFLECTION_TOLERANCE
