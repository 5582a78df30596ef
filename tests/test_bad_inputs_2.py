"""Bad inputs, second round: each case of docs/bad_inputs.md's "Second round" table, as its test.

Every refusal is a ``ValueError`` (or Gymnasium's ``ResetNeeded``) whose message names the input;
NumPy scalars and 0-d arrays are accepted wherever a float is.
"""

from __future__ import annotations

import copy
import json
import math
import pickle
import re
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.error import ResetNeeded

import cfr_gym  # noqa: F401  (registers the ids)
from cfr_gym.envs.config import RandomisationConfig, is_real, real_number
from cfr_gym.tasks import all_env_ids

REPO = Path(__file__).resolve().parents[1]


def make(env_id: str = "CFRParking-v1", **kwargs):
    return gym.make(env_id, disable_env_checker=True, **kwargs)


# ------------------------------------------------------------------ 1. a real number is a real number
@pytest.mark.parametrize("value", [0.1, np.float32(0.1), np.float64(0.1), np.array(0.1), np.array(0.1, np.float32)])
def test_numpy_scalars_and_0d_arrays_are_accepted_as_s_des(value):
    env = make("CFRPathFollow-v1", s_des=value)
    _, info = env.reset(seed=0)
    assert info["s_des"] == pytest.approx(0.1, rel=1e-6)


def test_numpy_scalars_are_accepted_by_every_float_argument():
    env = make(
        u_max=np.float32(0.3),
        success_position=np.array(0.02),
        arena_half_size=np.int64(5),
        goal_pose=np.array([0.0, 0.0, 0.0]),
        start_distance=(np.float32(1.0), np.float64(2.0)),
        reward_weights={"progress": np.float32(0.3)},
        randomisation={"friction": np.float32(0.5), "plant_mismatch": np.array(0.1)},
    )
    env.reset(seed=0)
    assert env.unwrapped.action_scaling.u_max == pytest.approx(0.3)
    assert env.unwrapped.robot_params.frame.friction_coefficient == pytest.approx(0.5)


def test_the_real_number_helper_refuses_what_is_not_one():
    assert is_real(np.float16(1)) and is_real(np.array(3)) and is_real(7)
    for value in (True, np.bool_(True), "0.5", None, [0.5], np.array([0.5])):
        assert not is_real(value)
    with pytest.raises(ValueError, match=r"s_des must be a real number \[m/s\], got '0.1' \(str\)"):
        real_number("0.1", "s_des", "m/s")


def test_a_single_start_distance_is_refused_naming_the_pair_it_needs():
    with pytest.raises(ValueError, match=r"start_distance must be a \(low, high\) pair of distances \[m\]"):
        make(start_distance=2.0)


def test_a_missing_goal_pose_is_refused_naming_its_form():
    with pytest.raises(ValueError, match=r"goal_pose must be three finite numbers \(x \[m\], y \[m\], phi \[rad\]\)"):
        make(goal_pose=None)


@pytest.mark.parametrize("friction", ["0.5", ("0.3", "0.9"), [0.3, "0.9"], True])
def test_friction_as_a_string_is_refused_not_converted(friction):
    with pytest.raises(ValueError, match=r"RandomisationConfig.friction must be a number or a \(low, high\) pair"):
        RandomisationConfig(friction=friction)


def test_a_random_path_dict_draws_paths_with_its_options_at_every_reset():
    env = make("CFRPathFollow-v1", path={"type": "random", "length": 3})
    env.reset(seed=0)
    first = env.unwrapped.episode_path
    env.reset(seed=1)
    second = env.unwrapped.episode_path
    assert first.length == pytest.approx(3.0) and second.length == pytest.approx(3.0)
    assert first.to_dict()["amplitudes"] != second.to_dict()["amplitudes"]
    assert env.unwrapped.path is None  # no fixed path, as with path="random"


def test_a_recorded_random_path_is_one_fixed_path():
    from cfr_gym.paths import random_path

    spec = random_path(np.random.default_rng(3), length=4.0).to_dict()
    env = make("CFRPathFollow-v1", path=spec)
    env.reset(seed=0)
    first = env.unwrapped.episode_path.to_dict()
    env.reset(seed=1)
    second = env.unwrapped.episode_path.to_dict()
    assert first["amplitudes"] == second["amplitudes"] == spec["amplitudes"]


# ------------------------------------------------------------------ 2. values that mean something else
@pytest.mark.parametrize("closed", ["no", "False", 0, 1, None])
def test_waypoints_closed_must_be_a_bool(closed):
    path = {"type": "waypoints", "points": [[0, 0], [1, 0], [2, 0.5]], "closed": closed}
    with pytest.raises(ValueError, match=rf"waypoints 'closed' must be True or False, got {closed!r}"):
        make("CFRPathFollow-v1", path=path)


