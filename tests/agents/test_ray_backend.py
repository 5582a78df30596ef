"""The benchmark and multi-seed training on a local Ray (two CPUs): the same episodes as the local
backend, streamed to ``episodes.jsonl``, a lost worker's episode run again, Ctrl-C cancelling the rest."""

from __future__ import annotations

import importlib.util
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path

import gymnasium as gym
import pytest
import yaml

import cfr_gym.evaluation.benchmark as bench
from cfr_gym.agents.multi_seed import parse_seeds, train_seeds
from cfr_gym.cli import main
from cfr_gym.evaluation.policies import PolicySpec, parse_policies
from cfr_gym.evaluation.scenarios import scenario_from_dict, suite

ray = pytest.importorskip("ray", reason='the Ray backend needs ray (pip install "cfr-gym[ray]")')

TESTS = Path(__file__).resolve().parent
#: timing, not behaviour: the one field of an episode that differs between two runs of it
TIMING = ("wall_seconds",)


def without_timing(episodes: list[dict]) -> list[str]:
    """Each episode as JSON text without its timing: equal texts are equal floats bit for bit (``repr``
    round-trips a float), and NaN (a metric that does not apply) compares equal to NaN, as ``==`` would not."""
    return [json.dumps({k: v for k, v in e.items() if k not in TIMING}, sort_keys=True) for e in episodes]


def parking_start(name: str, max_seconds: float, seed: int, y: float = 0.5):
    """A parking scenario from (-1 m, ``y`` [m]) facing the goal's heading, ``max_seconds`` [s] long."""
    return scenario_from_dict({"name": name, "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, y, 0.0],
                               "max_seconds": max_seconds, "seed": seed})  # fmt: skip


@pytest.fixture(scope="module")
def local_ray():
    """Ray on this machine with two CPUs; its workers can import this test module (the dying policy)."""
    python_path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH")) if p)  # keep the caller's
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": python_path}})  # fmt: skip
    yield ray
    ray.shutdown()


def test_the_quick_suite_gives_the_same_results_json_episodes_on_ray_as_on_the_process_pool(local_ray, tmp_path):
    argv = ["benchmark", "--suite", "quick", "--no-plots", "--no-progress"]  # every default policy, as users run it
    assert main([*argv, "--workers", "2", "--out", str(tmp_path / "local")]) == 0
    assert main([*argv, "--backend", "ray", "--out", str(tmp_path / "ray")]) == 0
    local = json.loads((tmp_path / "local" / "results.json").read_text())
    on_ray = json.loads((tmp_path / "ray" / "results.json").read_text())
    # 2 parking scenarios x (indiveri, signed_polar_parking, zero, dubins_track and reeds_shepp_track where OMPL
    # is installed, and 3 seeds each of ppo_parking and ppo_parking_forward) + 2 path scenarios x (signed_polar,
    # zero, and 3 seeds of ppo_path); the other tasks' quick scenarios (their own policies and zero) are compared
    # below all the same
    peers = 2 if importlib.util.find_spec("ompl") is not None else 0
    ran = [e["task"] for e in local["episodes"]]
    assert (ran.count("parking"), ran.count("path")) == (2 * (3 + peers + 3 + 3), 2 * (2 + 3))
    assert len(ran) == len((tmp_path / "local" / "episodes.jsonl").read_text().splitlines())
    assert without_timing(on_ray["episodes"]) == without_timing(local["episodes"])  # every metric, bit for bit
    assert on_ray["aggregates"] == local["aggregates"] and on_ray["complete"] is True
    # streamed as they finished: one line per episode in episodes.jsonl, which --resume reads back
    lines = (tmp_path / "ray" / "episodes.jsonl").read_text().splitlines()
    assert sorted(json.loads(line)["scenario"] + json.loads(line)["policy"] for line in lines) == sorted(
        e["scenario"] + e["policy"] for e in local["episodes"]
    )


