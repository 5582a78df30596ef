"""The MuJoCo engine behind the envs: ``SimConfig(engine="mujoco")`` and ``cfr-gym benchmark --engine mujoco``.

The robot software is the same on both engines; the physics differs (``cfr_gym.sim.mujoco_engine``).
Where the tolerances of the side-by-side runs come from:

* straight, 0.3 m/s for 2 s, and turn, 0.2 m/s at c = 1 1/m for 2 s: both engines' motors carry
  the beam's load (the fast model's since physics v3) and nothing slides, so only numerics
  separate them: MuJoCo's own discretisation (0.004 rad and 7 mm over 6 s, ``tools/engine_agreement.py
  --convergence``) and one encoder count that the two runs' bend feedback may read differently,
  ``r_w step / a`` = 0.0046 rad of heading, at most 2.8 mm over the 0.6 m driven. 1 cm and
  0.01 rad for both; measured (``tools/mujoco_engine_figures.py --only runs``): 0.1 mm and
  0.00003 rad straight, 0.1 mm and 0.0002 rad on the turn, where both bends peak at 0.247 rad
  at 0.37 s and end at 0.239 rad. (Before the fast model's wheels carried the beam its bend
  overshot to 0.287 rad on this turn and the engines ended 6.4 mm and 0.037 rad apart.)
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("mujoco")

from gymnasium.utils.env_checker import check_env

import cfr_gym  # noqa: F401
from cfr_gym.cli import main
from cfr_gym.evaluation.scenarios import thesis_suite
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig, kernels, layout
from cfr_gym.sim import mujoco_engine as engine_module
from cfr_gym.sim.mujoco_engine import MujocoSimulator, odometry_tick
from cfr_gym.tasks import TASKS

MUJOCO = SimConfig(engine="mujoco")
ENV_IDS = [env_id for task in TASKS.values() for env_id in task.env_ids]


# ----------------------------------------------------------------------------- the switch


def test_the_engine_switch_is_validated():
    assert SimConfig().engine == "fast"
    with pytest.raises(ValueError, match=r"SimConfig.engine must be one of \('fast', 'mujoco'\), got 'bullet'"):
        SimConfig(engine="bullet")


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        ({"wheel_dynamics": False, "contact": "rolling"}, "wheel_dynamics=False"),
        ({"contact": "rolling"}, "contact='rolling'"),
    ],
)
def test_settings_without_a_mujoco_counterpart_are_refused(settings, message):
    with pytest.raises(ValueError, match=message):
        gym.make("CFRParking-v1", sim_config=SimConfig(engine="mujoco", **settings))


def test_without_mujoco_the_error_is_one_line_naming_the_extra(monkeypatch):
    engine_module._mujoco.cache_clear()
    monkeypatch.setitem(sys.modules, "mujoco", None)  # import mujoco now raises ImportError
    try:
        with pytest.raises(ImportError) as caught:
            gym.make("CFRParking-v1", sim_config=MUJOCO)
    finally:
        engine_module._mujoco.cache_clear()
    message = str(caught.value)
    assert 'pip install "cfr-gym[mujoco]"' in message
    assert "\n" not in message


# ----------------------------------------------------------------------------- the envs


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_env_passes_the_env_checker_on_mujoco(env_id):
    env = gym.make(env_id, sim_config=MUJOCO)
    assert isinstance(env.unwrapped._batch.sim, MujocoSimulator)
    check_env(env.unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_observations_and_info_are_the_fast_engines(env_id):
    envs = [gym.make(env_id), gym.make(env_id, sim_config=MUJOCO)]
    assert envs[0].observation_space == envs[1].observation_space
    assert envs[0].action_space == envs[1].action_space
    resets = [env.reset(seed=3) for env in envs]
    assert set(resets[0][1]) == set(resets[1][1])
    action = envs[0].action_space.sample()
    steps = [env.step(action) for env in envs]
    (_, _, _, _, info_fast), (obs_mj, reward_mj, _, _, info_mj) = steps
    assert set(info_fast) == set(info_mj)
    for key, value in info_fast.items():
        assert np.shape(value) == np.shape(info_mj[key]), key
    assert envs[1].observation_space.contains(obs_mj)
    assert math.isfinite(reward_mj)
    # the MuJoCo robot moved (the state rows are its own, not left at the start)
    assert not np.array_equal(info_mj["true_pose"], resets[1][1].get("true_pose", np.zeros(3)))
    assert info_mj["time"] == pytest.approx(envs[1].unwrapped.step_seconds)


def test_randomisation_reaches_the_mujoco_robot():
    env = gym.make(
        "CFRParking-v1",
        sim_config=MUJOCO,
        randomisation={"friction": (0.1, 0.2), "encoder_counts": (400, 600), "plant_mismatch": 0.2,
                       "odometry_noise": 0.05},
    )  # fmt: skip
    env.reset(seed=5)
    batch = env.unwrapped._batch
    robot = batch.robots[0]
    engine = batch.sim._engines[0]
    assert engine.robot == robot
    assert engine.mu == robot.frame.friction_coefficient
    assert 0.1 <= engine.mu <= 0.2
    assert engine._step == pytest.approx(2.0 * math.pi / robot.wheels.encoder_counts)
    assert np.all(np.abs(engine.odometry_scale - 1.0) <= 0.05)
    assert np.any(engine.odometry_scale != 1.0)


# ----------------------------------------------------------------------------- the simulator


def _drive(sim: CFRSimulator, u: float, c: float, seconds: float) -> None:
    sim.reset()
    sim.command_motion(np.array([u]), np.array([c]))
    sim.advance(round(seconds / sim.dt))


@pytest.mark.parametrize(
    ("u", "c", "position_tolerance", "heading_tolerance"),
    [(0.3, 0.0, 0.01, 0.01), (0.2, 1.0, 0.01, 0.01)],
    ids=["straight", "turn"],
)
def test_the_engines_agree_on_a_short_drive(u, c, position_tolerance, heading_tolerance):
    """Tolerances derived in the module docstring."""
    fast, mujoco = CFRSimulator(1), MujocoSimulator(1)
    for sim in (fast, mujoco):
        _drive(sim, u, c, 2.0)
    gap = fast.true_pose[0] - mujoco.true_pose[0]
    assert math.hypot(gap[0], gap[1]) < position_tolerance
    assert abs(gap[2]) < heading_tolerance
    assert mujoco.true_pose[0, 2] == pytest.approx(u * c * 2.0, abs=0.1 * u * 2.0 + heading_tolerance)
    # odometry is integrated from MuJoCo's encoder counts: it follows MuJoCo's robot, not the fast one's
    odometry_gap = mujoco.odometry_pose[0] - mujoco.true_pose[0]
    assert math.hypot(odometry_gap[0], odometry_gap[1]) < 0.01
    assert mujoco.distance_travelled[0] == pytest.approx(2.0 * u, rel=0.05)
    assert mujoco.true_speed[0] == pytest.approx(u, abs=0.01)
    assert mujoco.measured_speed[0] == pytest.approx(u, abs=0.01)


def test_every_state_column_the_fast_simulator_writes_is_filled():
    """After a turn, each column the fast simulator has written (non-zero) holds MuJoCo's value too,
    and the readings are the MuJoCo robot's own."""
    rows = []
    for sim in (CFRSimulator(1), MujocoSimulator(1)):
        sim.reset(np.array([[0.3, -0.2, 0.4]]))
        sim.command_motion(np.array([0.25]), np.array([1.5]))
        sim.advance(700)
        rows.append(sim.state_array()[0])
    written = set(np.flatnonzero(rows[0] != 0.0).tolist())
    assert len(written) > 50
    # a chain of rigid bodies has no along-chord mismatch: MuJoCo's is 0 by its physics
    mismatch = {layout.CHORD_MISMATCH_RATE, layout.CHORD_MISMATCH_DISTANCE}
    assert sorted(i for i in written - mismatch if rows[1][i] == 0.0) == []
    assert rows[1][sorted(mismatch)].tolist() == [0.0, 0.0]
    assert np.all(np.isfinite(rows[1]))
    engine = sim._engines[0]
    np.testing.assert_array_equal(sim.true_pose[0], engine.true_pose)
    np.testing.assert_array_equal(sim.deflection[0], engine.deflection)
    np.testing.assert_array_equal(sim.wheel_speeds[0], engine.wheel_speeds)
    np.testing.assert_array_equal(sim.wheel_angles[0], engine.wheel_angles)
    np.testing.assert_array_equal(sim.encoder_counts[0], engine.counts)
    np.testing.assert_array_equal(sim.wheel_voltages[0], engine.wheel_voltages)
    np.testing.assert_array_equal(sim.wheel_setpoints[0], engine.setpoints)
    np.testing.assert_array_equal(sim.sensed_wheel_speeds[0], engine.sensed)
    np.testing.assert_array_equal(sim.odometry_deflection[0], engine.odometry_deflection)
    np.testing.assert_array_equal(sim.wheel_slip_distance[0], engine.slip_distance)
    assert sim.time[0] == pytest.approx(0.7)


