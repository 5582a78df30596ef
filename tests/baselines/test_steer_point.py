"""The thesis laws steer O (as written) or the unicycle point Q, and the default is the one that works."""

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.baselines import IndiveriParking, SignedPolarParking, SignedPolarPathFollower
from cfr_gym.baselines.base import SteeredPoint, resolve_steer_point, unicycle_point_offset
from cfr_gym.evaluation import run_episode
from cfr_gym.sim import SimConfig
from cfr_gym.tasks.path.metrics import converged_rms

THESIS_LAWS = [IndiveriParking, SignedPolarParking]


@pytest.mark.parametrize("law", THESIS_LAWS)
def test_the_default_steers_q_under_the_chord_feedforward_and_o_without(law):
    assert law(gym.make("CFRParking-v1")).steer_point == "Q"
    assert law(gym.make("CFRParking-v1", sim_config=SimConfig(chord_feedforward=False))).steer_point == "O"
    assert law(gym.make("CFRParking-v1"), steer_point="O").steer_point == "O"


def test_a_steer_point_that_is_neither_is_refused_by_name():
    with pytest.raises(ValueError, match=r"steer_point must be one of \('O', 'Q'\) or None, got 'P'"):
        resolve_steer_point("P", True)


@pytest.mark.parametrize(("u_q", "c_q"), [(0.3, 2.9), (-0.2, 1.0), (0.1, -2.5)])
def test_the_commands_for_o_move_q_at_the_laws_speed_and_curvature(u_q, c_q):
    """Q sits h left of O: O at (u, c) moves Q at u (1 - h c) on curvature c / (1 - h c)."""
    point = SteeredPoint("Q", chord_feedforward=True, length=0.5)
    c_measured = np.array([2.9])
    point.position(np.zeros(1), np.zeros(1), np.zeros(1), c_measured)
    h = float(unicycle_point_offset(c_measured, 0.5)[0])
    assert h > 0.005  # about l psi^3 / 18 at psi_max
    u, c = point.commands_for_o(np.array([u_q]), np.array([c_q]))
    assert u[0] * (1.0 - h * c[0]) == pytest.approx(u_q, rel=1e-12)
    assert c[0] / (1.0 - h * c[0]) == pytest.approx(c_q, rel=1e-12)


def test_steering_o_passes_commands_through():
    point = SteeredPoint("O", chord_feedforward=True, length=0.5)
    x, y = point.position(np.array([1.0]), np.array([2.0]), np.zeros(1), np.array([2.9]))
    assert (x[0], y[0]) == (1.0, 2.0)
    u, c = point.commands_for_o(np.array([0.3]), np.array([2.0]))
    assert (u[0], c[0]) == (0.3, 2.0)


def test_on_the_default_robot_steering_q_follows_the_sine_and_steering_o_loses_it():
    """Measured (tools/steer_point_study.py): Q 0.7 mm RMS, completed; O 82 mm RMS, not completed."""
    results = {}
    for point in ("O", "Q"):
        env = gym.make("CFRPathFollow-v1", path="sine", s_des=0.1)
        record = run_episode(env, SignedPolarPathFollower(env, steer_point=point), seed=0)
        results[point] = (record.success, converged_rms(record)[1])
    assert results["Q"][0] and results["Q"][1] < 0.005
    assert not results["O"][0] and results["O"][1] > 0.02
