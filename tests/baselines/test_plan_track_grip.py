"""The plan-then-track peers keep the loaded wheels inside grip: a speed profile on the arcs, a held
curvature command, and the frame bent at rest before each piece."""

import math

import gymnasium as gym
import numpy as np
import pytest

pytest.importorskip("ompl")

import cfr_gym  # noqa: F401
from cfr_gym.baselines import DubinsTrack, PlanTrackParking, ReedsSheppTrack
from cfr_gym.baselines.plan_track import grip_speed_profile, split_pieces
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.fair import friction_metrics
from cfr_gym.model.kinematics import deflection_from_curvature
from cfr_gym.paths.bounded_curvature import sample_path

# the standard suite's park-20: its Reeds-Shepp path's second piece starts with a 1.1 mm sample,
# whose difference quotient read 20 1/m on a 2.3 1/m arc
SHORT_SAMPLE_START = (-1.1659808783924728, -0.45249798794808055, -2.807937896029648)
STARTS = [(-3.0 / math.sqrt(2), -3.0 / math.sqrt(2), 0.0), (2.0, 1.0, 2.5), (0.5, -1.5, -1.0)]


def pieces_of(start, radius, motion_class="reversing"):
    path = sample_path(start, (0.0, 0.0, 0.0), radius, motion_class, 0.01)
    return split_pieces(path.poses, path.direction)


def test_a_sampled_piece_never_turns_tighter_than_its_plan():
    radius = 1.0 / (0.8 * 2.9079)
    pieces = pieces_of(SHORT_SAMPLE_START, radius)
    assert len(pieces) == 2
    for piece in pieces:
        assert np.abs(piece.curvature).max() <= 1.0 / radius * (1 + 1e-3)  # the chords of a 1 cm sampling


def test_the_speed_profile_slows_on_the_arcs_to_the_envelope_and_changes_speed_at_most_the_deceleration():
    env = gym.make("CFRParking-v1")
    frame = env.unwrapped.robot_params.frame
    u_max, envelope, acceleration = 0.3, 0.7, 0.5
    for piece in pieces_of((-2.0, 1.5, 2.0), 1.0 / (0.9 * 2.9079), "forward"):
        speed = grip_speed_profile(piece, u_max, frame.psi_max, frame.length, envelope, acceleration)
        psi = np.abs(deflection_from_curvature(piece.curvature, frame.length))
        assert np.all(speed * psi <= envelope * u_max * frame.psi_max + 1e-12)
        assert np.all(speed <= u_max)
        change = np.abs(np.diff(speed**2)) / (2.0 * np.diff(piece.s))
        assert change.max() <= acceleration * (1 + 1e-9)
        on_arcs = psi > 0.5
        assert np.any(on_arcs) and speed[on_arcs].max() < u_max  # it does slow on the full arcs
        assert speed.max() == pytest.approx(u_max)  # and keeps full speed on the straight


def test_without_an_envelope_the_tracker_has_no_speed_profile():
    env = gym.make("CFRParking-v1")
    policy = PlanTrackParking(env, motion_class="forward")
    obs, info = env.reset(seed=0, options={"start_pose": [-2.0, 1.5, 2.0]})
    policy.reset(info)
    policy.predict(obs)
    assert all(piece.speed is None for piece in policy.plans[0])


@pytest.mark.parametrize("policy_class", [DubinsTrack, ReedsSheppTrack])
def test_the_curvature_command_is_held_until_it_changes_by_the_hold(policy_class):
    env = gym.make("CFRParking-v1")
    policy = policy_class(env)
    record = run_episode(env, policy, seed=0, options={"start_pose": list(STARTS[1])})
    c = record.actions[:, 1].astype(float) * policy.c_max
    u = record.actions[:, 0]
    moving = (u[1:] != 0.0) & (u[:-1] != 0.0)
    changes = np.abs(np.diff(c))[moving]
    assert np.any(changes > 0.0)
    # float32 actions: the hold is met to their rounding
    assert changes[changes > 0.0].min() >= policy.curvature_hold * (1 - 1e-6)


def test_the_reeds_shepp_tracker_bends_at_rest_before_it_drives_its_first_arc():
    env = gym.make("CFRParking-v1")
    policy = ReedsSheppTrack(env)
    record = run_episode(env, policy, seed=0, options={"start_pose": list(STARTS[0])})
    assert record.success
    first_moving = int(np.flatnonzero(record.actions[:, 0] != 0.0)[0])
    assert first_moving > 0
    assert np.all(record.actions[:first_moving, 1] != 0.0)  # standing, bending
    measured = np.asarray(record.observations)[first_moving, env.unwrapped.observation_layout.index("curvature")]
    target = float(record.actions[0, 1]) * policy.c_max
    assert abs(measured - target) <= policy.bend_tolerance * policy.c_max


@pytest.mark.parametrize("policy_class", [DubinsTrack, ReedsSheppTrack])
def test_the_registered_trackers_keep_their_wheels_inside_grip_on_most_of_the_episode(policy_class):
    """Before the speed profile, the hold and the pre-bend, the Dubins tracker spent 15 % of its standard
    episodes above mu N and lost half of them to sliding; measured now on these starts: 0.4-12 %."""
    env = gym.make("CFRParking-v1")
    for start in STARTS:
        record = run_episode(env, policy_class(env), seed=0, options={"start_pose": list(start)})
        assert record.success
        assert friction_metrics(record)["time_above_friction"] <= 0.15 * record.duration


def test_the_pre_bend_waits_at_most_its_bound_for_a_bend_it_never_sees():
    """A tolerance no measurement meets stands for a bend the frame never reaches: the pre-bend
    waits PRE_BEND_SECONDS at rest, then the robot drives."""
    from cfr_gym.baselines.plan_track import PRE_BEND_SECONDS

    env = gym.make("CFRParking-v1")
    policy = ReedsSheppTrack(env, bend_tolerance=1e-9)
    obs, info = env.reset(seed=0, options={"start_pose": list(STARTS[0])})
    policy.reset(info)
    standing = 0
    action, _ = policy.predict(obs)
    while action[0] == 0.0 and standing < 60:
        obs, *_ = env.step(action)
        standing += 1
        action, _ = policy.predict(obs)
    assert action[0] != 0.0
    assert standing * env.unwrapped.step_seconds == pytest.approx(PRE_BEND_SECONDS)