def test_waypoints_closed_accepts_numpy_bools():
    from cfr_gym.paths import waypoints

    assert waypoints([[0, 0], [2, 0], [2, 2], [0, 2]], closed=np.bool_(True)).closed
    assert not waypoints([[0, 0], [1, 0]], closed=np.False_).closed


def test_her_on_path_following_is_refused_not_trained_without_her(tmp_path):
    from cfr_gym.agents.train import train

    with pytest.raises(ValueError, match="--her needs a goal-conditioned env; CFRPathFollow-v1 has none"):
        train("CFRPathFollow-v1", "sac", timesteps=10, her=True, out_dir=tmp_path)
    assert not any(tmp_path.iterdir())  # nothing trained


@pytest.mark.parametrize(("shape", "message"), [((4,), r"\(4,\)"), ((2,), r"\(2,\)"), ((2, 1), r"\(2, 1\)")])
def test_the_vector_env_refuses_actions_of_another_shape_as_given(shape, message):
    envs = gym.make_vec("CFRParking-v1", num_envs=2, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=rf"action must have shape \(2, 2\), got {message}"):
        envs.step(np.zeros(shape, dtype=np.float32))


def test_the_sb3_adapter_refuses_a_flat_action_for_two_envs():
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v1", n_envs=2, seed=0, monitor=False)
    venv.reset()
    with pytest.raises(ValueError, match=r"action must have shape \(2, 2\), got \(4,\)"):
        venv.step(np.zeros(4, dtype=np.float32))


# ------------------------------------------------------------------ 3. start headings
def test_a_large_start_heading_is_wrapped_and_the_robot_still_turns():
    turns = 1e4  # 62832 rad: within the accepted range
    env = make(arena_half_size=50.0)
    _, info = env.reset(seed=0, options={"start_pose": [0.0, 0.0, 2 * math.pi * turns + 0.5]})
    assert info["start_pose"][2] == pytest.approx(0.5, abs=1e-9)
    for _ in range(40):
        *_, step_info = env.step(np.array([1.0, 1.0], dtype=np.float32))
    turned = step_info["true_pose"][2] - 0.5
    assert turned > 1.0  # 2 s at 0.3 m/s and about 2.9 1/m: well over a radian


@pytest.mark.parametrize("phi", [1e13, -1e7, math.inf, math.nan])
def test_an_absurd_or_non_finite_start_heading_is_refused(phi):
    env = make()
    message = "phi must lie within" if math.isfinite(phi) else "must be three finite numbers"
    with pytest.raises(ValueError, match=message):
        env.reset(seed=0, options={"start_pose": [1.0, 0.0, phi]})


def test_an_absurd_goal_heading_is_refused():
    with pytest.raises(ValueError, match=r"goal_pose phi must lie within \[-1e\+06, 1e\+06\] rad"):
        make(goal_pose=(0.0, 0.0, 1e13))


# ------------------------------------------------------------------ 4. stepping past the end
def test_stepping_after_terminated_needs_a_reset_instead_of_paying_the_success_again():
    env = make()
    env.reset(seed=0, options={"start_pose": [0.0, 0.0, 0.0]})  # at the goal, at rest
    _, reward, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    assert terminated and info["is_success"] and reward >= 100.0
    with pytest.raises(ResetNeeded, match=r"the episode has terminated: call reset\(\) before step\(\)"):
        env.step(np.zeros(2, dtype=np.float32))
    env.reset(seed=1)
    env.step(np.zeros(2, dtype=np.float32))  # a new episode steps again


# ------------------------------------------------------------------ 5. pickling a rendered env
def test_an_env_pickles_and_deep_copies_after_render():
    pytest.importorskip("pygame")
    env = make(render_mode="rgb_array")
    env.reset(seed=0)
    env.step(np.array([0.5, 0.2], dtype=np.float32))
    frame = env.render()
    for twin in (pickle.loads(pickle.dumps(env)), copy.deepcopy(env)):
        assert np.array_equal(twin.render(), frame)  # a renderer of its own, made on demand
        a = env.unwrapped
        b = twin.unwrapped
        assert b._renderer is not a._renderer
    twin = copy.deepcopy(env)
    ours = env.step(np.array([0.3, -0.5], dtype=np.float32))[0]
    theirs = twin.step(np.array([0.3, -0.5], dtype=np.float32))[0]
    assert np.array_equal(ours, theirs)


