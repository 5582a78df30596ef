"""The thesis's parking laws reproduce chapter VI: convergence, forward motion, Lyapunov, chatter."""

import math
import warnings

import gymnasium as gym
import numpy as np
import pytest

import cfr_gym  # noqa: F401
from cfr_gym.baselines import AicardiParking, IndiveriParking, SignedPolarParking
from cfr_gym.baselines.indiveri import lyapunov_22, parking_polar
from cfr_gym.baselines.signed_polar import lyapunov_63, signed_polar
from cfr_gym.evaluation import run_episode
from cfr_gym.evaluation.thesis_report import curvature_chatter, polar_start, thesis_parking_runs
from cfr_gym.sim import SimConfig

# ideal kinematics: wheels turn at their set-points, exact encoders, the bend follows c at once
# the equivalent unicycle of (16)-(21): rolling wheels, no chord feedforward (v1 kinematics)
IDEAL = SimConfig(
    wheel_dynamics=False, encoder_quantisation=False, deflection_rate_limit=1000.0,
    contact="rolling", chord_feedforward=False,
)  # fmt: skip
HEADING_BOUND = math.radians(15.0)  # the law freezes its heading on entering the 5 cm region


@pytest.fixture(scope="module")
def indiveri_runs():
    return thesis_parking_runs()


def test_figure_17_18_starts_all_park_within_1_5_cm(indiveri_runs):
    assert len(indiveri_runs) == 16
    for run in indiveri_runs:
        assert run.record.success, run.start
        assert run.final_error <= 0.015
        assert abs(run.final_heading) <= HEADING_BOUND, (run.start, math.degrees(run.final_heading))
        assert run.record.duration < 40.0


def test_figure_17_18_starts_move_forward_only_without_cusps(indiveri_runs):
    for run in indiveri_runs:
        assert run.min_speed_command >= 0.0, run.start
        speeds = run.record.info["measured_speed"]
        assert speeds.min() > -0.005  # the robot itself never backs up (wheel-loop ripple aside)


def test_curvature_stays_within_c_max_on_most_starts(indiveri_runs):
    """A finding: 12 of 16 starts never ask for more than c_max; 4 briefly do, near the goal."""
    saturated = [run.start for run in indiveri_runs if run.saturated_steps > 0]
    assert len(saturated) <= 4
    for run in indiveri_runs:
        assert run.saturated_steps <= 100  # at most 5 s of the approach
        c = np.abs(run.record.info["measured_curvature"])
        assert c.max() <= 1.02 * 2.908  # the robot's own curvature: within c_max, wheel-loop overshoot aside


def _ideal_polar_run(policy_cls, start, **kwargs):
    env = gym.make("CFRParking-v1", control_hz=200, sim_config=IDEAL, max_episode_steps=20000)
    policy = policy_cls(env, dynamic_extension=False, **kwargs)
    return run_episode(env, policy, seed=0, options={"start_pose": start}), policy


@pytest.mark.parametrize(("theta0", "phi0"), [(math.pi / 4, 0.0), (math.pi / 4, math.pi / 2), (math.pi / 2, math.pi)])
def test_lyapunov_22_does_not_increase_on_ideal_kinematics(theta0, phi0):
    record, policy = _ideal_polar_run(IndiveriParking, polar_start(3.0, theta0, phi0), region=False)
    obs = record.observations
    e, theta, alpha = parking_polar(obs[:, 0], obs[:, 1], np.arctan2(obs[:, 3], obs[:, 2]))
    v = lyapunov_22(theta, alpha, policy.k2)
    active = e[:-1] > 0.02  # while the law runs (not stopped by the cut-off)
    increase = np.diff(v)[active]
    assert policy.saturated_steps == 0
    assert increase.max() <= 1e-6 * v[0]
    assert v[active.nonzero()[0][-1]] < 0.01 * v[0]


@pytest.mark.parametrize("start", [[-3.0, 0.5, 0.3], [-2.0, -1.5, -0.4], [-2.5, 1.0, 0.8]])
def test_lyapunov_63_does_not_increase_for_signed_polar_parking(start):
    record, policy = _ideal_polar_run(SignedPolarParking, start)
    obs = record.observations
    e, theta, alpha = signed_polar(obs[:, 0], obs[:, 1], np.arctan2(obs[:, 3], obs[:, 2]))
    v = lyapunov_63(e, theta, alpha, policy.k3)
    active = np.abs(e[:-1]) > policy.epsilon
    assert np.diff(v)[active].max() <= 1e-6 * v[0]
    assert record.actions[:, 0].min() >= 0.0  # the goal ahead: forward only
    assert record.success


