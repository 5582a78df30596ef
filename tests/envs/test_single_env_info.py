"""The single env builds its info from its robot's rows alone; it equals the batch path's row exactly."""

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.envs.env_base import info_row, row_of
from cfr_gym.envs.robot_batch import COMMON_READINGS
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator
from cfr_gym.sim.simulator import ROW_READINGS
from cfr_gym.tasks import all_env_ids


def assert_identical(row: dict, reference: dict, where: str) -> None:
    """Same keys in the same order; each value of the same type, dtype, shape and bits."""
    assert list(row) == list(reference), where
    for key, value in row.items():
        expected = reference[key]
        assert type(value) is type(expected), f"{where}: {key}"
        assert np.asarray(value).dtype == np.asarray(expected).dtype, f"{where}: {key}"
        assert np.shape(value) == np.shape(expected), f"{where}: {key}"
        np.testing.assert_array_equal(value, expected, err_msg=f"{where}: {key}")


def test_a_row_of_readings_equals_each_property_at_that_row():
    # sliding wheels (a hard turn on ice), so that the computed slip velocity is not all zeros
    sim = CFRSimulator(3, pctr_robot().replace(friction_coefficient=0.05))
    sim.reset()
    sim.command_motion(np.array([0.3, -0.2, 0.1]), np.array([2.9, -2.0, 0.5]))
    sim.advance(400)
    assert sim.wheel_slip_velocity.max() > 0.0
    for i in range(3):
        row = sim.row_readings(i, tuple(ROW_READINGS))
        assert_identical(row, {name: getattr(sim, name)[i] for name in ROW_READINGS}, f"robot {i}")


def test_every_info_reading_is_offered_by_rows():
    assert set(COMMON_READINGS) <= set(ROW_READINGS)


def test_an_unknown_reading_or_robot_is_refused_by_name():
    sim = CFRSimulator(2)
    with pytest.raises(ValueError, match="no reading 'no_such_reading': row_readings offers time, true_pose"):
        sim.row_readings(0, ("no_such_reading",))
    for index in (2, -1, 1.0, True):
        with pytest.raises(IndexError, match=r"index must be an integer in \[0, 2\)"):
            sim.row_readings(index, ("time",))


@pytest.mark.parametrize("env_id", list(all_env_ids()))
def test_the_row_info_equals_the_batch_infos_row_at_every_step(env_id):
    envs = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", max_episode_steps=15)
    stepper = envs.unwrapped._stepper
    envs.reset(seed=3)
    rng = np.random.default_rng(0)
    for k in range(40):  # through autoresets: episode facts and zeroed reward terms too
        envs.step(rng.uniform(-1, 1, (3, *envs.single_action_space.shape)).astype(np.float32))
        batch = stepper.info()
        for i in range(3):
            assert_identical(info_row(stepper.task, stepper.episode, i), row_of(batch, i), f"step {k}, robot {i}")


def test_the_single_envs_info_arrays_are_its_own():
    """An info array handed out is a copy: the next step does not change it."""
    env = gym.make("CFRParking-v1")
    _, info = env.reset(seed=0)
    pose, usage = info["true_pose"].copy(), info["traction_usage"].copy()
    env.step(np.ones(2, dtype=np.float32))
    np.testing.assert_array_equal(info["true_pose"], pose)
    np.testing.assert_array_equal(info["traction_usage"], usage)