def test_commands_are_checked_as_the_fast_simulator_checks_them():
    fast, mujoco = CFRSimulator(2), MujocoSimulator(2)
    bad_calls = [
        lambda s: s.command_motion(np.array([0.2, 5.0]), np.zeros(2)),
        lambda s: s.command_motion(np.zeros(2), np.array([np.nan, 0.0])),
        lambda s: s.command_wheels(np.full((2, 4), 100.0)),
        lambda s: s.command_wheels(np.zeros((1, 4))),
        lambda s: s.advance(-1),
        lambda s: s.reset(np.zeros((2, 2))),
        lambda s: s.reset(deflections=np.full((2, 2), 1.2)),
        lambda s: s.set_odometry_scale(2.0),
    ]
    for call in bad_calls:
        errors = []
        for sim in (fast, mujoco):
            with pytest.raises(ValueError) as caught:
                call(sim)
            errors.append(str(caught.value))
        assert errors[0] == errors[1]


def test_a_batch_runs_each_robot_as_a_single_one():
    batch = MujocoSimulator(2)
    batch.reset(np.array([[0.0, 0.0, 0.0], [1.0, -1.0, 2.0]]))
    batch.command_wheels(np.array([[3.0, 4.0, 3.0, 4.0], [-2.0, 1.0, 0.5, 0.0]]))
    batch.advance(100)
    starts = (([0.0, 0.0, 0.0], [3.0, 4.0, 3.0, 4.0]), ([1.0, -1.0, 2.0], [-2.0, 1.0, 0.5, 0.0]))
    for i, (pose, wheels) in enumerate(starts):
        single = MujocoSimulator(1)
        single.reset(np.array([pose]))
        single.command_wheels(np.array([wheels]))
        single.advance(100)
        np.testing.assert_array_equal(batch.state_array()[i], single.state_array()[0])


