"""Bad input gets a clear error naming the input and its allowed range; no NaN leaves the simulator."""

import numpy as np
import pytest

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig, kernels

C_MAX = pctr_robot().frame.c_max


U_MAX = pctr_robot().max_speed


@pytest.mark.parametrize(
    ("u", "c", "message"),
    [
        (np.nan, 0.0, rf"u \[m/s\] of robot 0 must be finite and within \[-{U_MAX:.6g}, {U_MAX:.6g}\], got nan"),
        (0.1, np.inf, rf"c \[1/m\] of robot 0 must be finite and within \[-{C_MAX:.6g}, {C_MAX:.6g}\], got inf"),
        (0.1, -3.5, r"c \[1/m\] of robot 0 must be finite and within .* got -3.5"),
        (2.0, 0.0, r"u \[m/s\] of robot 0 must be finite and within .* got 2.0"),
    ],
)
def test_bad_motion_commands_are_refused_by_name_and_range(u, c, message):
    sim = CFRSimulator(1)
    with pytest.raises(ValueError, match=message):
        sim.command_motion(u, c)


def test_bad_wheel_commands_name_the_wheel():
    sim = CFRSimulator(2)
    wheels = np.zeros((2, 4))
    wheels[1, 2] = np.nan
    with pytest.raises(
        ValueError, match=r"wheel speed left_rear \[rad/s\] of robot 1 must be finite and within \[-15, 15\]"
    ):
        sim.command_wheels(wheels)


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda s: s.command_motion(np.zeros(2), np.zeros(3)),
            r"c must have shape \(3,\), got \(2,\)|u must have shape",
        ),
        (lambda s: s.command_wheels(np.zeros((3, 3))), r"wheel_speeds must have shape \(3, 4\)"),
        (lambda s: s.reset(poses=np.zeros((3, 2))), r"poses must have shape \(3, 3\)"),
        (lambda s: s.reset(poses=np.full((3, 3), np.nan)), r"poses must be finite"),
        (lambda s: s.reset(deflections=np.full((3, 2), 1.2)), r"deflections must lie within"),
        (lambda s: s.reset(indices=[5]), r"indices must lie in \[0, 2\]"),
        (lambda s: s.advance(-1), r"ticks must be an integer >= 0"),
        (lambda s: s.advance(2.5), r"ticks must be an integer >= 0"),
        (lambda s: s.set_odometry_scale(np.zeros((3, 4))), r"odometry scale must lie in"),
    ],
)
def test_wrong_shapes_and_values_raise(call, message):
    with pytest.raises(ValueError, match=message):
        call(CFRSimulator(3))


@pytest.mark.parametrize("n", [0, -1, 2.0, True])
def test_batch_size_must_be_a_positive_integer(n):
    with pytest.raises(ValueError, match="num_robots must be an integer >= 1"):
        CFRSimulator(n)


def test_uncalibrated_robot_is_refused():
    from cfr_gym.model.parameters import RobotParams

    with pytest.raises(ValueError, match="not calibrated"):
        CFRSimulator(1, robot=RobotParams())


def test_bad_sim_config_is_refused():
    with pytest.raises(ValueError, match=r"SimConfig.dt must lie in \(0, 0.01\]"):
        SimConfig(dt=0.0)
    with pytest.raises(ValueError, match=r"bend_feedback_gain must lie in \[0, 50\]"):
        SimConfig(bend_feedback_gain=-1.0)
    for threads in (-1, 1.5, True, 10_000):
        with pytest.raises(ValueError, match=r"SimConfig.threads must be an integer in \[0, \d+\]"):
            SimConfig(threads=threads)


def test_the_kernel_runs_serially_by_default_and_threaded_only_when_asked():
    # beside a learner numba's threads fight the learner's for the cores: one thread is the default
    assert CFRSimulator(1024)._advance is kernels.advance_serial
    assert CFRSimulator(1024, config=SimConfig(threads=0))._advance is kernels.advance_parallel
    assert CFRSimulator(8, config=SimConfig(threads=0))._advance is kernels.advance_serial  # below the threshold


def test_a_refused_command_leaves_the_previous_one_in_force():
    sim = CFRSimulator(1)
    sim.reset()
    sim.command_motion(0.2, 0.0)
    with pytest.raises(ValueError):
        sim.command_motion(np.nan, 0.0)
    sim.advance(3000)
    assert sim.measured_speed[0] == pytest.approx(0.2, abs=0.01)


def test_random_commands_at_and_inside_the_bounds_never_produce_nan():
    rng = np.random.default_rng(3)
    sim = CFRSimulator(64, config=SimConfig(threads=0, parallel_threshold=1))
    sim.reset(poses=rng.uniform(-3, 3, (64, 3)))
    robot = pctr_robot()
    for k in range(400):
        if k % 2:
            u = rng.choice([-1.0, 1.0], 64) * robot.max_speed * rng.choice([1.0, 1 - 1e-12, 0.5], 64)
            sim.command_motion(u, rng.choice([-1.0, 1.0], 64) * C_MAX * rng.choice([1.0, 0.999999], 64))
        else:
            sim.command_wheels(rng.uniform(-1, 1, (64, 4)) * robot.max_wheel_speed)
        sim.advance(25)
        state = sim.state_array()
        assert np.all(np.isfinite(state))
    assert np.all(np.abs(sim.deflection) <= robot.frame.deflection_stop)
    assert np.all(np.abs(sim.wheel_voltages) <= robot.wheels.supply_voltage)
