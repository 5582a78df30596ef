"""The fast kernel against an independent engine: the same robot built in MuJoCo (``mujoco_robot.py``).

Both engines run the same robot software (wheel loops, set-point generator, odometry) on the
same parameters; they differ in the physics: MuJoCo has a strip of hinged segments, soft
contacts with an elliptic friction cone and motors that feel every load; the fast model has the
closed-form frame, a per-wheel friction circle and rolling wheels that follow their calibrated
plant. What the tolerances below are made of:

* MuJoCo's own discretisation (measured by ``tools/engine_agreement.py --convergence``: twice the
  segments, a contact twice as stiff, no noslip pass) moves the pose after 6 s by at most about
  1.5 cm and 0.015 rad and the deflections by at most 0.003 rad;
* the fast model's rolling wheels do not feel the beam's end loads, MuJoCo's do: while the frame
  bends, and wherever a loop runs near the supply voltage, MuJoCo's wheels lag their set-points.
  In the rolling regime this makes the heading rate of a turn 3 to 4 % lower in MuJoCo (not
  asserted here; see docs/model.md, "Independent check: MuJoCo"). Over the 1 to 2 rad that the
  friction-limited runs turn, that is 0.04 to 0.08 rad of heading;
* the test must tell a friction limit from none: the rolling ablation
  (``SimConfig(contact="rolling")``) misses MuJoCo at mu = 0.2 by 0.6 rad of bend, about 1 rad of
  heading and all of the slip, so each tolerance is set between the two differences above and
  what the missing friction limit gives, and the ablation is asserted to fail it.
"""

from __future__ import annotations

import math
from functools import cache

import numpy as np
import pytest

pytest.importorskip("mujoco")

from mujoco_robot import MujocoRobot, Scenario, Trace, run_fast, run_mujoco, standard_scenarios

from cfr_gym.model.parameters import RobotParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator

DURATION = 6.0  # [s] simulated per scenario: long enough for a steady turn, short for the suite
ONSET_THRESHOLD = 0.005  # [m/s] a contact "slides": 10x MuJoCo's creep of a sticking contact

# agreement in the friction-limited regime (mu = 0.2), see the module docstring
POSITION_TOLERANCE = 0.10  # [m] of O after the run
HEADING_TOLERANCE = 0.15  # [rad] after the run: 2x the unmodelled motor-load effect
DEFLECTION_TOLERANCE = 0.05  # [rad] on psi_m and beta: 1/12 of psi_max, 15x MuJoCo's own spread
SLIP_TOLERANCE = 0.10  # relative, on the slip distance summed over the wheels
ONSET_TOLERANCE = 0.02  # [s] two samples of the 10 ms traces


def _robot(mu: float) -> RobotParams:
    return pctr_robot().replace(friction_coefficient=mu)


@cache
def _runs(name: str, mu: float) -> tuple[Trace, Trace, Trace]:
    """(MuJoCo, fast, fast rolling ablation) traces of a scenario; computed once per session."""
    scenario = _scenario(name)
    robot = _robot(mu)
    return run_mujoco(scenario, robot), run_fast(scenario, robot, "friction"), run_fast(scenario, robot, "rolling")


