"""The strong classical peers park and follow: plan-then-track (Dubins, Reeds-Shepp) and nonlinear MPC."""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ompl")
pytest.importorskip("casadi")

import cfr_gym  # noqa: F401
from cfr_gym.baselines import DubinsTrack, MPCParking, MPCPath, PlanTrackParking, PurePursuit, ReedsSheppTrack
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.fair import friction_metrics
from cfr_gym.evaluation.metrics import REVERSAL_DEADBAND
from cfr_gym.paths.bounded_curvature import env_parking_bound
from cfr_gym.tasks.parking.metrics import parking_metrics
from cfr_gym.tasks.path.metrics import path_metrics

STARTS = [(-3.0 / math.sqrt(2), -3.0 / math.sqrt(2), 0.0), (2.0, 1.0, 2.5), (0.5, -1.5, -1.0)]


@pytest.mark.parametrize("start", STARTS)
def test_dubins_track_parks_forward_only_close_to_the_bound(start):
    env = gym.make("CFRParking-v1")
    policy = DubinsTrack(env)
    record = run_episode(env, policy, seed=0, options={"start_pose": list(start)})
    bound = env_parking_bound(env, start, (0, 0, 0), "forward")
    assert record.success
    assert record.actions[:, 0].min() >= 0.0  # forward class: never a negative speed
    # nor does the robot back up while it drives; standing at the goal with a straight-frame command,
    # the frame unbending at rest may roll O back at about 1 cm/s (seen from (0.5, -1.5, -1.0))
    last_drive = int(np.flatnonzero(record.actions[:, 0] > 0.0)[-1])
    speed_while_driving = record.info["speed"][1 : last_drive + 2]  # row 0 is the reset's
    assert speed_while_driving.min() > -REVERSAL_DEADBAND
    assert bound.time <= record.duration <= 1.5 * bound.time


@pytest.mark.parametrize("start", STARTS)
def test_reeds_shepp_track_parks_and_reverses_only_where_the_plan_has_cusps(start):
    env = gym.make("CFRParking-v1")
    policy = ReedsSheppTrack(env)
    record = run_episode(env, policy, seed=0, options={"start_pose": list(start)})
    bound = env_parking_bound(env, start, (0, 0, 0), "reversing")
    assert record.success
    assert record.duration >= bound.time
    cusps = len(policy.plans[0]) - 1 if policy.replans[0] == 0 else None
    if cusps is not None:
        assert parking_metrics(record)["reversals"] <= cusps + 1  # wheel ripple at a cusp may count once more


def test_plan_track_runs_in_the_forward_only_env():
    """The tracker runs in the forward-only env as in the default one."""
    env = gym.make("CFRParking-v1", forward_only=True)
    record = run_episode(env, DubinsTrack(env), seed=0, options={"start_pose": list(STARTS[0])})
    assert record.success


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"motion_class": "sideways"}, "motion_class"),
        ({"curvature_margin": 1.5}, "curvature_margin"),
        ({"law": "magic"}, "law"),
        ({"k1": 1.0, "k2": 1.0}, "88"),
        ({"traction_envelope": 0.0}, "traction_envelope"),
        ({"traction_envelope": 1.2}, "traction_envelope"),
        ({"curvature_hold": -0.1}, "curvature_hold"),
        ({"curvature_hold": float("nan")}, "curvature_hold"),
        ({"bend_tolerance": 0.0}, "bend_tolerance"),
        ({"pre_bend": "yes"}, "pre_bend"),
        ({"curvature_hold": True}, "curvature_hold"),
        ({"traction_envelope": "0.8"}, "traction_envelope"),
    ],
)
def test_plan_track_bad_arguments_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        PlanTrackParking(gym.make("CFRParking-v1"), **kwargs)