def test_a_bent_start_is_the_bend_asked_for():
    sim = MujocoSimulator(1)
    sim.reset(np.array([[0.5, -0.2, 1.0]]), deflections=np.array([[0.2, 0.1]]))  # an S-shaped start
    np.testing.assert_allclose(sim.deflection[0], [0.2, 0.1], atol=1e-9)
    np.testing.assert_allclose(sim.true_pose[0], [0.5, -0.2, 1.0], atol=1e-9)
    np.testing.assert_allclose(sim.odometry_deflection[0], [0.2, 0.1], atol=0.0)
    state = sim.state_view()
    assert not state.flags.writeable


def test_friction_and_odometry_scale_reach_the_physics():
    """A slippery floor makes the c_max turn slide; a wheel radius believed 4 % long makes odometry count 4 % long."""
    robot = pctr_robot()
    slides = {}
    for mu in (0.1, 0.6):
        sim = MujocoSimulator(1, robot.replace(friction_coefficient=0.3))
        sim.set_robot_params(robot.replace(friction_coefficient=mu))
        with pytest.raises(RuntimeError, match="reset them before advancing"):
            sim.advance(1)  # a new MuJoCo model
        _drive(sim, 0.3, robot.frame.c_max, 1.0)
        slides[mu] = float(sim.wheel_slip_distance[0].sum())
    assert slides[0.1] > 0.1  # [m] a sliding robot
    # creep of sticking contacts only: under 0.5 mm/s each (tools/engine_agreement.py), 2 mm for 4 wheels in 1 s
    assert slides[0.6] < 0.002  # measured 1.4 mm
    sim = MujocoSimulator(1)
    sim.set_odometry_scale(1.04)
    _drive(sim, 0.3, 0.0, 1.0)
    assert sim.odometry_pose[0, 0] == pytest.approx(1.04 * sim.true_pose[0, 0], rel=0.01)


def _bend_then_park(sim: CFRSimulator) -> tuple[float, float]:
    """Bend at rest to c_max for 1.5 s, then zero set-points for 0.5 s: psi_m [rad] before and after."""
    sim.reset()
    sim.command_motion(np.array([0.0]), np.array([sim.robot_params().frame.c_max]))
    sim.advance(1500)
    before = sim.deflection[0].copy()
    sim.command_wheels(np.zeros((1, 4)))
    sim.advance(500)
    after = sim.deflection[0]
    return 0.5 * (before[0] - before[1]), 0.5 * (after[0] - after[1])


