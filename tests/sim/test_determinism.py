"""Determinism: the same inputs give the same outputs bit for bit; a batch equals single runs."""

import numpy as np

from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.sim import CFRSimulator, SimConfig


def _commands(rng: np.random.Generator, n: int, steps: int, c_max: float) -> tuple[np.ndarray, np.ndarray]:
    return rng.uniform(-0.3, 0.3, (steps, n)), rng.uniform(-c_max, c_max, (steps, n))


def _run(sim: CFRSimulator, u: np.ndarray, c: np.ndarray) -> np.ndarray:
    for k in range(u.shape[0]):
        sim.command_motion(u[k], c[k])
        sim.advance(37)
    return sim.state_array()


def test_same_inputs_give_bitwise_identical_runs():
    rng = np.random.default_rng(7)
    u, c = _commands(rng, 3, 40, pctr_robot().frame.c_max)
    runs = []
    for _ in range(2):
        sim = CFRSimulator(3)
        sim.reset(poses=[[0, 0, 0], [1, 2, 3], [-1, 0.5, -2]])
        runs.append(_run(sim, u, c))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_a_parallel_batch_equals_n_single_runs_with_their_own_parameters():
    n = 70  # above the parallel threshold: with threads=0 (all cores) the batch runs on the prange kernel
    rng = np.random.default_rng(11)
    base = pctr_robot()
    robots = [base.replace(mass=float(m), friction_coefficient=float(mu)) for m, mu in rng.uniform(5, 15, (n, 2))]
    poses = rng.uniform(-2, 2, (n, 3))
    u, c = _commands(rng, n, 25, base.frame.c_max)
    batch = CFRSimulator(n, config=SimConfig(threads=0))
    assert batch.num_robots >= SimConfig().parallel_threshold
    batch.set_robot_params(robots)
    batch.reset(poses=poses)
    batched = _run(batch, u, c)
    for i in range(0, n, 9):
        single = CFRSimulator(1, robot=robots[i])  # the serial kernel
        single.reset(poses=poses[i : i + 1])
        np.testing.assert_array_equal(_run(single, u[:, i : i + 1], c[:, i : i + 1])[0], batched[i])


def test_resetting_some_robots_leaves_the_others_untouched():
    sim = CFRSimulator(4)
    sim.reset()
    sim.command_motion(np.full(4, 0.2), np.full(4, 0.5))
    sim.advance(500)
    before = sim.state_array()
    sim.reset(poses=[[5.0, 5.0, 1.0]], indices=[2])
    after = sim.state_array()
    np.testing.assert_array_equal(after[[0, 1, 3]], before[[0, 1, 3]])
    np.testing.assert_array_equal(sim.true_pose[2], [5.0, 5.0, 1.0])
    assert sim.time[2] == 0.0
