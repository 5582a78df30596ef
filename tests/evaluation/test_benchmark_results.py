"""The benchmark keeps its numbers right and its results safe: limits, normalisation, checks, resume, Ctrl-C."""

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from cfr_gym.cli import main
from cfr_gym.evaluation import benchmark as bench
from cfr_gym.evaluation import benchmark_jobs, scenario_from_dict
from cfr_gym.evaluation.benchmark_plots import plot_trajectories
from cfr_gym.evaluation.policies import parse_policies

PARK = {"name": "p", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0], "max_seconds": 3,
        "seed": 0}  # fmt: skip


def scenarios(*changes):
    return [scenario_from_dict({**PARK, "name": f"p{i}", **change}) for i, change in enumerate(changes)]


def reject_constants(token):
    raise ValueError(f"not JSON: {token}")


def strict_load(path):
    """What JSON.parse or jq accept: no NaN, Infinity."""
    return json.loads(path.read_text(), parse_constant=reject_constants)


# ---------------------------------------------------------------- the scenario's limit wins
def test_a_scenario_longer_than_the_registered_limit_runs_its_own_length():
    parking = scenarios({"max_seconds": 90})  # registered: 1200 steps = 60 s
    path = [scenario_from_dict({**PARK, "name": "line", "env": "CFRPathFollow-v1", "start_pose": None,
                                "env_kwargs": {"path": "line", "s_des": 0.05}, "max_seconds": 150})]  # fmt: skip
    episodes = bench.run_benchmark(parking + path, parse_policies("zero", []), progress=False)
    steps = {e["scenario"]: e["steps"] for e in episodes}
    assert steps["p0"] == 1800  # 90 s at 20 Hz
    assert steps["line"] == 3000  # 150 s: the env's own budget at 0.05 m/s is 1.5 * 5 / 0.05 + 10 = 160 s


def test_env_kwargs_may_not_set_the_time_limit_behind_max_seconds():
    with pytest.raises(ValueError, match=r"the time limit is the field 'max_seconds'"):
        scenario_from_dict({**PARK, "env_kwargs": {"max_episode_steps": 10}})


