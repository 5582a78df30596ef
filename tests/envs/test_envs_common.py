"""What every cfr-gym environment promises: the checkers pass, seeds reproduce, bad input is refused."""

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import cfr_gym  # noqa: F401
from cfr_gym.tasks import TASKS, all_env_ids

VARIANTS = [
    ("CFRParking-v1", {}),
    ("CFRParking-v1", {"action_mode": "wheels"}),
    ("CFRParking-v1", {"observe_true_pose": True, "control_hz": 50}),
    ("CFRParking-v1", {"randomisation": {"plant_mismatch": 0.1, "encoder_counts": (200, 1000), "friction": (0.3, 0.9),
                                         "odometry_noise": 0.01}}),
    ("CFRParkingGoal-v1", {}),
    ("CFRPathFollow-v1", {}),
    ("CFRPathFollow-v1", {"path": "circle"}),
    ("CFRPathFollow-v1", {"path": "random", "action_mode": "wheels"}),
    ("CFRTrajectoryTrack-v1", {"reference": "random", "action_mode": "wheels"}),
]  # fmt: skip
# every registered id in its default form, so a new task meets every check here with no edit
VARIANTS += [(env_id, {}) for env_id in all_env_ids() if (env_id, {}) not in VARIANTS]
PLAIN_IDS = [task.env_id for task in TASKS.values()]
IDS = [f"{env_id}-{'-'.join(kwargs) or 'default'}" for env_id, kwargs in VARIANTS]


@pytest.fixture(params=VARIANTS, ids=IDS)
def variant(request):
    return request.param


def test_gymnasium_check_env_passes_without_warnings(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(env.unwrapped, skip_render_check=True)


def test_sb3_check_env_passes_without_warnings(variant):
    sb3_env_checker = pytest.importorskip("stable_baselines3.common.env_checker")
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_env_checker.check_env(env.unwrapped, warn=True)


def test_the_same_seed_gives_the_same_episode(variant):
    env_id, kwargs = variant

    def episode(seed: int) -> list[np.ndarray]:
        env = gym.make(env_id, **kwargs)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        trace = [obs]
        for _ in range(30):
            obs, reward, *_ = env.step(env.action_space.sample())
            trace.append(obs)
            trace.append(np.array([reward]))
        return trace

    first, again, other = episode(3), episode(3), episode(4)
    for a, b in zip(first, again, strict=True):
        np.testing.assert_array_equal(_flat(a), _flat(b))
    assert any(not np.array_equal(_flat(a), _flat(b)) for a, b in zip(first, other, strict=True))


def _flat(x):
    if isinstance(x, dict):
        return np.concatenate([np.ravel(v) for v in x.values()])
    return np.ravel(x)


def test_start_pose_option_is_honoured(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    # within 0.5 m of every task's start (a path's, a reference's), so every task takes it
    _, info = env.reset(seed=0, options={"start_pose": [0.3, -0.2, 0.25]})
    np.testing.assert_allclose(info["true_pose"], [0.3, -0.2, 0.25])
    np.testing.assert_allclose(info["odometry_pose"], [0.3, -0.2, 0.25])


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, 1.5, -1.0001])
def test_a_bad_action_raises_value_error_naming_it(variant, bad):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    action = np.zeros(env.action_space.shape, dtype=np.float32)
    action[-1] = bad
    with pytest.raises(ValueError, match=rf"action\[{action.size - 1}\] must be finite and within \[-1, 1\]"):
        env.step(action)


def test_a_wrongly_shaped_action_raises(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action must have shape"):
        env.step(np.zeros(7, dtype=np.float32))


def test_step_before_reset_raises(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, disable_env_checker=True, **kwargs).unwrapped
    with pytest.raises(gym.error.ResetNeeded, match="reset"):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))


@pytest.mark.parametrize("env_id", PLAIN_IDS)
def test_an_unknown_kwarg_raises(env_id):
    with pytest.raises(TypeError, match="unexpected keyword argument 'colour'"):
        gym.make(env_id, colour="red")


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reward_weights": {"progres": 1.0}}, r"unknown reward_weights key\(s\) \['progres'\]"),
        ({"randomisation": {"friction_range": 0.5}}, r"unknown randomisation key\(s\) \['friction_range'\]"),
        ({"control_hz": 30}, r"control_hz must be an integer that divides 1000 Hz"),
        ({"action_mode": "tank"}, r"action_mode must be one of \('motion', 'wheels'\)"),
        ({"u_max": 2.0}, r"u_max must lie in \(0, 1.095\] m/s"),
        ({"randomisation": {"plant_mismatch": 0.9}}, r"plant_mismatch must lie in \[0, 0.5\]"),
    ],
)
@pytest.mark.parametrize("env_id", PLAIN_IDS)
def test_bad_configuration_is_refused_by_name(env_id, kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(env_id, **kwargs)


def test_an_unknown_reset_option_raises(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    with pytest.raises(ValueError, match=r"unknown reset option\(s\) \['start'\]"):
        env.reset(seed=0, options={"start": [0, 0, 0]})


def test_render_returns_an_rgb_image(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, render_mode="rgb_array", **kwargs)
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0  # something is drawn
    env.close()


def test_info_reports_truth_odometry_costs_and_reward_terms(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs)
    env.reset(seed=1)
    *_, info = env.step(env.action_space.sample())
    for key in ("is_success", "true_pose", "odometry_pose", "traction_usage", "slip_distance", "wheel_voltages",
                "measured_speed", "measured_curvature"):  # fmt: skip
        assert key in info
    terms = {k: v for k, v in info.items() if k.startswith("reward/")}
    assert len(terms) >= 1 and all(isinstance(v, np.float64) for v in terms.values())  # every task names its terms


def test_env_publishes_its_action_scaling_and_robot(variant):
    env_id, kwargs = variant
    env = gym.make(env_id, **kwargs).unwrapped
    scaling = env.action_scaling
    assert scaling.u_max == pytest.approx(0.3)
    assert scaling.c_max == pytest.approx(env.robot_params.frame.c_max)
    assert scaling.action_dim == env.action_space.shape[0]


def test_the_environment_docs_equal_the_docstrings():
    from pathlib import Path

    from cfr_gym.envs.docs import environments_markdown

    committed = (Path(__file__).resolve().parents[2] / "docs" / "environments.md").read_text()
    assert committed == environments_markdown(), "regenerate: python -m cfr_gym.envs.docs > docs/environments.md"


@pytest.mark.parametrize("dtype", [np.float64, np.int64, np.float16])
def test_actions_of_another_dtype_are_converted_not_refused(dtype):
    env = gym.make("CFRParking-v1", disable_env_checker=True)
    env.reset(seed=0)
    obs, *_ = env.step(np.array([1, 0], dtype=dtype))
    assert obs.dtype == np.float32


def test_the_ids_resolve_without_importing_cfr_gym_first():
    """SubprocVecEnv workers make envs by id alone: "cfr_gym:CFRParking-v1" imports and registers."""
    import subprocess
    import sys

    code = "import gymnasium as gym; env = gym.make('cfr_gym:CFRParking-v1'); env.reset(seed=0); print('ok')"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and result.stdout.strip() == "ok", result.stderr[-2000:]
