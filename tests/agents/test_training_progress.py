"""Training progress a person can read, and the run's learning curve."""

import io
import json
import math

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from cfr_gym.agents.progress import TrainingProgress
from cfr_gym.agents.train import train
from cfr_gym.envs.sb3 import make_sb3_vec_env


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


class TenSecondsPerLook:
    """A wall clock that moves on 10 s each time it is read."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 10.0
        return self.now


def tiny_ppo(n_envs=2):
    from stable_baselines3 import PPO

    venv = make_sb3_vec_env("CFRParking-v1", n_envs, seed=0, max_episode_steps=20)
    return PPO("MlpPolicy", venv, n_steps=32, batch_size=64, n_epochs=1, seed=0, device="cpu")


def test_a_plain_stream_gets_a_line_every_interval_and_a_last_one():
    stream = io.StringIO()
    model = tiny_ppo()
    model.learn(128, callback=TrainingProgress(128, every_seconds=30.0, stream=stream, clock=TenSecondsPerLook()))
    lines = stream.getvalue().splitlines()
    # 64 steps of 2 envs: the clock reads 10 s further at each step, so a line every third step, and the last
    assert len(lines) == 64 // 3 + 1
    assert all(line.startswith("train: ") for line in lines)
    assert lines[0].startswith("train: 6/128 steps (5 %) | ")  # the third step: 3 x 2 envs
    assert lines[-1].startswith("train: 128/128 steps (100 %) | ") and lines[-1].endswith(" | done")
    assert "env-steps/s" in lines[-1] and "success 0.00 (last " in lines[-1] and "return " in lines[-1]
    assert "\r" not in stream.getvalue()  # no bar redraws in a log


def test_before_any_episode_ends_the_line_says_so():
    stream = io.StringIO()
    model = tiny_ppo()  # 20-step episodes: none has ended by the third step
    model.learn(64, callback=TrainingProgress(64, every_seconds=0.0, stream=stream))
    first = stream.getvalue().splitlines()[0]
    assert first.startswith("train: 2/64 steps") and "success - (no episode finished yet)" in first


def test_a_terminal_gets_a_bar_with_the_figures_as_its_postfix():
    stream = Terminal()
    model = tiny_ppo()
    model.learn(128, callback=TrainingProgress(128, every_seconds=30.0, stream=stream, clock=TenSecondsPerLook()))
    shown = stream.getvalue()
    assert "\r" in shown and "128/128" in shown  # tqdm redraws one line
    assert "success 0.00 (last " in shown and "env-steps/s" in shown
    assert "train: " not in shown  # no plain lines on a terminal


def test_a_negative_or_infinite_interval_is_refused():
    for every in (-1.0, math.inf, "30"):
        with pytest.raises(ValueError, match="progress every_seconds must be a finite number of seconds >= 0"):
            TrainingProgress(10, every_seconds=every)


def test_a_smoke_run_prints_progress_to_a_captured_stream_and_writes_its_learning_curve(tmp_path):
    file = tmp_path / "ppo_tiny.yml"
    section = {"n_envs": 4, "n_timesteps": 2048, "normalize": True, "n_steps": 64, "batch_size": 256,
               "n_epochs": 1, "env_kwargs": {"max_episode_steps": 50}}  # fmt: skip
    file.write_text(yaml.safe_dump({"CFRParking-v1": section}))
    stream = io.StringIO()
    run = train("CFRParking-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", eval_every=512, eval_episodes=2,
                progress_every=0.0, progress_stream=stream)  # fmt: skip
    lines = stream.getvalue().splitlines()
    assert len(lines) == 2048 // 4 + 1  # progress_every=0: a line at every step, and the last
    assert lines[-1].startswith("train: 2,048/2,048 steps (100 %) | ") and lines[-1].endswith(" | done")
    assert all("env-steps/s" in line and "success " in line for line in lines)
    png = run / "learning_curve.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    summary = json.loads((run / "summary.json").read_text())
    with np.load(run / "evaluations.npz") as log:
        assert len(summary["evaluation_cpu_seconds"]) == len(log["timesteps"]) == 4  # one CPU time per evaluation
    assert np.all(np.diff(summary["evaluation_cpu_seconds"]) > 0)
    assert summary["cpu_seconds"] >= summary["evaluation_cpu_seconds"][-1] > 0
    assert yaml.safe_load((run / "config.yml").read_text())["cpu_seconds"] > 0


def test_without_an_evaluation_the_learning_curve_is_skipped_with_a_word(tmp_path, capsys):
    file = tmp_path / "ppo_tiny.yml"
    section = {"n_envs": 2, "n_timesteps": 64, "normalize": False, "n_steps": 32, "batch_size": 64, "n_epochs": 1}
    file.write_text(yaml.safe_dump({"CFRParking-v1": section}))
    run = train("CFRParking-v1", "ppo", config_file=file, out_dir=tmp_path / "runs", eval_every=10_000,
                progress_bar=False)  # fmt: skip
    assert not (run / "learning_curve.png").exists()
    assert "learning_curve.png skipped: run " in capsys.readouterr().err


def test_the_line_names_the_curriculum_stage_and_its_start_region():
    from cfr_gym.agents.curriculum import CurriculumSpec, SuccessCurriculum

    stream = io.StringIO()
    spec = CurriculumSpec.from_config({"stages": [
        {"position": 0.2, "heading": 30.0, "start_distance": [0.4, 1.0], "start_spread": 0.1}]})  # fmt: skip
    curriculum = SuccessCurriculum(spec)
    progress = TrainingProgress(64, every_seconds=0.0, stream=stream, curriculum=curriculum)
    tiny_ppo().learn(64, callback=[curriculum, progress])
    assert "curriculum stage 0/1 (0.2 m, 30 deg, starts 0.4-1 m)" in stream.getvalue().splitlines()[-1]