# ------------------------------------------------------------------ 6. rendering without a display
@pytest.fixture
def headless(monkeypatch):
    pygame = pytest.importorskip("pygame")
    if not sys.platform.startswith("linux"):
        pytest.skip("DISPLAY / WAYLAND_DISPLAY decide headlessness on Linux only")
    from cfr_gym.envs import rendering

    pygame.display.quit()
    for name in ("DISPLAY", "WAYLAND_DISPLAY", "SDL_VIDEODRIVER"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(rendering, "_warned_no_window", False)
    yield pygame
    pygame.display.quit()


def test_human_rendering_without_a_display_warns_once_and_sdl_stays_quiet(headless, capfd):
    env = make(render_mode="human")
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match='render_mode="human" cannot open a window'):
        env.step(np.zeros(2, dtype=np.float32))
    env.close()
    again = make(render_mode="human")
    again.reset(seed=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a second warning would raise
        again.step(np.zeros(2, dtype=np.float32))
    again.close()
    assert "XDG_RUNTIME_DIR" not in capfd.readouterr().err


def test_a_windowless_video_driver_chosen_by_the_user_is_named(headless, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    env = make(render_mode="human")
    env.reset(seed=0)
    with pytest.warns(RuntimeWarning, match="SDL video driver 'dummy'"):
        env.step(np.zeros(2, dtype=np.float32))
    env.close()


# ------------------------------------------------------------------ 8. a training config holds data
def test_policy_kwargs_parse_as_data_with_rl_zoo_activations():
    import torch

    from cfr_gym.agents.train import _expression

    parsed = _expression("dict(net_arch=dict(pi=[64, 64], vf=[64]), log_std_init=-1.0, ortho_init=False, x=(1, None))")
    assert parsed == {
        "net_arch": {"pi": [64, 64], "vf": [64]},
        "log_std_init": -1.0,
        "ortho_init": False,
        "x": (1, None),
    }
    for prefix in ("", "nn.", "th.nn.", "torch.nn."):
        for name in ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU"):
            assert _expression(f"dict(activation_fn={prefix}{name})") == {"activation_fn": getattr(torch.nn, name)}
    assert _expression("{'n_sampled_goal': 4, 'goal_selection_strategy': 'future'}")["n_sampled_goal"] == 4
    assert _expression({"already": "parsed"}) == {"already": "parsed"}


def test_every_shipped_config_section_still_loads():
    import yaml

    from cfr_gym.agents.train import HYPERPARAMS, load_config

    for file in sorted(HYPERPARAMS.glob("*.yml")):
        algo = file.stem.split("_")[0]  # ppo_finetune.yml and ppo_forward_only.yml are PPO files
        for env_id in yaml.safe_load(file.read_text()):
            config = load_config(env_id, algo, file)
            assert isinstance(config.algo_kwargs.get("policy_kwargs", {}), dict)


def test_a_config_string_that_escapes_to_the_shell_is_refused_and_runs_nothing(tmp_path):
    from cfr_gym.agents.train import load_config

    target = tmp_path / "pwned"
    payload = (
        "[c for c in ().__class__.__base__.__subclasses__() if c.__name__ == '_wrap_close'][0]"
        f".__init__.__globals__['system']('touch {target}')"
    )
    config = tmp_path / "sac.yml"
    config.write_text(f"CFRParking-v1:\n  policy_kwargs: {json.dumps(payload)}\n")
    with pytest.raises(ValueError, match=r"config expression .*is not allowed"):
        load_config("CFRParking-v1", "sac", config)
    assert not target.exists()


@pytest.mark.parametrize(
    ("text", "named"),
    [
        ("dict(activation_fn=nn.Sequential)", "'nn.Sequential' is not allowed"),
        ("dict(a=open('x', 'w'))", "\"open('x', 'w')\" is not allowed"),
        ("dict(n=1 + 1)", "'1 + 1' is not allowed"),
        ("dict(**other)", "dict(...) takes keyword arguments only"),
        ("dict(a=", "is not a valid expression"),
    ],
)
def test_anything_but_data_in_policy_kwargs_is_refused_naming_it(text, named):
    from cfr_gym.agents.train import _expression

    with pytest.raises(ValueError, match=re.escape(named)):
        _expression(text)


# ------------------------------------------------------------------ 9. scenario files
def test_a_large_scenario_file_still_names_its_duplicates(tmp_path):
    from cfr_gym.evaluation.scenarios import load_scenarios

    rows = [
        {"name": f"s{i % 9998}", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [1.0, 0.0, 0.0],
         "max_seconds": 60, "seed": i}
        for i in range(10_000)
    ]  # fmt: skip
    file = tmp_path / "scenarios.json"
    file.write_text(json.dumps(rows))
    with pytest.raises(ValueError, match=r"duplicate scenario name\(s\) \['s0', 's1'\]"):
        load_scenarios(file)
    file.write_text(json.dumps(rows[:9998]))
    assert len(load_scenarios(file)) == 9998


# ------------------------------------------------------------------ 10. the soak's adversaries
def test_the_soak_runs_every_adversary_on_every_registered_id():
    from cfr_gym.soak import ADVERSARIES, soak_plan

    plan = soak_plan(1000)
    for env_id in all_env_ids():
        runs = {policy for run_id, policy, _, _ in plan if run_id == env_id}
        assert {"random", "single", *ADVERSARIES} <= runs


@pytest.mark.parametrize("name", ["full_reverse", "bang_bang_curvature", "stop_and_go", "opposed_wheels"])
def test_each_adversary_drives_at_the_edge_of_the_action_box(name):
    from cfr_gym.soak import ADVERSARIES

    policy, kwargs = ADVERSARIES[name]
    dim = 4 if kwargs.get("action_mode") == "wheels" else 2
    actions = np.array([policy(t, 16) for t in range(60)])
    assert actions.shape == (60, 16, dim)
    assert np.all(np.abs(actions) <= 1.0) and np.max(np.abs(actions)) == 1.0
    if name == "full_reverse":
        assert np.all(actions[..., 0] == -1.0)
    if name == "bang_bang_curvature":
        assert set(np.unique(actions[..., 1])) == {-1.0, 1.0}
    if name == "opposed_wheels":  # every step, some wheel is driven against another
        assert np.all(actions.max(axis=-1) == 1.0) and np.all(actions.min(axis=-1) == -1.0)


def test_the_soak_reports_an_observation_outside_its_space_with_where():
    from cfr_gym.soak import SoakResult, _watch

    envs = gym.make_vec("CFRPathFollow-v1", num_envs=3, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    obs = obs.copy()
    obs[1, 3] = 9.0  # along-path error, bounded by the clip of 2 m
    result = SoakResult("test")
    _watch(result, obs, np.zeros(3), {}, envs.observation_space, envs.single_observation_space)
    assert result.anomalies == ["observation outside its space at step 0: robot 1 [3] = 9 not in [-2, 2]"]


def test_the_soak_checks_dict_observations_of_the_goal_env():
    from cfr_gym.soak import SoakResult, _watch

    envs = gym.make_vec("CFRParkingGoal-v1", num_envs=2, vectorization_mode="vector_entry_point")
    obs, _ = envs.reset(seed=0)
    obs = {k: v.copy() for k, v in obs.items()}
    obs["achieved_goal"][0, 2] = 1.5  # a cosine
    result = SoakResult("test")
    _watch(result, obs, np.zeros(2), {}, envs.observation_space, envs.single_observation_space)
    assert len(result.anomalies) == 1 and "robot 0 achieved_goal: [2] = 1.5 not in [-1, 1]" in result.anomalies[0]


@pytest.mark.parametrize("env_id", all_env_ids())
def test_a_short_soak_of_the_adversaries_runs_on_every_id(env_id):
    from cfr_gym.soak import ADVERSARIES, soak, soak_single

    kwargs = {"path": "circle"} if env_id == "CFRPathFollow-v1" else {}
    results = [soak(env_id, name, 64, num_envs=8, **kwargs) for name in ADVERSARIES]
    results += soak_single(env_id, 20, **kwargs)
    for result in results:
        assert result.steps >= 20
        assert not [a for a in result.anomalies if "Traceback" in a], result.anomalies
        if not env_id.startswith("CFRPathFollow"):  # parking: nothing at all (the path task: see the soak)
            assert result.anomalies == [], result.anomalies


# ------------------------------------------------------------------ 11. what friction does today
def test_friction_changes_the_motion_as_the_readme_says_and_not_in_the_rolling_ablation():
    from cfr_gym.sim import SimConfig

    readme = (REPO / "README.md").read_text()
    assert "changes\nhow the robot moves" in readme or "changes how the robot moves" in readme.replace("\n", " ")
    runs = {}
    for mu in (0.3, 1.5):
        env = make(randomisation={"friction": mu})
        env.reset(seed=0, options={"start_pose": [1.0, 1.0, 0.0]})
        for _ in range(40):
            *_, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
        runs[mu] = info
    # a full-curvature turn at full speed: at mu = 0.3 the wheels slide, at 1.5 they hold
    assert runs[0.3]["slip_distance"] > 10 * max(runs[1.5]["slip_distance"], 1e-3)
    assert not np.allclose(runs[0.3]["true_pose"], runs[1.5]["true_pose"], atol=1e-3)
    rolling = {}
    for mu in (0.3, 1.5):  # the rolling ablation: friction only scales the reported usage
        env = make(randomisation={"friction": mu}, sim_config=SimConfig(contact="rolling"))
        env.reset(seed=0, options={"start_pose": [1.0, 1.0, 0.0]})
        for _ in range(40):
            *_, info = env.step(np.array([1.0, 1.0], dtype=np.float32))
        rolling[mu] = info
    assert np.array_equal(rolling[0.3]["true_pose"], rolling[1.5]["true_pose"])
