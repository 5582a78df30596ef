"""The success curriculum: an adjustable parking success test, the stage logic, and its wiring into training."""

import json
import math

import gymnasium as gym
import numpy as np
import pytest
import yaml

import cfr_gym  # noqa: F401

pytest.importorskip("stable_baselines3")

from cfr_gym.agents.curriculum import CurriculumSchedule, CurriculumSpec, SuccessCurriculum
from cfr_gym.agents.train import load_config, train
from cfr_gym.envs.sb3 import make_sb3_vec_env
from cfr_gym.tasks.parking.env import StartRegion, SuccessTolerance

OWN = SuccessTolerance(0.02, math.radians(10.0), 0.01)
#: a test every start passes at its first step (the starts lie 1-3 m away, any heading, at rest)
PASSED_AT_ONCE = (3.5, 180.0, 1.0)


def step_at_rest(env, start):
    env.reset(seed=0, options={"start_pose": start})
    *_, terminated, _, info = env.step(np.zeros(2, dtype=np.float32))
    return bool(info["is_success"]), terminated


# ---------------------------------------------------------------- the env's success test
def test_the_env_starts_with_its_own_success_test():
    env = gym.make("CFRParking-v1")
    assert env.unwrapped.success_tolerance == OWN


def test_setting_a_looser_tolerance_makes_a_nearby_rest_a_success_and_resetting_it_undoes_that():
    env = gym.make("CFRParking-v1")
    start = [0.08, 0.0, math.radians(15.0)]  # 8 cm and 15 deg off, at rest
    assert step_at_rest(env, start) == (False, False)
    env.unwrapped.set_success_tolerance(0.10, math.radians(20.0))
    assert step_at_rest(env, start) == (True, True)
    assert env.unwrapped.success_tolerance == SuccessTolerance(0.10, math.radians(20.0), 0.01)  # speed kept
    env.unwrapped.set_success_tolerance(OWN.position, OWN.heading, OWN.speed)
    assert step_at_rest(env, start) == (False, False)


def test_each_of_the_three_tolerances_is_honoured():
    env = gym.make("CFRParking-v1")
    env.unwrapped.set_success_tolerance(0.10, math.radians(20.0))
    assert step_at_rest(env, [0.12, 0.0, 0.0])[0] is False  # beyond the position tolerance
    assert step_at_rest(env, [0.05, 0.0, math.radians(25.0)])[0] is False  # beyond the heading tolerance
    env.unwrapped.set_success_tolerance(0.5, math.radians(20.0), speed=0.01)
    env.reset(seed=0, options={"start_pose": [-0.3, 0.0, 0.0]})
    for _ in range(10):  # driving at the goal at full speed: within 0.5 m, but too fast
        *_, info = env.step(np.array([0.5, 0.0], dtype=np.float32))
    assert abs(info["speed"]) > 0.01 and info["position_error"] < 0.5 and not info["is_success"]


@pytest.mark.parametrize(
    ("arguments", "message"),
    [
        ((-0.1, 0.1), "success_position must be a positive number, got -0.1"),
        ((0.1, 4.0), "success_heading must lie in (0, pi] rad, got 4.0"),
        ((0.1, 0.1, math.nan), "success_speed must be a positive number, got nan"),
    ],
)
def test_a_bad_tolerance_is_refused_and_the_test_in_force_is_kept(arguments, message):
    env = gym.make("CFRParking-v1")
    with pytest.raises(ValueError) as err:
        env.unwrapped.set_success_tolerance(*arguments)
    assert message in str(err.value)
    assert env.unwrapped.success_tolerance == OWN


def test_the_sb3_adapter_sets_the_tolerance_of_every_sub_env():
    venv = make_sb3_vec_env("CFRParking-v1", 3, seed=0)
    venv.env_method("set_success_tolerance", 0.10, math.radians(20.0))
    assert venv.get_attr("success_tolerance") == [SuccessTolerance(0.10, math.radians(20.0), 0.01)] * 3


def test_her_relabels_against_the_tolerance_in_force():
    from stable_baselines3 import SAC, HerReplayBuffer

    venv = make_sb3_vec_env("CFRParkingGoal-v1", 1, seed=0)
    model = SAC("MultiInputPolicy", venv, replay_buffer_class=HerReplayBuffer, learning_starts=1500, device="cpu")
    desired = np.array([[0.0, 0.0, 1.0, 0.0, 0.0]])
    achieved = np.array([[0.08, 0.0, math.cos(0.2), math.sin(0.2), 0.0]])  # 8 cm, 11.5 deg from the goal

    def her_reward():  # how HerReplayBuffer computes a relabelled reward: through its env
        return model.replay_buffer.env.env_method("compute_reward", achieved, desired, [{}], indices=[0])[0]

    assert her_reward().tolist() == [-1.0]
    venv.env_method("set_success_tolerance", 0.10, math.radians(20.0))
    assert her_reward().tolist() == [0.0]