def test_parked_wheels_hold_a_bend_with_their_brakes():
    """The firmware parks still wheels with zero set-points on their holding brakes (the drive off),
    which hold the c_max bend at 0 V; without brakes the PI loops hold it with their voltages."""
    robot = pctr_robot()
    sim = MujocoSimulator(1, robot)
    bent, parked = _bend_then_park(sim)
    assert bent == pytest.approx(robot.frame.psi_max, abs=0.02)
    assert abs(parked - bent) < 0.002
    np.testing.assert_array_equal(sim.wheel_voltages[0], np.zeros(4))
    # without a brake no wheel parks: the PI holds the bend, with voltage
    free = dataclasses.replace(robot, wheels=dataclasses.replace(robot.wheels, holding_brake_torque=0.0))
    sim = MujocoSimulator(1, free)
    held = _bend_then_park(sim)[1]
    assert abs(held - bent) < 0.02
    assert np.all(np.abs(sim.wheel_voltages[0]) > 1.0)


def test_the_energy_books_close_on_mujoco():
    """Bending to c_max at rest: the motors' work K V dTheta is the strip's strain energy plus the
    motors' C omega^2 losses (and a little creep), as on the fast engine.

    Measured (2 s): 8.514 J of work on both engines, MuJoCo's books closing within 0.01 %; the
    tolerance is the 1 % the fast engine's books are held to (tests/sim/test_energy.py).
    """
    robot = pctr_robot()
    sim = MujocoSimulator(1, robot)
    sim.reset()
    sim.command_motion(np.array([0.0]), np.array([robot.frame.c_max]))
    sim.advance(2000)
    books = {k: float(v[0]) for k, v in sim.energy.items()}
    spent = books["strain_energy"] + books["kinetic_energy"] + books["damping_loss"] + books["friction_loss"]
    assert books["motor_work"] > 5.0  # [J]
    assert books["motor_work"] == pytest.approx(spent, rel=0.01)
    assert books["strain_energy"] > 2.0  # [J] the c_max bend
    assert books["friction_loss"] < 0.01 * books["motor_work"]  # it rolls: creep only


def test_traction_usage_reads_the_slide_not_the_chatter():
    """While sliding, MuJoCo's normal forces chatter (0-10 x the static load within a tick); the
    reading divides each wheel's ground force by its own normal force, so it stays at or below 1."""
    robot = pctr_robot().replace(friction_coefficient=0.2)
    sim = MujocoSimulator(1, robot)
    sim.reset()
    sim.command_motion(np.array([0.3]), np.array([robot.frame.c_max]))
    peaks = []
    for _ in range(20):
        sim.advance(50)
        peaks.append(sim.traction_usage[0])
    peaks = np.array(peaks)
    assert float(sim.wheel_slip_velocity[0].max()) > 0.05  # it slides
    assert peaks.max() <= 1.0 + 1e-6
    assert peaks.max() > 0.99  # at the friction limit