def _scenario(name: str) -> Scenario:
    if name == "straight_0.3":
        return Scenario(name, ((DURATION, "motion", (0.3, 0.0)),))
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
    [("motion", (0.3, 2.9)), ("motion", (1.0, -1.0)), ("wheels", (3.5, 4.5, -2.0, 15.0))],
)
def test_the_mujoco_robot_runs_the_fast_models_controller(mode: str, command: tuple[float, ...]) -> None:
    """From rest, the first tick's set-points and motor voltages are the fast model's exactly.

    The MuJoCo runner carries its own copy of the robot's software (set-point generator with
    the chord feedforward and bend feedback, PI with anti-windup); this catches the copy
    drifting from ``cfr_gym.sim.kernels``.
    """
    robot = pctr_robot()
    engine = MujocoRobot(robot)
    sim = CFRSimulator(1, robot)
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

    The loops stay far from saturation and the frame straight, so nothing but the two engines'
    numerics separates them (measured: 1.2 mm, 0.004 rad).
    """
    mujoco_run, fast, _ = _runs("straight_0.3", 5.0)
    distance, heading = _pose_gap(fast, mujoco_run)
    assert distance < 0.01
    assert heading < 0.01


@pytest.mark.parametrize("mu", [5.0, 0.6])
def test_steady_turn_at_c_max_rolls_and_bends_alike(mu: float) -> None:
    """0.3 m/s at c_max: where mu N holds the bend, both engines roll and reach the same bend.

    No contact of either engine slides faster than the onset threshold, and the final bend and
    S-shape agree within 0.01 rad (both hold pure bending at psi_max by the same feedback;
    measured 0.005 rad). The heading is not compared here: MuJoCo's right front motor saturates
    carrying the beam couple, which the fast model's rolling wheel does not feel.
    """
    mujoco_run, fast, _ = _runs("turn_c_max", mu)
    assert math.isinf(mujoco_run.slip_onset(ONSET_THRESHOLD))
    assert math.isinf(fast.slip_onset(ONSET_THRESHOLD))
    psi_mj, beta_mj = _bend(mujoco_run)
    psi_fast, beta_fast = _bend(fast)
    assert psi_fast == pytest.approx(pctr_robot().frame.psi_max, abs=0.01)
    assert abs(psi_fast - psi_mj) < 0.01
    assert abs(beta_fast - beta_mj) < 0.01


# ----------------------------------------------------------------------------- friction limit


def _assert_friction_limited_agreement(mujoco_run: Trace, other: Trace) -> None:
    distance, heading = _pose_gap(other, mujoco_run)
    psi_mj, beta_mj = _bend(mujoco_run)
    psi, beta = _bend(other)
    assert distance < POSITION_TOLERANCE, f"O {distance:.3f} m from MuJoCo's"
    assert heading < HEADING_TOLERANCE, f"heading {heading:.3f} rad from MuJoCo's"
    assert abs(psi - psi_mj) < DEFLECTION_TOLERANCE, f"bend {psi:.3f} rad, MuJoCo {psi_mj:.3f} rad"
    assert abs(beta - beta_mj) < DEFLECTION_TOLERANCE, f"S-shape {beta:.3f} rad, MuJoCo {beta_mj:.3f} rad"
    assert _total_slip(other) == pytest.approx(_total_slip(mujoco_run), rel=SLIP_TOLERANCE)
    assert abs(other.slip_onset(ONSET_THRESHOLD) - mujoco_run.slip_onset(ONSET_THRESHOLD)) <= ONSET_TOLERANCE


def test_friction_limited_turn_agrees_with_mujoco() -> None:
    """mu = 0.2: 2 s straight at 0.15 m/s, then c_max. Both engines slide when the bend starts,
    neither reaches psi_max, and pose, bend, slip and onset agree within the stated tolerances.

    Measured (6 s): O 1.4 cm apart, heading 0.064 rad, bend 0.006 rad, S-shape 0.002 rad, slip
    1.21 m in both (0.3 %), onset 2.01 s in both.
    """
    mujoco_run, fast, _ = _runs("turn_c_max_after_cruise", 0.2)
    assert mujoco_run.slip_onset(ONSET_THRESHOLD) == pytest.approx(2.0, abs=0.05)
    _assert_friction_limited_agreement(mujoco_run, fast)


def test_without_the_friction_limit_the_fast_model_disagrees_with_mujoco() -> None:
    """The rolling ablation of the same mu = 0.2 run fails the agreement: it bends to psi_max,
    never slides and turns about 1 rad further than MuJoCo."""
    mujoco_run, _, rolling = _runs("turn_c_max_after_cruise", 0.2)
    with pytest.raises(AssertionError):
        _assert_friction_limited_agreement(mujoco_run, rolling)
    psi_mj, _ = _bend(mujoco_run)
    psi_rolling, _ = _bend(rolling)
    assert psi_rolling - psi_mj > 10 * DEFLECTION_TOLERANCE
    assert math.isinf(rolling.slip_onset(ONSET_THRESHOLD))
    assert _pose_gap(rolling, mujoco_run)[1] > 4 * HEADING_TOLERANCE


def test_turn_at_c_max_from_rest_on_a_slippery_floor_slides_as_in_mujoco() -> None:
    """mu = 0.2, 0.3 m/s at c_max from rest: both engines slide from the first ticks and slide
    the same distance; the rolling ablation slides none and ends far from MuJoCo's pose.

    Measured (6 s): slip 3.09 m (fast) and 3.10 m (MuJoCo); final heading 0.08 rad apart, O
    0.26 m apart on a path of 1.8 m (the bend differs: 0.055 rad fast, 0.010 rad MuJoCo, so the
    pose is not held to the tolerances of the gentler start above); rolling ablation 1.7 m and
    3 rad from MuJoCo.
    """
    mujoco_run, fast, rolling = _runs("turn_c_max", 0.2)
    assert fast.slip_onset(ONSET_THRESHOLD) == pytest.approx(
        mujoco_run.slip_onset(ONSET_THRESHOLD), abs=ONSET_TOLERANCE
    )
    assert _total_slip(fast) == pytest.approx(_total_slip(mujoco_run), rel=SLIP_TOLERANCE)
    assert _pose_gap(fast, mujoco_run)[1] < HEADING_TOLERANCE
    assert _total_slip(rolling) == 0.0
    assert _pose_gap(rolling, mujoco_run)[1] > 4 * HEADING_TOLERANCE
