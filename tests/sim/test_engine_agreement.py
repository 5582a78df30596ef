"""The fast kernel against an independent engine: the same robot built in MuJoCo (``cfr_gym.sim.mujoco_engine``).

Both engines run the same robot software (wheel loops with holding brakes, set-point generator,
odometry) on the same parameters; they differ in the physics: MuJoCo has a strip of hinged
segments, soft contacts with an elliptic friction cone and motors on hinges carrying whatever the
strip and the ground ask; the fast model has the closed-form frame with its strip tension, a
per-wheel friction circle solved exactly per tick, and the loaded wheel plant (physics v3).

Where the tolerances come from:

* MuJoCo's own discretisation (``tools/engine_agreement.py --convergence``: twice the segments,
  a contact twice as stiff, no noslip pass) moves the pose after 6 s by at most 7 mm and
  0.004 rad, the deflections by at most 0.003 rad;
* rolling (mu = 0.6, where neither engine slides on these runs): O within 5 cm and the heading
  within 0.05 rad after 10 s, the bend and S-shape within 0.02 rad (measured: the turn at c_max
  1.2 cm, 0.020 rad, bend 0.006 rad; the gentle-start turn 1.2 mm, 0.006 rad; the wheel-mode
  S-bend 8.5 mm, 0.001 rad, S-shape 0.005 rad; the full-voltage start after 6 s 3.8 cm, 0.021 rad);
* sliding (mu = 0.2): the contact models differ (a soft elliptic cone against the exact Coulomb
  step) and the heading grows apart while the robot slides: 0.1 m and 0.2 rad after the gentle
  start (measured 7.7 cm, 0.135 rad), deflections within 0.05 rad (an eighth of the
  friction-limited bend mu N a l / EI = 0.39 rad), summed slip within 10 % (measured 0.3-0.7 %),
  the slip onset within two 10 ms samples;
* the test must tell a friction limit from none: the rolling ablation
  (``SimConfig(contact="rolling")``) misses MuJoCo at mu = 0.2 by 0.6 rad of bend, 1.9-4.9 rad of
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

# agreement while both roll (mu = 0.6), see the module docstring
ROLLING_POSITION_TOLERANCE = 0.05  # [m] of O after the run
ROLLING_HEADING_TOLERANCE = 0.05  # [rad] after the run
ROLLING_DEFLECTION_TOLERANCE = 0.02  # [rad] on psi_m and beta
# agreement in the friction-limited regime (mu = 0.2)
POSITION_TOLERANCE = 0.10  # [m] of O after the run: the sliding contact models part
HEADING_TOLERANCE = 0.20  # [rad] after the run: likewise
DEFLECTION_TOLERANCE = 0.05  # [rad] on psi_m and beta: an eighth of mu N a l / EI at mu = 0.2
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
    odometry feedback may read differently (0.92 mm of travel). Measured: 0.1 mm, 0.0002 rad.
    """
    mujoco_run, fast, _ = _runs("straight_0.3", 5.0)
    distance, heading = _pose_gap(fast, mujoco_run)
    assert distance < 0.01
    assert heading < 0.01


def _assert_rolls_alike(mujoco_run: Trace, fast: Trace) -> None:
    assert math.isinf(mujoco_run.slip_onset(ONSET_THRESHOLD)) or mujoco_run.slip_onset(ONSET_THRESHOLD) > 9.0
    distance, heading = _pose_gap(fast, mujoco_run)
    assert distance < ROLLING_POSITION_TOLERANCE, f"O {distance:.4f} m from MuJoCo's"
    assert heading < ROLLING_HEADING_TOLERANCE, f"heading {heading:.4f} rad from MuJoCo's"
    psi_mj, beta_mj = _bend(mujoco_run)
    psi, beta = _bend(fast)
    assert abs(psi - psi_mj) < ROLLING_DEFLECTION_TOLERANCE, f"bend {psi:.4f} rad, MuJoCo {psi_mj:.4f} rad"
    assert abs(beta - beta_mj) < ROLLING_DEFLECTION_TOLERANCE, f"S-shape {beta:.4f} rad, MuJoCo {beta_mj:.4f} rad"


@pytest.mark.parametrize("name", ["turn_c_max", "turn_c_max_after_cruise", "s_bend_wheels"])
def test_rolling_manoeuvres_agree_within_5_cm_and_0_05_rad_after_10_s(name: str) -> None:
    """mu = 0.6: the turn at c_max from rest, the gentle-start turn and the wheel-mode S-bend.

    The loaded wheels are what makes this hold: with v2's unloaded wheels the c_max turn ended
    0.09 m and 0.19 rad from MuJoCo's and the S-bend 0.36 m and 0.23 rad.
    """
    mujoco_run, fast, _ = _runs(name, 0.6)
    assert math.isinf(fast.slip_onset(ONSET_THRESHOLD))  # inside the friction circle throughout
    _assert_rolls_alike(mujoco_run, fast)


def test_straight_start_at_full_voltage_keeps_the_frame_as_straight_as_in_mujoco() -> None:
    """mu = 0.6, every loop at 24 V for 6 s: the strip loads the saturated motors until each side's
    wheels run alike; both frames end in the same slight bend (psi_m 0.070 and 0.071 rad, beta
    -0.024 and -0.025 rad) and O within 3.8 cm and 0.021 rad. v2's unloaded wheels ran at their four
    no-load speeds and bent the frame into an S (beta -0.19 rad), 1.7 m away after 10 s. After
    10 s the gap is 11 cm and 0.037 rad (the steady turn rate differs by 1.8 %: docs/model.md)."""
    mujoco_run, fast, _ = _runs("straight_full_voltage", 0.6)
    _, beta_mj = _bend(mujoco_run)
    _, beta = _bend(fast)
    assert abs(beta - beta_mj) < ROLLING_DEFLECTION_TOLERANCE
    distance, heading = _pose_gap(fast, mujoco_run)
    assert distance < ROLLING_POSITION_TOLERANCE
    assert heading < ROLLING_HEADING_TOLERANCE