# ------------------------------------------------------------------------ the stage logic
def test_the_default_stages_run_from_20_cm_to_the_envs_own_test():
    stages = CurriculumSpec().tolerances(OWN)
    assert [(s.position, round(math.degrees(s.heading), 9)) for s in stages] == [
        (0.20, 30.0), (0.10, 20.0), (0.05, 15.0), (0.02, 10.0),
    ]  # fmt: skip
    assert stages[-1] == OWN and {s.speed for s in stages} == {0.01}


def test_the_schedule_advances_on_a_synthetic_success_stream_and_never_loosens():
    spec = CurriculumSpec(window=10, threshold=0.8)
    schedule = CurriculumSchedule(spec.tolerances(OWN), spec.window, spec.threshold)
    rng = np.random.default_rng(0)
    stream = [bool(s) for s in rng.random(400) < 0.3] + [True] * 60 + [bool(s) for s in rng.random(400) < 0.5]
    stages, positions = [], []
    for timestep, success in enumerate(stream):
        schedule.record([success], timestep)
        stages.append(schedule.stage)
        positions.append(schedule.tolerance.position)
    assert stages[399] == 0  # at 30 % success no 10 episodes of this stream reached 80 %
    assert stages[-1] == 3 and schedule.final and schedule.tolerance == OWN  # the run of successes went through
    assert (np.diff(stages) >= 0).all()  # never back
    assert (np.diff(positions) <= 0).all()  # never looser
    assert [entry["stage"] for entry in schedule.history] == [0, 1, 2, 3]
    entered = [entry["timestep"] for entry in schedule.history[1:]]
    assert 400 <= entered[0] < 410 and np.diff(entered).tolist() == [10, 10]  # each stage: 10 episodes of its own


def test_a_stage_needs_a_full_window_of_its_own_episodes():
    schedule = CurriculumSchedule(CurriculumSpec(window=5, threshold=0.6).tolerances(OWN), 5, 0.6)
    assert not schedule.record([True] * 4, 0)  # 4 successes of 4: the window is not full yet
    assert schedule.record([True], 1) and schedule.stage == 1
    assert schedule.success_rate is None  # the looser test's episodes do not count for the next stage
    assert not schedule.record([True, True, False, False, False], 2) and schedule.success_rate == 0.4


@pytest.mark.parametrize(
    ("stages", "message"),
    [
        (((0.05, 15.0), (0.10, 20.0)), "stage 1 (0.1 m, 20 deg, 0.01 m/s) is looser than stage 0"),
        (((0.20, 30.0), (0.01, 10.0)), "stage 1 (0.01 m, 10 deg, 0.01 m/s) is stricter than the env's own test"),
        (((0.20, 30.0, 0.005),), "stricter than the env's own test"),
    ],
)
def test_stages_that_loosen_or_go_below_the_envs_test_are_refused(stages, message):
    with pytest.raises(ValueError) as err:
        CurriculumSpec(stages).tolerances(OWN)
    assert message in str(err.value)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stages": ()}, "curriculum stages must be a non-empty list"),
        ({"stages": ((0.2,),)}, "curriculum stage 0 must be (position m, heading deg)"),
        ({"stages": ((0.2, 200.0),)}, "heading [deg] must lie in (0, 180]"),
        ({"stages": ((0.0, 30.0),)}, "curriculum stage 0 position [m] must be a finite number > 0, got 0.0"),
        ({"window": 0}, "curriculum window must be an integer >= 1 (episodes), got 0"),
        ({"threshold": 1.5}, "curriculum threshold must be a success rate in (0, 1], got 1.5"),
    ],
)
def test_a_bad_curriculum_spec_is_refused_naming_the_field(kwargs, message):
    with pytest.raises(ValueError) as err:
        CurriculumSpec(**kwargs)
    assert message in str(err.value)


# --------------------------------------------------------------------------- a start curriculum
OWN_REGION = StartRegion((1.0, 3.0), 1.0)
START_STAGES = [
    {"position": 0.2, "heading": 30.0, "speed": 0.05, "start_distance": [0.4, 1.0], "start_spread": 0.1},
    [0.1, 20.0],  # no region: the env's own
]


def test_config_stages_with_start_regions_read_into_one_region_per_stage():
    wider = {"position": 0.05, "heading": 15.0, "start_distance": [1.0, 3.0], "start_spread": 0.5}
    spec = CurriculumSpec.from_config({"stages": [START_STAGES[0], wider]})
    assert spec.starts == ((0.4, 1.0, 0.1), (1.0, 3.0, 0.5))
    assert spec.tolerances(OWN)[-1] == OWN and len(spec.tolerances(OWN)) == 3
    assert spec.regions(OWN, OWN_REGION) == [StartRegion((0.4, 1.0), 0.1), StartRegion((1.0, 3.0), 0.5), OWN_REGION]
    assert CurriculumSpec.from_config(spec.record()) == spec  # the run folder's record reads back