def test_a_non_finite_state_raises(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes its warning to MUJOCO_LOG.TXT here
    sim = MujocoSimulator(1)
    sim.reset()
    sim.command_motion(np.array([0.2]), np.array([0.0]))
    sim._engines[0].data.qvel[0] = np.nan
    with pytest.raises(FloatingPointError, match=r"robot\(s\) \[0\]"):
        sim.advance(5)


@pytest.mark.parametrize("seed", range(3))
def test_odometry_runs_the_fast_models_kinematics(seed):
    rng = np.random.default_rng(seed)
    length, stop, dt = 0.5, 0.9, 1e-3
    for _ in range(50):
        x, y, phi, df, dr = rng.uniform(-1.0, 1.0, 5) * (2.0, 2.0, 3.0, 0.6, 0.6)
        uf, ur, wf, wr = rng.uniform(-1.0, 1.0, 4) * (0.4, 0.4, 4.0, 4.0)
        pose, deflection = odometry_tick((x, y, phi), (df, dr), uf, ur, wf, wr, length, stop, dt)
        chord = length * math.sin(0.5 * (df - dr)) / (0.5 * (df - dr)) / (1.0 + 0.1 * (0.5 * (df + dr)) ** 2)
        fast_pose, fast_defl, *_ = kernels._frame_tick(
            (x, y, phi, math.sin(phi), math.cos(phi)),
            (df, math.sin(df), math.cos(df), dr, math.sin(dr), math.cos(dr), chord),
            uf, ur, wf, wr, 0.0, 0.0, length, stop, dt,
        )  # fmt: skip
        np.testing.assert_allclose(pose, fast_pose[:3], rtol=0, atol=1e-14)
        np.testing.assert_allclose(deflection, (fast_defl[0], fast_defl[3]), rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------- the benchmark


def _scenario_file(tmp_path, scenario) -> str:
    path = tmp_path / "scenarios.json"
    path.write_text(json.dumps([scenario.to_dict()]))
    return str(path)


def test_indiveri_parks_a_thesis_start_on_mujoco_from_the_cli(tmp_path, capsys):
    """Figure 17's start phi0 = 0, theta0 = pi/4 (the fast engine parks it in 21.9 s)."""
    scenario = thesis_suite()[0]
    out = tmp_path / "out"
    code = main(["benchmark", "--scenarios", _scenario_file(tmp_path, scenario), "--engine", "mujoco",
                 "--policies", "indiveri", "--out", str(out), "--no-plots", "--workers", "1",
                 "--no-progress"])  # fmt: skip
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert results["engine"] == "mujoco"
    assert results["versions"]["mujoco"].count(".") >= 1
    (episode,) = results["episodes"]
    assert episode["metrics"]["success"] == 1.0
    assert episode["metrics"]["time_to_success"] == pytest.approx(21.9, rel=0.1)
    assert "on the mujoco engine" in capsys.readouterr().out


def test_the_fast_engine_is_recorded_too(tmp_path):
    scenario = thesis_suite()[0]
    scenario = type(scenario)(scenario.name, scenario.env, {}, scenario.start_pose, 0.5, scenario.seed)
    out = tmp_path / "out"
    code = main(["benchmark", "--scenarios", _scenario_file(tmp_path, scenario), "--policies", "indiveri",
                 "--out", str(out), "--no-plots", "--workers", "1", "--no-progress"])  # fmt: skip
    assert code == 0
    assert json.loads((out / "results.json").read_text())["engine"] == "fast"


@pytest.mark.slow
def test_the_quick_suite_runs_on_mujoco_from_the_cli(tmp_path):
    """As the user types it; the single-scenario test above covers the same path in the default run."""
    out = tmp_path / "out"
    code = main(["benchmark", "--suite", "quick", "--engine", "mujoco", "--policies", "indiveri", "--out", str(out),
                 "--no-plots", "--no-progress"])  # fmt: skip
    assert code == 0
    results = json.loads((out / "results.json").read_text())
    assert results["engine"] == "mujoco" and results["complete"]
    assert all(e["metrics"]["success"] == 1.0 for e in results["episodes"])


@pytest.mark.slow
def test_evaluate_runs_on_mujoco_from_the_cli(capsys):
    """As the user types it; ``with_engine`` and the single-scenario benchmark cover the same path by default."""
    code = main(["evaluate", "--policy", "indiveri", "--env", "CFRParking-v1", "--suite", "quick", "--engine", "mujoco",
                 "--workers", "1"])  # fmt: skip
    assert code == 0
    assert "mujoco engine" in capsys.readouterr().out


def test_the_engine_reaches_every_env_of_a_benchmark():
    from cfr_gym.evaluation.benchmark import with_engine
    from cfr_gym.evaluation.scenarios import Scenario

    given = [
        Scenario("a", "CFRParking-v1", {}, (1.0, 0.0, 0.0), 1.0, 0),
        Scenario("b", "CFRPathFollow-v1", {"path": "line", "sim_config": {"bend_feedback_gain": 1.0}}, None, 1.0, 0),
    ]
    assert with_engine(given, "fast") == given
    mujoco = with_engine(given, "mujoco")
    assert mujoco[0].env_kwargs == {"sim_config": {"engine": "mujoco"}}
    assert mujoco[1].env_kwargs == {"path": "line", "sim_config": {"bend_feedback_gain": 1.0, "engine": "mujoco"}}
    assert given[1].env_kwargs["sim_config"] == {"bend_feedback_gain": 1.0}  # the caller's scenarios are kept
    with pytest.raises(ValueError, match=r"engine must be one of \('fast', 'mujoco'\), got 'ode'"):
        with_engine(given, "ode")
    odd = [Scenario("c", "CFRParking-v1", {"sim_config": SimConfig()}, None, 1.0, 0)]
    with pytest.raises(ValueError, match=r"scenario 'c': env_kwargs\['sim_config'\] must be a dict"):
        with_engine(odd, "mujoco")


def test_a_pickled_env_continues_as_the_original():
    """Process pools and Ray ship envs by pickle: the MuJoCo model and data travel with the env."""
    import pickle

    env = gym.make("CFRParking-v1", sim_config={"engine": "mujoco"})
    env.reset(seed=0)
    for _ in range(5):
        env.step(np.array([0.5, 0.3]))
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        np.testing.assert_array_equal(env.step(np.array([0.5, -0.3]))[0], twin.step(np.array([0.5, -0.3]))[0])