# ---------------------------------------------------------------- SB3 normalisation
@pytest.fixture(scope="module")
def sb3_run(tmp_path_factory):
    """An (untrained) PPO model saved as ``cfr-gym train`` saves one, with skewed statistics beside it."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    folder = tmp_path_factory.mktemp("run")
    venv = VecNormalize(make_sb3_vec_env("CFRParking-v1", 2, seed=0), norm_obs=True)
    venv.obs_rms.mean = np.linspace(-1.0, 1.0, venv.observation_space.shape[0])
    venv.obs_rms.var = np.full(venv.observation_space.shape[0], 0.25)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=0)
    model.save(folder / "model.zip")
    venv.save(str(folder / "vecnormalize.pkl"))
    (folder / "config.yml").write_text("normalize: true\n")
    return folder, model, venv


def test_an_sb3_model_runs_with_the_statistics_beside_it_and_says_so(sb3_run):
    import gymnasium as gym

    folder, model, venv = sb3_run
    (spec,) = parse_policies(f"mine={folder / 'model.zip'}", [])
    assert spec.label == "mine (normalised)"
    env = gym.make("CFRParking-v1")
    policy = spec.build(env)
    obs, _ = env.reset(seed=3)
    expected, _ = model.predict(venv.normalize_obs(obs), deterministic=True)
    raw, _ = model.predict(obs, deterministic=True)
    got, _ = policy.predict(obs)
    assert np.array_equal(got, expected) and not np.allclose(raw, expected)


def test_a_model_trained_with_normalisation_is_refused_without_its_statistics(sb3_run, tmp_path):
    folder, _, _ = sb3_run
    (tmp_path / "model.zip").write_bytes((folder / "model.zip").read_bytes())
    (tmp_path / "config.yml").write_text((folder / "config.yml").read_text())
    with pytest.raises(ValueError, match=r"trained with normalize: true .*/vecnormalize.pkl is missing"):
        parse_policies(f"mine={tmp_path / 'model.zip'}", [])


# ---------------------------------------------------------------- evaluate validates
@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--env", "Pendulum-v1", "--policy", "zero"], r"unknown env id 'Pendulum-v1'"),
        (["--env", "CFRParkingGoal-v1", "--policy", "zero"], r"is plain: evaluate it with --env CFRParking-v1"),
        (["--env", "CFRPathFollow-v1", "--policy", "indiveri"], r"policy 'indiveri' does not serve CFRPathFollow-v1"),
    ],
)
def test_evaluate_refuses_what_it_cannot_evaluate(argv, message, capsys):
    assert main(["evaluate", "--suite", "quick", "--workers", "1", *argv]) == 2  # a user's mistake: one line
    out, err = capsys.readouterr()
    assert re.search(message, err)
    assert "| policy |" not in out


def test_a_benchmark_with_nothing_to_run_is_an_error(sb3_run):
    folder, _, _ = sb3_run  # a parking model: its spaces fit no path scenario
    path = [scenario_from_dict({**PARK, "env": "CFRPathFollow-v1", "start_pose": None, "env_kwargs": {}})]
    with pytest.raises(ValueError, match=r"no episode to run"):
        bench.run_benchmark(path, parse_policies(f"mine={folder / 'model.zip'}", []), progress=False)


# ---------------------------------------------------------------- checked first, kept as they finish
def test_a_bad_env_kwarg_in_the_last_scenario_is_found_before_the_first_episode(monkeypatch):
    ran = []
    monkeypatch.setattr(benchmark_jobs, "run_episode", lambda *a, **k: ran.append(1))
    bad = scenarios({}, {}, {"env_kwargs": {"succes_position": 0.01}})
    with pytest.raises(ValueError, match=r"scenario 'p2' \(CFRParking-v1.*succes_position"):
        bench.run_benchmark(bad, parse_policies("zero", []), progress=False)
    assert ran == []


def test_a_bad_start_in_the_last_scenario_is_found_before_the_first_episode(monkeypatch):
    ran = []
    monkeypatch.setattr(benchmark_jobs, "run_episode", lambda *a, **k: ran.append(1))
    far = {"env": "CFRPathFollow-v1", "env_kwargs": {"path": "line"}, "start_pose": [1000.0, 0.0, 0.0]}
    with pytest.raises(ValueError, match=r"scenario 'p1'.*start_pose must lie within"):
        bench.run_benchmark(scenarios({}, far), parse_policies("zero", []), progress=False)
    assert ran == []


def test_an_existing_or_unwritable_out_is_refused_before_anything_runs(tmp_path, capsys):
    (tmp_path / "results.json").write_text("{}")
    assert main(["benchmark", "--suite", "quick", "--out", str(tmp_path), "--no-progress"]) == 2
    assert re.search(r"already holds a benchmark \(results.json\); pass --force", capsys.readouterr().err)
    (tmp_path / "file").write_text("")
    assert main(["benchmark", "--suite", "quick", "--out", str(tmp_path / "file"), "--no-progress"]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        with pytest.raises(ValueError, match=r"cannot be written"):
            bench.ResultsFolder(locked / "out")


def test_an_interrupted_run_keeps_its_episodes_and_resumes(tmp_path, monkeypatch):
    runs = scenarios({}, {}, {}, {})
    policies = parse_policies("zero", [])
    real = bench.run_job
    count = []

    def interrupted_after_two(job):
        if len(count) == 2:
            raise KeyboardInterrupt
        count.append(job)
        return real(job)

    monkeypatch.setattr(bench, "run_job", interrupted_after_two)
    folder = bench.ResultsFolder(tmp_path)
    with pytest.raises(bench.BenchmarkInterrupted) as stop:
        bench.run_benchmark(runs, policies, progress=False, on_episode=folder.append, on_plan=folder.start)
    folder.close()
    bench.write_outputs(tmp_path, "mine", 0, stop.value.episodes, runs, plots=False, complete=False,
                  planned=stop.value.planned, overwrite=True)  # fmt: skip
    assert len((tmp_path / "episodes.jsonl").read_text().splitlines()) == 2
    results = strict_load(tmp_path / "results.json")
    assert results["complete"] is False and results["episodes_done"] == 2 and results["episodes_planned"] == 4

    monkeypatch.setattr(bench, "run_job", real)
    with pytest.raises(ValueError, match="--force to overwrite it or --resume"):
        bench.ResultsFolder(tmp_path)
    resumed = bench.ResultsFolder(tmp_path, resume=True)
    count.clear()
    monkeypatch.setattr(bench, "run_job", lambda job: count.append(job) or real(job))
    episodes = bench.run_benchmark(runs, policies, progress=False, on_episode=resumed.append, finished=resumed.finished,
                                   on_plan=resumed.start)  # fmt: skip
    assert len(resumed.finished) == 2  # checked against this run by start()
    assert [job.scenario.name for job in count] == ["p2", "p3"]  # only what was missing
    assert [e["scenario"] for e in episodes] == ["p0", "p1", "p2", "p3"]
    bench.write_outputs(tmp_path, "mine", 0, episodes, runs, plots=False, overwrite=True)
    assert strict_load(tmp_path / "results.json")["complete"] is True


# ---------------------------------------------------------------- Ctrl-C
STALL = """
import os, time
from pathlib import Path