def test_a_last_stage_at_the_envs_test_but_a_narrow_region_still_ends_in_the_envs_own_region():
    spec = CurriculumSpec(((0.02, 10.0),), starts=((0.4, 1.0, 0.1),))
    assert spec.tolerances(OWN) == [OWN, OWN]
    assert spec.regions(OWN, OWN_REGION) == [StartRegion((0.4, 1.0), 0.1), OWN_REGION]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ({"stages": [{"position": 0.2, "heading": 30.0, "start_spread": 0.1}]},
         "start_spread needs start_distance [low, high] (m) too"),
        ({"stages": [{"position": 0.2, "heading": 30.0, "start_distance": 1.0}]},
         "start_distance must be [low, high] (m), got 1.0"),
        ({"stages": [{"position": 0.2, "heading": 30.0, "start": [1, 2]}]}, "key(s) ['start'] unknown"),
        ({"stages": [{"position": 0.2}]}, "key(s) ['heading'] missing"),
        ({"stages": [{"position": 0.2, "heading": 30.0, "start_distance": [1.0, 0.5]}]},
         "start distance must be (low, high) with low <= high"),
        ({"stages": [{"position": 0.2, "heading": 30.0, "start_distance": [0.5, 1.0], "start_spread": 1.2}]},
         "start spread must lie in (0, 1], got 1.2"),
        ({"stages": [{"position": 0.2, "heading": 30.0, "start_distance": [0.5, 1.0], "start_spread": 0.5},
                     {"position": 0.1, "heading": 20.0, "start_distance": [0.5, 1.0], "start_spread": 0.2}]},
         "stage 1 start spread 0.2 is narrower than the stage before's (0.5): a start curriculum only widens"),
        ({"stages": START_STAGES[::-1]}, "stage 1 start spread 0.1 is narrower than the stage before's (1)"),
    ],
)  # fmt: skip
def test_a_bad_start_region_in_a_config_is_refused_naming_the_stage(value, message):
    with pytest.raises(ValueError) as err:
        CurriculumSpec.from_config(value)
    assert message in str(err.value)


def test_the_callback_sets_the_training_envs_start_region_and_the_eval_env_keeps_its_own():
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env("CFRParking-v1", 2, seed=0, max_episode_steps=20)
    eval_env = make_sb3_vec_env("CFRParking-v1", 2, seed=1, max_episode_steps=20)
    spec = CurriculumSpec.from_config({"stages": START_STAGES, "window": 10_000})
    curriculum = SuccessCurriculum(spec)
    PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu").learn(64, callback=curriculum)
    assert venv.get_attr("start_region")[0] == StartRegion((0.4, 1.0), 0.1)
    assert eval_env.get_attr("start_region")[0] == OWN_REGION
    assert curriculum.history[0]["start_distance_m"] == [0.4, 1.0] and curriculum.history[0]["start_spread"] == 0.1
    schedule = curriculum.schedule
    assert schedule is not None and schedule.regions == [StartRegion((0.4, 1.0), 0.1), OWN_REGION, OWN_REGION]


def test_a_stage_change_moves_the_starts_of_the_next_episodes():
    schedule = CurriculumSchedule(
        [SuccessTolerance(3.5, math.pi, 1.0), OWN], 1, 1.0, [StartRegion((0.4, 1.0), 0.1), OWN_REGION]
    )
    assert schedule.region == StartRegion((0.4, 1.0), 0.1)
    assert schedule.record([True], 100) and schedule.region == OWN_REGION
    assert schedule.history[1]["start_distance_m"] == [1.0, 3.0] and schedule.history[1]["start_spread"] == 1.0


# ----------------------------------------------------------------------------- in training
def test_the_callback_loosens_the_training_env_only_and_the_eval_env_keeps_the_envs_test(tmp_path):
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import EvalCallback

    venv = make_sb3_vec_env("CFRParking-v1", 2, seed=0, max_episode_steps=50)
    eval_env = make_sb3_vec_env("CFRParking-v1", 2, seed=1, max_episode_steps=50)
    curriculum = SuccessCurriculum(CurriculumSpec((PASSED_AT_ONCE,), window=10_000, threshold=1.0))
    evaluation = EvalCallback(eval_env, n_eval_episodes=2, eval_freq=32, log_path=str(tmp_path), verbose=0)
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(128, callback=[curriculum, evaluation])
    assert venv.get_attr("success_tolerance")[0] == SuccessTolerance(3.5, math.pi, 1.0)
    assert eval_env.get_attr("success_tolerance")[0] == OWN
    assert list(model.ep_success_buffer) == [True] * len(model.ep_success_buffer) != []  # every start passed
    assert evaluation.evaluations_successes and not any(map(any, evaluation.evaluations_successes))
    assert np.min(evaluation.evaluations_length) == 50  # strict: nobody parked, every episode ran to its limit