def test_mpc_parks_in_the_reversing_class_and_records_its_solve_times():
    env = gym.make("CFRParking-v1")
    policy = MPCParking(env, motion_class="reversing")
    start = (-1.1386290447255996, -0.3647261390909921, 2.591546388156295)  # the standard suite's park-01
    record = run_episode(env, policy, seed=0, options={"start_pose": list(start)})
    bound = env_parking_bound(env, start, (0, 0, 0), "reversing")
    assert record.success
    assert len(policy.solve_seconds) == record.steps
    assert all(s > 0 for s in policy.solve_seconds)
    assert len(policy.first_solve_seconds) == 1  # one episode, one cold start
    # a minimum-time plan re-solved every step: no faster than the bound, not far above it
    assert bound.time <= record.duration <= 1.5 * bound.time
    assert friction_metrics(record)["time_above_friction"] <= 0.05 * record.duration


def test_mpc_parks_forward_when_its_heading_wraps_past_pi():
    """park-00 turns through heading pi on the way: the observed heading jumps by 2 pi there, the plan's
    must not (before that was handled, the NMPC planned an extra turn at every wrap and circled)."""
    env = gym.make("CFRParking-v1")
    policy = MPCParking(env, motion_class="forward")
    start = (1.835333591001206, 0.6072838958947506, 1.8095954423924736)  # the standard suite's park-00
    record = run_episode(env, policy, seed=0, options={"start_pose": list(start)})
    headings = np.asarray(record.info["true_pose"])[:, 2]
    assert headings.max() > math.pi  # the robot turned through heading pi, where the observed one wraps
    assert record.success
    assert record.actions[:, 0].min() >= 0.0
    assert record.duration <= 1.5 * env_parking_bound(env, start, (0, 0, 0), "forward").time


def test_mpc_forward_class_never_commands_a_negative_speed():
    env = gym.make("CFRParking-v1")
    policy = MPCParking(env, motion_class="forward")
    obs, _ = env.reset(seed=0, options={"start_pose": [1.5, 0.5, 2.0]})
    for _ in range(40):
        action, _ = policy.predict(obs)
        assert action[0] >= -1e-6
        obs, *_ = env.step(action)


def test_mpc_at_the_goal_stands_still():
    env = gym.make("CFRParking-v1")
    policy = MPCParking(env, motion_class="reversing")
    obs, _ = env.reset(seed=0, options={"start_pose": [0.003, -0.002, 0.02]})
    action, _ = policy.predict(obs)
    assert np.abs(action).max() < 0.05


@pytest.mark.parametrize(("path", "start"), [("line", [0.0, 0.15, 0.0]), ("sine", None)])
def test_mpc_follows_paths_closer_than_pure_pursuit(path, start):
    """Measured 0.9 mm RMS on the line from 15 cm off and 0.8 mm on the sine, pure pursuit 1.9 and 11.8 mm."""
    rms = {}
    for policy_class in (MPCPath, PurePursuit):
        env = gym.make("CFRPathFollow-v1", path=path, s_des=0.1)
        policy = policy_class(env)
        options = {"start_pose": start} if start else None
        record = run_episode(env, policy, seed=0, options=options)
        metrics = path_metrics(record, s_des=0.1)
        assert record.success  # reached the path's end
        rms[policy_class] = metrics["rms_cross_track"]
    assert rms[MPCPath] <= rms[PurePursuit], rms
    assert rms[MPCPath] < 0.005


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [({"intervals": 1}, "intervals"), ({"envelope": 0.0}, "envelope"), ({"motion_class": "sideways"}, "motion_class"),
     ({"terminal_position": 0.03}, "terminal_position"), ({"terminal_heading": 0.5}, "terminal_heading"),
     ({"smoothing": -1.0}, "smoothing"), ({"bend_margin": 1.5}, "bend_margin")],
)  # fmt: skip
def test_mpc_bad_arguments_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MPCParking(gym.make("CFRParking-v1"), **kwargs)


@pytest.mark.parametrize(("kwargs", "name"), [({"horizon": 1}, "horizon"), ({"q_pos": 0.0}, "q_pos"),
                                              ({"u_max": 5.0}, "u_max")])  # fmt: skip
def test_mpc_path_bad_arguments_name_themselves(kwargs, name):
    with pytest.raises(ValueError, match=name):
        MPCPath(gym.make("CFRPathFollow-v1"), **kwargs)
