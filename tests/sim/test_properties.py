"""Property-based tests over the public API (hypothesis): no NaN, bounded state, convergence, determinism."""

import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import cfr_gym  # noqa: F401
from cfr_gym.baselines import IndiveriParking
from cfr_gym.baselines.indiveri import lyapunov_22, parking_polar
from cfr_gym.evaluation import run_episode
from cfr_gym.model.parameters import FrameParams
from cfr_gym.model.wheel_loop import pctr_robot
from cfr_gym.paths import make_path
from cfr_gym.sim import CFRSimulator, SimConfig

FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
C_MAX = FrameParams().c_max
unit = st.floats(-1.0, 1.0, allow_nan=False)
edge = st.sampled_from([-1.0, -np.nextafter(1.0, 0.0), -0.5, 0.0, 0.5, np.nextafter(1.0, 0.0), 1.0])
action_value = st.one_of(unit, edge)


@FAST
@given(
    length=st.floats(0.2, 1.5),
    half_track=st.floats(0.05, 0.5),
    wheel_radius=st.floats(0.02, 0.2),
    stiffness=st.floats(0.1, 50.0),
    psi_max=st.floats(0.1, 1.2),
    mass=st.floats(1.0, 50.0),
    mu=st.floats(0.05, 2.0),
)
def test_any_documented_robot_simulates_without_nan(length, half_track, wheel_radius, stiffness, psi_max, mass, mu):
    robot = pctr_robot().replace(length=length, half_track=half_track, wheel_radius=wheel_radius,
                                 bending_stiffness=stiffness, psi_max=psi_max, deflection_stop=max(psi_max, 0.9),
                                 mass=mass, friction_coefficient=mu)  # fmt: skip
    sim = CFRSimulator(1, robot=robot)
    sim.reset()
    sim.command_motion(min(0.3, robot.max_speed), robot.frame.c_max)
    sim.advance(2000)
    state = sim.state_array()
    assert np.all(np.isfinite(state))
    assert np.all(np.abs(sim.deflection) <= robot.frame.deflection_stop + 1e-12)


@FAST
@given(
    start=st.tuples(st.floats(-4.99, 4.99), st.floats(-4.99, 4.99), st.floats(-10.0, 10.0)),
    actions=st.lists(st.tuples(action_value, action_value), min_size=1, max_size=60),
)
def test_any_start_and_action_sequence_keeps_parking_finite_and_in_space(start, actions):
    env = gym.make("CFRParking-v1")
    obs, _ = env.reset(seed=0, options={"start_pose": list(start)})
    assert env.observation_space.contains(obs)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array(a, dtype=np.float32))
        assert env.observation_space.contains(obs) and math.isfinite(reward)
        assert np.all(np.isfinite(info["true_pose"])) and np.all(np.abs(info["deflection"]) <= 0.9)
        if terminated or truncated:
            break


@FAST
@given(actions=st.lists(st.tuples(action_value, action_value, action_value, action_value), min_size=1, max_size=60))
def test_any_wheel_action_sequence_stays_finite(actions):
    env = gym.make("CFRPathFollow-v1", action_mode="wheels", path="circle")
    env.reset(seed=1)
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(np.array(a, dtype=np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:
            break


waypoint = st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0))


@FAST
@given(points=st.lists(waypoint, min_size=2, max_size=7, unique=True))
@example(points=[(0.0, 0.0), (0.0, 0.0625)])  # a path so short that its episode ends on the first step
def test_random_waypoint_paths_work_or_are_refused_clearly(points):
    spec = {"type": "waypoints", "points": [list(p) for p in points]}
    try:
        make_path(spec, c_max=C_MAX)
    except ValueError as exc:
        assert any(word in str(exc) for word in ("too tight", "duplicate", "zero speed", "cusp", "waypoint"))
        return
    env = gym.make("CFRPathFollow-v1", path=spec)
    obs, _ = env.reset(seed=0)
    for _ in range(20):
        obs, reward, terminated, truncated, _ = env.step(np.array([0.3, 0.0], dtype=np.float32))
        assert np.all(np.isfinite(obs)) and math.isfinite(reward)
        if terminated or truncated:  # a short path may end at once; stepping on would need a reset()
            break


@settings(max_examples=12, deadline=None, derandomize=True)  # reproducible: see docs/baselines.md
@given(
    k1=st.floats(0.1, 0.5),
    k2=st.floats(1.2, 4.0),
    k3_fraction=st.floats(0.1, 0.9),
    theta0=st.floats(-math.pi, math.pi),
    phi0=st.floats(-math.pi, math.pi),
)
def test_indiveri_converges_where_its_theory_says_it_must(k1, k2, k3_fraction, theta0, phi0):
    """On ideal kinematics, with gains inside (35) and the curvature never saturated, V (22) never rises and e -> 0."""
    k3 = 2.0 + k3_fraction * (k2 - 1.0)  # 2 < k3 < k2 + 1
    # the equivalent unicycle of (16)-(21): rolling wheels, no chord feedforward (v1 kinematics)
    ideal = SimConfig(
        wheel_dynamics=False, encoder_quantisation=False, deflection_rate_limit=1000.0,
        contact="rolling", chord_feedforward=False,
    )  # fmt: skip
    env = gym.make("CFRParking-v1", control_hz=100, sim_config=ideal, max_episode_steps=20000,
                   success_position=0.02, success_heading=math.pi)  # fmt: skip
    policy = IndiveriParking(env, k1=k1, k2=k2, k3=k3, dynamic_extension=False, region=False, cutoff=0.0)
    start = [-2.0 * math.cos(theta0), -2.0 * math.sin(theta0), phi0]
    record = run_episode(env, policy, options={"start_pose": start})
    obs = record.observations
    e, theta, alpha = parking_polar(obs[:, 0], obs[:, 1], np.arctan2(obs[:, 3], obs[:, 2]))
    if policy.saturated_steps:  # outside the theory: the bound on c was hit
        return
    v = lyapunov_22(theta, alpha, k2)
    active = e[:-1] > 0.03
    assert np.diff(v)[active].max() <= 1e-6 * max(v[0], 1e-9)
    assert record.success


@pytest.mark.xfail(
    strict=True,
    reason="found by the property above: from this start V (22) rises by 1.5e-6 V0 within one 10 ms step "
    "(2.4e-6 at 200 Hz, so not the zero-order hold shrinking with the step); not yet explained",
)
def test_indiveri_v_never_rises_from_a_start_the_property_search_found():
    test_indiveri_converges_where_its_theory_says_it_must.hypothesis.inner_test(
        k1=0.5, k2=2.0, k3_fraction=0.5, theta0=-1.59375, phi0=-1.5625
    )


@FAST
@given(seed=st.integers(0, 2**31 - 1), env_id=st.sampled_from(["CFRParking-v1", "CFRPathFollow-v1"]))
def test_the_same_seed_always_gives_the_same_episode(seed, env_id):
    def rollout():
        env = gym.make(env_id, path="random") if env_id == "CFRPathFollow-v1" else gym.make(env_id)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [obs]
        for _ in range(15):
            out.append(env.step(env.action_space.sample())[0])
        return np.array(out)

    np.testing.assert_array_equal(rollout(), rollout())