def test_a_resumed_run_on_ray_runs_only_the_missing_episodes(local_ray, tmp_path):
    runs = [parking_start(f"p{i}", max_seconds=3, seed=i, y=0.5 + 0.1 * i) for i in range(4)]
    policies = parse_policies("zero", [])
    with bench.ResultsFolder(tmp_path) as first:
        everything = bench.run_benchmark(runs, policies, progress=False, on_episode=first.append, on_plan=first.start)
    lines = (tmp_path / "episodes.jsonl").read_text().splitlines()
    (tmp_path / "episodes.jsonl").write_text("\n".join(lines[:2]) + "\n")  # as if stopped after two
    resumed = bench.ResultsFolder(tmp_path, resume=True)
    ran = []
    episodes = bench.run_benchmark(runs, policies, progress=False, finished=resumed.finished, backend="ray",
                                   on_episode=lambda job, episode: ran.append(job.scenario.name),
                                   on_plan=resumed.start)  # fmt: skip
    kept = {json.loads(line)["scenario"] for line in lines[:2]}
    assert sorted(ran) == sorted({"p0", "p1", "p2", "p3"} - kept)
    assert without_timing(episodes) == without_timing(everything)


@dataclass(frozen=True)
class DiesOnceInAWorker(PolicySpec):
    """The zero policy, whose first build in a Ray worker kills that worker's process (as a lost machine would)."""

    marker: str = ""
    driver_pid: int = 0

    def build(self, env):
        if os.getpid() != self.driver_pid and not Path(self.marker).exists():
            Path(self.marker).write_text(str(os.getpid()))
            os._exit(1)
        return super().build(env)


def test_an_episode_whose_worker_dies_runs_again_and_none_is_lost(local_ray, tmp_path):
    marker = tmp_path / "died"
    dying = DiesOnceInAWorker("zero", "baseline", "zero", ("parking",), marker=str(marker), driver_pid=os.getpid())
    runs = [parking_start(f"p{i}", max_seconds=2, seed=i) for i in range(3)]
    episodes = bench.run_benchmark(runs, [dying], progress=False, backend="ray")
    assert marker.is_file() and int(marker.read_text()) != os.getpid()  # a worker did die
    assert [e["scenario"] for e in episodes] == ["p0", "p1", "p2"]
    local = bench.run_benchmark(runs, parse_policies("zero", []), progress=False)
    assert without_timing(episodes) == without_timing(local)


def test_ctrl_c_keeps_the_finished_episodes_and_cancels_the_outstanding_tasks(local_ray):
    runs = [parking_start(f"p{i}", max_seconds=20, seed=i) for i in range(30)]
    finished = []

    def ctrl_c_after_two(job, episode):
        finished.append(episode)
        if len(finished) == 2:
            raise KeyboardInterrupt  # what Python raises in the main process on Ctrl-C

    with pytest.raises(bench.BenchmarkInterrupted) as stop:
        bench.run_benchmark(runs, parse_policies("indiveri", []), progress=False, backend="ray",
                            on_episode=ctrl_c_after_two)  # fmt: skip
    assert len(stop.value.episodes) == 2 and stop.value.planned == 30
    deadline = time.monotonic() + 30  # the cancelled tasks give their CPUs back: nothing keeps running
    while ray.available_resources().get("CPU", 0) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert ray.available_resources().get("CPU", 0) == 2


def test_a_task_registered_here_runs_on_the_ray_workers_too(local_ray):
    from dataclasses import replace

    from cfr_gym.envs.registration import register_task
    from cfr_gym.tasks import TASKS, remove_task

    spec = register_task(replace(TASKS["path"], name="mine_on_ray", env_id="CFRMineOnRay-v1", suites=()))
    try:
        runs = [scenario_from_dict({"name": f"m{i}", "env": spec.env_id, "env_kwargs": {"path": "line"},
                                    "start_pose": None, "max_seconds": 2, "seed": i}) for i in range(2)]  # fmt: skip
        zero = [PolicySpec("zero", "baseline", "zero", (spec.name,))]
        on_ray = bench.run_benchmark(runs, zero, progress=False, backend="ray")
        assert [e["task"] for e in on_ray] == [spec.name] * 2
        assert without_timing(on_ray) == without_timing(bench.run_benchmark(runs, zero, progress=False))
    finally:
        remove_task(spec.name)
        gym.registry.pop(spec.env_id, None)