def tiny_config(tmp_path, env_id="CFRParking-v1", algo="ppo", **extra):
    section = {"n_envs": 4, "n_timesteps": 2048, "policy": "MlpPolicy", "normalize": False,
               "env_kwargs": {"max_episode_steps": 100}, **extra}  # fmt: skip
    if algo == "ppo":
        section.update(n_steps=128, batch_size=256, n_epochs=1)
    file = tmp_path / f"{algo}_curriculum.yml"
    file.write_text(yaml.safe_dump({env_id: section}))
    return file


def test_a_smoke_run_with_the_curriculum_records_its_stages_in_the_run_folder(tmp_path):
    stages = [list(PASSED_AT_ONCE), [3.0, 180.0, 1.0]]  # both passed at once: the run reaches the env's own test
    file = tiny_config(tmp_path, curriculum={"stages": stages, "window": 8, "threshold": 1.0})
    run = train("CFRParking-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", eval_every=1024,
                eval_episodes=2, progress_bar=False)  # fmt: skip
    recorded = yaml.safe_load((run / "config.yml").read_text())["curriculum"]
    assert recorded["stages"] == stages and recorded["window"] == 8 and recorded["threshold"] == 1.0
    history = recorded["history"]
    assert [(h["stage"], h["position_m"], h["heading_deg"]) for h in history] == [
        (0, 3.5, 180.0), (1, 3.0, 180.0), (2, 0.02, 10.0),
    ]  # fmt: skip
    assert history[1]["episodes"] == 8 and history[1]["success_rate_before"] == 1.0
    assert 0 < history[1]["timestep"] < history[2]["timestep"] < 2048
    assert json.loads((run / "summary.json").read_text())["curriculum_history"] == history
    successes = np.load(run / "evaluations.npz")["successes"]
    assert successes.size and not successes.any()  # the evaluation ran the env's own test


def test_train_curriculum_true_uses_the_default_stages(tmp_path):
    run = train("CFRParking-v1", "ppo", config_file=tiny_config(tmp_path), out_dir=tmp_path / "runs",
                timesteps=512, eval_every=100_000, eval_episodes=1, progress_bar=False, curriculum=True)  # fmt: skip
    recorded = yaml.safe_load((run / "config.yml").read_text())["curriculum"]
    assert recorded["stages"] == [[0.2, 30.0], [0.1, 20.0], [0.05, 15.0]]
    assert recorded["history"][0]["position_m"] == 0.2


def test_a_config_curriculum_is_read_and_checked(tmp_path):
    spec = load_config("CFRParking-v1", "ppo", tiny_config(tmp_path, curriculum=True)).curriculum
    assert spec == CurriculumSpec()
    assert load_config("CFRParking-v1", "ppo", tiny_config(tmp_path)).curriculum is None
    with pytest.raises(ValueError, match=r"CFRParking-v1: 'curriculum' key\(s\) \['stage'\] unknown"):
        load_config("CFRParking-v1", "ppo", tiny_config(tmp_path, curriculum={"stage": [[0.2, 30]]}))
    with pytest.raises(ValueError, match="curriculum window must be an integer >= 1"):
        load_config("CFRParking-v1", "ppo", tiny_config(tmp_path, curriculum={"window": 0}))


def test_the_curriculum_is_refused_for_path_following(tmp_path):
    file = tiny_config(tmp_path, env_id="CFRPathFollow-v1")
    with pytest.raises(ValueError, match="CFRPathFollow-v1 has none"):
        train("CFRPathFollow-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", curriculum=True)
    assert not (tmp_path / "runs").exists()  # refused before the run folder


def test_a_sweeps_trial_files_keep_the_base_configs_curriculum(tmp_path):
    from cfr_gym.agents.sweep import trial_section

    spec = {"stages": [[0.2, 30.0], [0.1, 20.0, 0.02]], "window": 50, "threshold": 0.6}
    base = load_config("CFRParking-v1", "ppo", tiny_config(tmp_path, curriculum=spec))
    trial = tmp_path / "trial.yml"
    trial.write_text(yaml.safe_dump({"CFRParking-v1": trial_section(base, {"learning_rate": 0.001})}))
    assert load_config("CFRParking-v1", "ppo", trial).curriculum == base.curriculum == CurriculumSpec.from_config(spec)
