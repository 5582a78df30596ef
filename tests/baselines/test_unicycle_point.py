"""The unicycle point Q the thesis laws steer when the chord feedforward moves O sideways."""

import math

import numpy as np

from cfr_gym.baselines.base import unicycle_point, unicycle_point_offset
from cfr_gym.sim import CFRSimulator, SimConfig

IDEAL_FF = SimConfig(wheel_dynamics=False, encoder_quantisation=False, contact="rolling", chord_feedforward=True)


def _sideways_speeds(ticks: int = 400) -> tuple[np.ndarray, np.ndarray]:
    """Sideways (chord-normal) speeds [m/s] of O and of Q while the frame bends from c = 0.5 to 2.5 1/m."""
    sim = CFRSimulator(1, config=IDEAL_FF)
    length = sim.robot_params().frame.length
    sim.reset()
    sim.command_motion([0.12], [0.5])
    sim.advance(1000)
    sim.command_motion([0.12], [2.5])
    poses, curvatures = [], []
    for _ in range(ticks):
        sim.advance(1)
        delta_f, delta_r = sim.deflection[0]
        psi = 0.5 * (delta_f - delta_r)
        poses.append(sim.true_pose[0].copy())
        curvatures.append(2.0 * psi / (length * math.cos(psi)))
    pose = np.array(poses)
    qx, qy = unicycle_point(pose[:, 0], pose[:, 1], pose[:, 2], np.array(curvatures), length)
    heading = 0.5 * (pose[1:, 2] + pose[:-1, 2])
    dt = sim.dt

    def sideways(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return (-np.sin(heading) * np.diff(x) + np.cos(heading) * np.diff(y)) / dt

    return sideways(pose[:, 0], pose[:, 1]), sideways(qx, qy)


def test_o_moves_sideways_while_the_frame_bends_and_q_does_not():
    o_side, q_side = _sideways_speeds()
    assert np.abs(o_side).max() > 0.01  # (d'/2) tan psi: about 2 cm/s at 1.5 rad/s near psi = 0.5 rad
    assert np.abs(q_side).max() < 0.01 * np.abs(o_side).max()


def test_the_offset_is_about_l_psi_cubed_over_18_and_odd_in_psi():
    length = 0.5
    psi = np.array([0.1, 0.3, 0.6])
    c = 2.0 * psi / (length * np.cos(psi))
    h = unicycle_point_offset(c, length)
    np.testing.assert_allclose(h, length * psi**3 / 18.0, rtol=0.06)
    np.testing.assert_allclose(unicycle_point_offset(-c, length), -h)