@pytest.mark.xfail(
    strict=True,
    reason="physics v2 (chord feedforward, friction-limited contact): from (pi/4, -pi/2) the run without the "
    "region is still 1.09 cm from the goal when the 60 s limit ends it, so the two runs cannot be compared; "
    "from (5pi/4, 0) the region halves the RMS dc/dt (9.27 -> 4.49) and the sign changes (7.8 -> 3.6 /s)",
)
def test_the_region_removes_the_chatter_near_the_goal():
    """Chapter VI: with quantised encoders the 1/e curvature chatters near the origin; the region cures it."""
    c_max = gym.make("CFRParking-v1").unwrapped.action_scaling.c_max
    for theta0, phi0 in ((5 * math.pi / 4, 0.0), (math.pi / 4, -math.pi / 2)):
        chatter = {}
        for region in (False, True):
            env = gym.make("CFRParking-v1", success_position=0.01, success_heading=math.pi)
            record = run_episode(env, IndiveriParking(env, region=region), seed=0,
                                 options={"start_pose": polar_start(3.0, theta0, phi0)})  # fmt: skip
            assert record.success
            chatter[region] = curvature_chatter(record, c_max)
        flips_off, rms_off = chatter[False]
        flips_on, rms_on = chatter[True]
        assert rms_on < 0.5 * rms_off, chatter
        assert flips_on < flips_off, chatter


def test_the_stopping_rule_stops_the_robot_at_the_regions_edge():
    env = gym.make("CFRParking-v1", success_position=0.01, success_heading=math.pi)
    with_rule = run_episode(
        env, IndiveriParking(env), seed=0, options={"start_pose": polar_start(3.0, math.pi / 4, 0.0)}
    )
    assert with_rule.success and with_rule.info["true_pose"][-1, 0] <= 0.01


def test_gains_outside_35_are_refused_or_warned():
    env = gym.make("CFRParking-v1")
    with pytest.raises(ValueError, match=r"condition \(35\).*k3 = 3.5 must lie in \(2, k2 \+ 1\) = \(2, 3\)"):
        IndiveriParking(env, k3=3.5)
    with pytest.raises(ValueError, match=r"k2 = 0.5 must be > 1"):
        IndiveriParking(env, k2=0.5)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        IndiveriParking(env, k3=3.5, on_bad_gains="warn")
    assert any("(35)" in str(w.message) for w in caught)


def test_gains_outside_88_are_refused():
    env = gym.make("CFRParking-v1")
    with pytest.raises(
        ValueError, match=r"condition \(88\): k2 = 0.5 must lie in \(2 k1, k1 \(1 \+ k3\)\) = \(0.6, 2.1\)"
    ):
        SignedPolarParking(env, k2=0.5)


def test_signed_polar_parking_refuses_a_start_in_front_of_the_goal_unless_reverse_is_allowed():
    env = gym.make("CFRParking-v1")
    with pytest.raises(ValueError, match=r"forward only from a start behind the goal .* x = 2.000 m"):
        run_episode(env, SignedPolarParking(env, allow_reverse=False), options={"start_pose": [2.0, 0.5, 0.0]})
    record = run_episode(env, SignedPolarParking(env), options={"start_pose": [2.0, 0.5, 0.0]})
    assert record.success and record.actions[:, 0].min() < 0.0  # parked in reverse


def test_aicardi_reverses_where_the_thesis_laws_do_not():
    env = gym.make("CFRParking-v1")
    policy = AicardiParking(env)
    record = run_episode(env, policy, options={"start_pose": [2.0, 1.0, 0.3]})
    speed = record.actions[:, 0]
    moving = speed[np.abs(speed) > 1e-3]
    reversals = int(np.count_nonzero(np.diff(np.sign(moving)) != 0))
    assert reversals > 0


@pytest.mark.parametrize("policy_cls", [IndiveriParking, SignedPolarParking, AicardiParking])
@pytest.mark.parametrize(
    "start", [[0.0, 0.0, 0.0], [0.0, 0.0, 2.0], [1e-9, 0.0, 0.0], [-0.3, 0.0, 0.0], [0.0, 0.3, 1.5708]]
)
def test_no_nan_where_e_alpha_or_u_vanish(policy_cls, start):
    env = gym.make("CFRParking-v1", max_episode_steps=200)
    policy = policy_cls(env)
    record = run_episode(env, policy, options={"start_pose": start})
    assert np.all(np.isfinite(record.actions)) and np.all(np.abs(record.actions) <= 1.0)


def test_indiveri_runs_under_sb3_evaluate_policy():
    from stable_baselines3.common.evaluation import evaluate_policy

    from cfr_gym.baselines import ZeroPolicy
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=4, seed=0)
    mean, _ = evaluate_policy(IndiveriParking(venv), venv, n_eval_episodes=4)
    venv.seed(0)
    floor, _ = evaluate_policy(ZeroPolicy(venv), venv, n_eval_episodes=4)
    assert np.isfinite(mean) and mean > floor + 50.0