def test_address_without_the_ray_backend_is_refused(tmp_path, capsys):
    argv = ["benchmark", "--suite", "quick", "--address", "auto", "--out", str(tmp_path), "--no-progress"]
    assert main(argv) == 2
    assert "--address 'auto' joins a Ray cluster: it needs --backend ray" in capsys.readouterr().err
    with pytest.raises(ValueError, match="backend must be one of"):
        bench.run_benchmark(suite("quick"), parse_policies("zero", []), backend="dask")


# ---------------------------------------------------------------- several seeds
def test_seeds_are_read_as_ranges_and_lists():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,2,5") == [0, 2, 5]
    assert parse_seeds("0-2, 7") == [0, 1, 2, 7]
    for text, message in (("4-0", "runs backwards"), ("1,1", "seed 1 is given twice"), ("-1", "is not a seed"),
                          ("a", "is not a seed"), ("", "is not a seed")):  # fmt: skip
        with pytest.raises(ValueError, match=message):
            parse_seeds(text)


TINY_PPO = {"n_envs": 4, "n_timesteps": 2000, "policy": "MlpPolicy", "normalize": True, "n_steps": 256,
            "batch_size": 256, "n_epochs": 1, "policy_kwargs": "dict(net_arch=[16, 16])"}  # fmt: skip


def test_two_seeds_train_through_ray_each_in_its_own_run_folder(local_ray, tmp_path):
    config = tmp_path / "tiny.yml"
    config.write_text(yaml.safe_dump({"CFRParking-v1": TINY_PPO}))
    runs = train_seeds("CFRParking-v1", "ppo", [0, 1], backend="ray", timesteps=2000, config_file=config,
                       out_dir=tmp_path / "runs", eval_every=1000, eval_episodes=2)  # fmt: skip
    assert sorted(p.name for p in runs.values()) == ["CFRParking-v1_ppo_1", "CFRParking-v1_ppo_2"]
    for seed, run in runs.items():
        resolved = yaml.safe_load((run / "config.yml").read_text())
        assert resolved["seed"] == seed and resolved["n_timesteps"] == 2000
        assert (run / "model.zip").is_file() and (run / "policy" / "manifest.json").is_file()
    weights = [(run / "policy" / "policy.npz").read_bytes() for run in runs.values()]
    assert weights[0] != weights[1]  # two seeds, two different policies


def test_several_seeds_on_the_command_line_run_one_after_another_without_ray(tmp_path, capsys, monkeypatch):
    import cfr_gym.agents.multi_seed as multi_seed

    trained = []
    monkeypatch.setattr(multi_seed, "_train_one", lambda env, algo, seed, kwargs: trained.append(seed) or f"r{seed}")
    assert main(["train", "--env", "CFRParking-v1", "--algo", "ppo", "--seeds", "0,2,5", "--out", str(tmp_path)]) == 0
    assert trained == [0, 2, 5]
    assert capsys.readouterr().out.splitlines() == ["seed 0: run folder r0", "seed 2: run folder r2",
                                                    "seed 5: run folder r5"]  # fmt: skip
    assert main(["train", "--env", "CFRParking-v1", "--algo", "ppo", "--backend", "ray"]) == 2
    assert "give them with --seeds" in capsys.readouterr().err
    assert main(["train", "--env", "CFRParking-v1", "--algo", "ppo", "--seeds", "0-1", "--address", "auto"]) == 2
    assert "--address 'auto' joins a Ray cluster: it needs --backend ray" in capsys.readouterr().err
    assert main(["train", "--env", "CFRParking-v1", "--algo", "ppo", "--seeds", "2-1"]) == 2
    assert "the range '2-1' runs backwards" in capsys.readouterr().err


def test_a_policy_to_start_from_reaches_every_seeds_run_and_a_plain_run_passes_none(monkeypatch, tmp_path):
    import cfr_gym.agents.multi_seed as multi_seed

    calls = []
    monkeypatch.setattr(multi_seed, "_train_one", lambda env, algo, seed, kwargs: calls.append(kwargs) or f"r{seed}")
    train_seeds("CFRParking-v1", "ppo", [0, 1], init_from=tmp_path / "shipped", out_dir="runs")
    assert calls == [{"out_dir": "runs", "init_from": str(tmp_path / "shipped")}] * 2
    calls.clear()
    train_seeds("CFRParking-v1", "ppo", [3], out_dir="runs")
    assert calls == [{"out_dir": "runs"}]  # the plain call train() has always taken