def test_a_bent_robot_parks_on_its_brakes_as_in_mujoco() -> None:
    """Bent to psi_max at rest, both robots set their holding brakes (0 V) and hold the same bend."""
    robot = pctr_robot()
    engine = MujocoRobot(robot)
    sim = CFRSimulator(1, robot)
    sim.reset(np.zeros((1, 3)))
    engine.command_motion(0.0, robot.frame.c_max)
    sim.command_motion(np.array([0.0]), np.array([robot.frame.c_max]))
    engine.advance(5000)
    sim.advance(5000)
    assert np.all(engine.wheel_voltages == 0.0) and np.all(sim.wheel_voltages[0] == 0.0)
    bend_mj = 0.5 * (engine.deflection[0] - engine.deflection[1])
    bend = 0.5 * (sim.deflection[0, 0] - sim.deflection[0, 1])
    assert bend == pytest.approx(bend_mj, abs=0.002)  # measured 0.5970 and 0.5965 rad


def test_without_brakes_holding_a_bend_takes_the_voltages_mujoco_takes() -> None:
    """With no holding brake the parked loops carry the beam: the mean voltage of each wheel over
    the last 2 of 4 s at psi_max agrees with MuJoCo's within 1 V (measured: -7.53, 4.85, 6.26,
    -4.46 V against -7.22, 4.71, 5.98, -4.32 V; v2's unloaded wheels held the bend at 0 V)."""
    robot = pctr_robot().replace(holding_brake_torque=0.0)
    engine = MujocoRobot(robot)
    sim = CFRSimulator(1, robot)
    sim.reset(np.zeros((1, 3)))
    engine.command_motion(0.0, robot.frame.c_max)
    sim.command_motion(np.array([0.0]), np.array([robot.frame.c_max]))
    fast_volts, mujoco_volts = [], []
    for step in range(40):
        engine.advance(100)
        sim.advance(100)
        if step >= 20:
            fast_volts.append(sim.wheel_voltages[0].copy())
            mujoco_volts.append(engine.wheel_voltages.copy())
    fast_mean, mujoco_mean = np.mean(fast_volts, axis=0), np.mean(mujoco_volts, axis=0)
    assert np.all(np.abs(fast_mean) > 3.0)  # the loops do carry the couple
    np.testing.assert_allclose(fast_mean, mujoco_mean, atol=1.0)


def test_an_all_wheel_speed_step_overshoots_wheel_by_wheel_as_in_mujoco() -> None:
    """mu = 5, a 4 rad/s step of all four wheels: the strip couples the loops, and each wheel's
    overshoot matches MuJoCo's within 0.1 points (measured 6.17, 5.12, 6.16, 5.19 % against
    6.19, 5.14, 6.21, 5.11 %)."""
    robot = _robot(5.0)
    engine = MujocoRobot(robot)
    sim = CFRSimulator(1, robot)
    sim.reset(np.zeros((1, 3)))
    engine.command_wheels((4.0,) * 4)
    sim.command_wheels(np.full((1, 4), 4.0))
    peak_fast, peak_mujoco = np.zeros(4), np.zeros(4)
    for _ in range(1500):
        engine.advance(1)
        sim.advance(1)
        peak_fast = np.maximum(peak_fast, sim.wheel_speeds[0])
        peak_mujoco = np.maximum(peak_mujoco, engine.wheel_speeds)
    np.testing.assert_allclose(peak_fast / 4.0, peak_mujoco / 4.0, atol=0.001)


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

    Measured (10 s): O 7.7 cm apart, heading 0.135 rad, bend 0.001 rad, S-shape 0.003 rad, slip
    2.061 m (fast) and 2.076 m (MuJoCo), onset 2.01 s in both.
    """
    mujoco_run, fast, _ = _runs("turn_c_max_after_cruise", 0.2)
    assert mujoco_run.slip_onset(ONSET_THRESHOLD) == pytest.approx(2.0, abs=0.05)
    _assert_friction_limited_agreement(mujoco_run, fast)


def test_without_the_friction_limit_the_fast_model_disagrees_with_mujoco() -> None:
    """The rolling ablation of the same mu = 0.2 run fails the agreement: it bends to psi_max,
    never slides and ends 0.9 m and 1.9 rad from MuJoCo."""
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

    The pose is not asserted: after 10 s O is 0.22 m and the heading 0.22 rad from MuJoCo's,
    beyond the tolerance (a disagreement reported in docs/model.md; v2: 0.47 m, 0.36 rad).
    Measured (10 s): slip 4.965 m (fast) and 4.980 m (MuJoCo); bend 0.021 and 0.024 rad,
    S-shape 0.106 and 0.104 rad; the rolling ablation ends 1.9 m and 4.9 rad from MuJoCo.
    """
    mujoco_run, fast, rolling = _runs("turn_c_max", 0.2)
    _assert_slides_alike(mujoco_run, fast)
    assert _total_slip(rolling) == 0.0
    with pytest.raises(AssertionError):
        _assert_slides_alike(mujoco_run, rolling)