from cfr_gym.evaluation import benchmark

real_run_job = benchmark.run_job


def run_job(job):
    # p0 and p1 finish; every other episode would run for an hour in its worker
    if job.scenario.name not in ("p0", "p1"):
        Path(os.environ["STALLED"], str(os.getpid())).write_text("")
        time.sleep(3600)
    return real_run_job(job)
"""


def test_ctrl_c_terminates_the_workers_and_keeps_what_finished(tmp_path):
    """The stop does not wait for the running episodes (an hour each here): the workers are terminated."""
    (tmp_path / "stall.py").write_text(STALL)
    stalled = tmp_path / "stalled"
    stalled.mkdir()
    file = tmp_path / "s.json"
    file.write_text(json.dumps([{**PARK, "name": f"p{i}", "max_seconds": 2} for i in range(6)]))
    out = tmp_path / "out"
    code = ("import sys, stall; from cfr_gym.evaluation import benchmark; benchmark.run_job = stall.run_job; "
            "from cfr_gym.cli import main; sys.exit(main(sys.argv[1:]))")  # fmt: skip
    command = [sys.executable, "-c", code, "benchmark", "--scenarios", str(file), "--policies", "zero",
               "--workers", "2", "--out", str(out), "--no-progress", "--no-plots"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
           "STALLED": str(stalled)}  # fmt: skip
    # Ctrl-C's default action in the benchmark, even where this test runs as a background job (which
    # starts with SIGINT ignored, and a child inherits that: Python would then never raise KeyboardInterrupt)
    process = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                               preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    episodes = out / "episodes.jsonl"
    deadline = time.monotonic() + 300
    while len(list(stalled.iterdir())) < 2 and time.monotonic() < deadline:  # both workers inside an endless episode
        time.sleep(0.2)
    assert process.poll() is None, process.communicate()
    workers = [int(p.name) for p in stalled.iterdir()]
    assert len(workers) == 2
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=300)  # a liveness bound: waiting for the episodes would take an hour
    assert process.returncode == 130
    assert "Traceback" not in stderr
    # besides the documented one-line notice of a first compile (a cold numba cache), one line
    lines = [line for line in stderr.splitlines() if line.strip() and not line.startswith("cfr-gym: compiling")]
    assert len(lines) == 1 and lines[0].startswith("interrupted: 2 of 6 episodes kept") and "--resume" in lines[0]
    assert sorted(json.loads(line)["scenario"] for line in episodes.read_text().splitlines()) == ["p0", "p1"]
    results = strict_load(out / "results.json")
    assert results["complete"] is False and results["episodes_done"] == 2
    for pid in workers:  # terminated, not left running their episodes
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the workers ask Linux to end them (prctl)")
def test_the_workers_end_when_the_benchmark_is_killed(tmp_path):
    """kill -9 of the benchmark process: its workers, inside hour-long episodes, end too."""
    (tmp_path / "stall.py").write_text(STALL)
    stalled = tmp_path / "stalled"
    stalled.mkdir()
    file = tmp_path / "s.json"
    file.write_text(json.dumps([{**PARK, "name": f"p{i}", "max_seconds": 2} for i in range(2, 6)]))
    code = ("import sys, stall; from cfr_gym.evaluation import benchmark; benchmark.run_job = stall.run_job; "
            "from cfr_gym.cli import main; sys.exit(main(sys.argv[1:]))")  # fmt: skip
    command = [sys.executable, "-c", code, "benchmark", "--scenarios", str(file), "--policies", "zero",
               "--workers", "2", "--out", str(tmp_path / "out"), "--no-progress", "--no-plots"]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), os.environ.get("PYTHONPATH", "")]),
           "STALLED": str(stalled)}  # fmt: skip
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    deadline = time.monotonic() + 300
    while len(list(stalled.iterdir())) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    workers = [int(p.name) for p in stalled.iterdir()]
    assert len(workers) == 2 and process.poll() is None
    process.kill()
    process.wait()
    deadline = time.monotonic() + 120  # a liveness bound: left alone, a worker would sleep for an hour
    alive = workers
    while alive and time.monotonic() < deadline:
        time.sleep(0.2)
        alive = [pid for pid in workers if os.path.exists(f"/proc/{pid}") and "Z" not in _state(pid)]
    assert not alive


def _state(pid):
    try:
        return open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()[0]
    except OSError:
        return "Z"


# ---------------------------------------------------------------- no silent overwrite
def test_force_replaces_an_earlier_benchmark_and_its_plots(tmp_path):
    argv = ["benchmark", "--suite", "quick", "--policies", "zero", "--out", str(tmp_path), "--workers", "1",
            "--no-progress"]  # fmt: skip
    stale = tmp_path / "trajectories" / "old-scenario.png"
    stale.parent.mkdir()
    stale.write_bytes(b"")
    (tmp_path / "results.json").write_text("{}")
    assert main([*argv, "--force"]) == 0
    assert not stale.exists() and strict_load(tmp_path / "results.json")["complete"] is True


def test_training_runs_are_numbered_and_never_replace_an_earlier_one(tmp_path):
    from cfr_gym.agents.train import _claim_run_folder, next_run_folder

    assert next_run_folder(tmp_path, "CFRParking-v1", "ppo").name == "CFRParking-v1_ppo_1"
    first = _claim_run_folder(tmp_path, "CFRParking-v1", "ppo")
    (first / "model.zip").write_text("first")
    second = _claim_run_folder(tmp_path, "CFRParking-v1", "ppo")
    assert (first.name, second.name) == ("CFRParking-v1_ppo_1", "CFRParking-v1_ppo_2")
    assert (first / "model.zip").read_text() == "first" and not any(second.iterdir())
    assert next_run_folder(tmp_path, "CFRParking-v1", "sac").name == "CFRParking-v1_sac_1"


# ---------------------------------------------------------------- plot names
def test_plot_names_of_different_scenarios_never_collide(tmp_path):
    episode = {"metrics": {"success": 0.0}, "policy": "zero", "trajectory": [[0.0, 0.0], [1.0, 1.0]]}
    names = ["park 1", "park_1", "park/1"]
    written = plot_trajectories([{**episode, "scenario": n} for n in names], tmp_path)
    assert len({p.name for p in written}) == 3 and all(p.is_file() for p in written)
    assert all(p.name.startswith("park_1-") for p in written)
    from cfr_gym.evaluation.review_plots import plot_bound_overlays

    bound = {**episode, "task": "parking", "motion_class": "forward", "bound_xy": [[0.0, 0.0], [1.0, 0.0]],
             "metrics": {"success": 0.0, "bound_length": 1.0}}  # fmt: skip
    overlays = plot_bound_overlays([{**bound, "scenario": n} for n in names], tmp_path / "bounds")
    assert len({p.name for p in overlays}) == 3 and all(p.is_file() for p in overlays)


# ---------------------------------------------------------------- strict JSON
def test_results_json_is_strict_json_with_null_for_missing_values(tmp_path):
    episodes = bench.run_benchmark(scenarios({}), parse_policies("zero", []), progress=False)
    assert np.isnan(episodes[0]["metrics"]["time_to_success"])  # never parked: no time to success
    bench.write_outputs(tmp_path, "mine", 0, episodes, scenarios({}), plots=False)
    results = strict_load(tmp_path / "results.json")
    assert results["episodes"][0]["metrics"]["time_to_success"] is None
    assert results["aggregates"]["parking"]["zero"]["time_to_success"]["mean"] is None
    with pytest.raises(ValueError, match=r"results.json' exists; pass overwrite=True"):
        bench.write_outputs(tmp_path, "mine", 0, episodes, scenarios({}), plots=False)
