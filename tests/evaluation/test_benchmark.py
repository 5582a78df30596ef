"""The benchmark: suites, scenario files, metrics, results.json, determinism, and telling policies apart."""

import io
import json
import math
import re
import subprocess
import sys

import numpy as np
import pytest

from cfr_gym.cli import main
from cfr_gym.evaluation import aggregate, load_scenarios, scenario_from_dict, suite
from cfr_gym.evaluation.benchmark import RESULTS_SCHEMA, Progress, format_elapsed, run_benchmark, write_outputs
from cfr_gym.evaluation.metrics import bootstrap_interval
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.scenarios import suite_names
from cfr_gym.tasks import TASKS

GOOD = {"name": "s", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0], "max_seconds": 30,
        "seed": 0}  # fmt: skip


def test_suites_are_fixed_and_sized_as_documented():
    thesis, standard, quick = suite("thesis"), suite("standard"), suite("quick")
    assert len(thesis) == 19 and sum(s.task == "parking" for s in thesis) == 16
    assert sum(s.task == "parking" for s in standard) == 50
    assert {s.env_kwargs["path"] for s in standard if s.task == "path"} == {"line", "sine", "circle", "random"}
    assert {s.env_kwargs["s_des"] for s in standard if s.task == "path"} == {0.05, 0.1, 0.2}
    assert [s.to_dict() for s in suite("standard")] == [s.to_dict() for s in standard]  # seeded, versioned
    assert 0 < len(quick) <= 5
    assert {"quick", "standard", "thesis"} <= set(suite_names())  # and whatever parts other tasks add
    with pytest.raises(ValueError, match=re.escape(f"unknown suite 'big'; suites: {sorted(suite_names())}")):
        suite("big")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"nmae": "x"}, r"unknown field\(s\) \['nmae'\]"),
        (
            {"env": "Parking"},
            re.escape(f"field 'env' must be one of {[task.env_id for task in TASKS.values()]}, got 'Parking'"),
        ),
        ({"start_pose": [1, 2]}, r"field 'start_pose' must be null or three finite numbers"),
        ({"max_seconds": -1}, r"field 'max_seconds' must be null or a number in \(0, 3600\] s"),
        ({"seed": 1.5}, r"field 'seed' must be an integer >= 0"),
        ({"env_kwargs": []}, r"field 'env_kwargs' must be an object"),
    ],
)
def test_a_bad_scenario_gets_an_error_naming_the_field(change, message):
    with pytest.raises(ValueError, match=message):
        scenario_from_dict({**GOOD, **change})


def test_a_missing_field_is_named(tmp_path):
    data = dict(GOOD)
    del data["max_seconds"]
    file = tmp_path / "s.json"
    file.write_text(json.dumps([data]))
    with pytest.raises(ValueError, match=r"scenario 0 \('s'\): missing field\(s\) \['max_seconds'\]"):
        load_scenarios(file)


def test_a_scenario_file_takes_waypoint_paths(tmp_path):
    path = {"type": "waypoints", "points": [[0, 0], [1, 0.2], [2, 0.0]]}
    data = [GOOD, {**GOOD, "name": "w", "env": "CFRPathFollow-v1", "env_kwargs": {"path": path}, "start_pose": None}]
    file = tmp_path / "s.json"
    file.write_text(json.dumps(data))
    scenarios = load_scenarios(file)
    assert [s.task for s in scenarios] == ["parking", "path"]
    episodes = run_benchmark(scenarios, parse_policies("zero,signed_polar", []), progress=False)
    assert {(e["scenario"], e["policy"]) for e in episodes} == {("s", "zero"), ("w", "zero"), ("w", "signed_polar")}
    with pytest.raises(ValueError, match="not valid JSON"):
        (tmp_path / "bad.json").write_text("[{")
        load_scenarios(tmp_path / "bad.json")


def test_unknown_policies_are_refused_with_the_known_ones():
    with pytest.raises(ValueError, match=r"unknown policy 'indiviri'; known: .*'indiveri'"):
        parse_policies("indiviri", [])
    with pytest.raises(ValueError, match=r"no model file at 'nowhere.zip'"):
        parse_policies("sac=nowhere.zip", [])


@pytest.fixture(scope="module")
def quick_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("bench")
    scenarios = suite("quick")
    policies = parse_policies("indiveri,signed_polar,zero", [])
    episodes = run_benchmark(scenarios, policies, workers=1, progress=False)
    write_outputs(out, "quick", 0, episodes, scenarios)
    return out, episodes


#: metrics every episode of a task has (the tasks of other suites: at least ``success``)
EPISODE_METRICS = {
    "parking": {"final_position_error", "time_to_success", "reversals", "time_above_friction", "time_ratio", "score"},
    "path": {"rms_cross_track", "cvar90_cross_track", "time_to_converge", "speed_tracking_error", "completion"},
    "trajectory": {"rms_position_error", "time_to_converge", "speed_tracking_error", "curvature_tracking_error"},
}


def test_results_json_follows_its_schema(quick_run):
    out, _ = quick_run
    results = json.loads((out / "results.json").read_text())
    assert results["schema"] == RESULTS_SCHEMA and results["suite"] == "quick" and results["seed"] == 0
    assert {"cfr_gym", "numpy", "gymnasium", "python"} <= set(results["versions"])
    assert len(results["scenarios"]) == len(suite("quick"))
    for episode in results["episodes"]:
        assert {"scenario", "task", "policy", "metrics", "steps"} <= set(episode)
        assert "success" in episode["metrics"]
        assert EPISODE_METRICS.get(episode["task"], {"success"}) <= set(episode["metrics"])
    for task in results["aggregates"].values():
        for metrics in task.values():
            assert {"mean", "std", "n", "ci_low", "ci_high"} <= set(metrics["success"])
    assert (out / "summary.md").read_text().startswith("# cfr-gym benchmark")
    assert (out / "metrics_parking.png").is_file() and any((out / "trajectories").glob("*.png"))


def test_the_benchmark_tells_policies_apart(quick_run):
    _, episodes = quick_run
    success = {}
    for e in episodes:
        success.setdefault(e["policy"], []).append(e["metrics"]["success"])
    assert np.mean(success["zero"]) == 0.0
    assert np.mean(success["indiveri"]) == 1.0 and np.mean(success["signed_polar"]) == 1.0


def test_a_rerun_gives_the_same_numbers(quick_run):
    _, episodes = quick_run
    again = run_benchmark(suite("quick"), parse_policies("indiveri,signed_polar,zero", []), workers=2, progress=False)
    strip = lambda es: [(e["scenario"], e["policy"], e["metrics"]) for e in es]  # noqa: E731
    assert json.dumps(strip(again), sort_keys=True) == json.dumps(strip(episodes), sort_keys=True)


def test_aggregates_and_bootstrap_know_simple_answers():
    rows = [{"x": 1.0}, {"x": 3.0}, {"x": math.nan}]
    agg = aggregate(rows)["x"]
    assert agg["mean"] == 2.0 and agg["std"] == 1.0 and agg["n"] == 2
    low, high = bootstrap_interval(np.full(20, 5.0))
    assert low == high == 5.0
    low, high = bootstrap_interval(np.random.default_rng(0).normal(0.0, 1.0, 400))
    assert low < 0.0 < high and high - low < 0.3


def test_cli_benchmark_prints_the_compact_table_and_keeps_every_metric_in_summary_md(tmp_path, capsys):
    assert main(["benchmark", "--suite", "quick", "--policies", "zero", "--out", str(tmp_path), "--workers", "1",
                 "--no-plots", "--no-progress"]) == 0  # fmt: skip
    out, err = capsys.readouterr()
    assert "episode " not in err and "benchmark: " not in err  # --no-progress: no lines either (stderr is no tty)
    parking = "| policy | class | success rate | final error [cm] | time / bound | above mu N [s] | score |"
    path = "| policy | completed | RMS cross-track [mm] | max [mm] | contact slide [mm] |"
    assert parking in out.splitlines() and path in out.splitlines()
    # the do-nothing policy never parks: no time to compare with the bound, a score of 0
    zero = "| zero | forward | 0.00 (0.00-0.00) | 300.00 (300.00-300.00) | - | 0.0 (0.0-0.0) | 0.00 (0.00-0.00) |"
    assert zero in out.splitlines()
    assert "`summary.md` in the results folder" in out
    full = (tmp_path / "summary.md").read_text()
    for task in TASKS.values():  # summary.md: every column of every task, with the episode counts
        assert "| episodes | " + " | ".join(c[1] for c in task.columns) + " |" in full, task.name
    assert "| zero | forward | 2 | 0.00 (0.00-0.00) |" in full
    assert "solve [ms]" in full and "solve [ms]" not in out
    assert (tmp_path / "results.json").is_file()


def test_the_printed_columns_are_columns_of_the_full_table():
    for task in TASKS.values():
        assert set(task.compact_columns) <= {c[0] for c in task.columns}, task.name
        assert "success" in task.compact_columns, task.name


def test_cli_render_writes_a_gif(tmp_path):
    gif = tmp_path / "episode.gif"
    assert main(["render", "--env", "CFRParking-v1", "--out", str(gif), "--max-seconds", "3", "--every", "10"]) == 0
    from PIL import Image

    with Image.open(gif) as image:
        assert image.n_frames >= 5 and image.size == (600, 600)


class FakeLog(io.StringIO):
    """A log file: not a terminal."""

    def isatty(self) -> bool:
        return False


class FakeTerminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_in_a_log_is_a_line_at_most_every_interval_and_for_the_last_episode():
    now = [0.0]
    log = FakeLog()
    progress = Progress(6, interval=10.0, stream=log, clock=lambda: now[0])
    for _ in range(6):
        now[0] += 4.0  # an episode every 4 s: lines at 4 s, then 16 s (12 s later), then the last at 24 s
        progress.update("zero", "park_0")
    assert log.getvalue().splitlines() == [
        "benchmark: 6 episodes to run",
        "episode 1/6 done (policy zero, scenario park_0), elapsed 4s",
        "episode 4/6 done (policy zero, scenario park_0), elapsed 16s",
        "episode 6/6 done (policy zero, scenario park_0), elapsed 24s",
    ]


def test_progress_in_a_log_writes_a_line_per_episode_when_episodes_are_slower_than_the_interval():
    now = [0.0]
    log = FakeLog()
    progress = Progress(3, interval=10.0, stream=log, clock=lambda: now[0])
    for _ in range(3):
        now[0] += 75.0
        progress.update("indiveri", "park_1")
    assert log.getvalue().splitlines()[1:] == [
        f"episode {k}/3 done (policy indiveri, scenario park_1), elapsed {t}" for k, t in
        [(1, "1m15s"), (2, "2m30s"), (3, "3m45s")]
    ]  # fmt: skip


def test_progress_on_a_terminal_is_the_bar_and_disabled_progress_is_silent():
    terminal = FakeTerminal()
    progress = Progress(2, stream=terminal, clock=lambda: 0.0)
    progress.update("zero", "park_0")
    progress.update("zero", "park_1")
    assert terminal.getvalue().startswith("\r[###############---------------] 1/2")
    assert terminal.getvalue().endswith("\n") and "episode" not in terminal.getvalue()
    for stream in (FakeLog(), FakeTerminal()):
        quiet = Progress(2, enabled=False, stream=stream)
        quiet.update("zero", "park_0")
        quiet.update("zero", "park_1")
        assert stream.getvalue() == ""


def test_progress_refuses_a_negative_interval():
    with pytest.raises(ValueError, match="Progress interval must be a finite number of seconds >= 0, got -1"):
        Progress(1, interval=-1.0)


@pytest.mark.parametrize(("seconds", "text"), [(0.4, "0s"), (59.9, "59s"), (90, "1m30s"), (3725, "1h02m05s")])
def test_elapsed_times_read_as_hours_minutes_seconds(seconds, text):
    assert format_elapsed(seconds) == text


def test_cli_benchmark_into_a_log_file_writes_progress_lines(tmp_path):
    log = tmp_path / "log"
    code = "import sys; from cfr_gym.cli import main; sys.exit(main(sys.argv[1:]))"
    command = [sys.executable, "-c", code, "benchmark", "--suite", "quick", "--policies", "zero", "--out",
               str(tmp_path / "out"), "--workers", "1", "--no-plots"]  # fmt: skip
    with log.open("w") as handle:  # cfr-gym benchmark > log 2>&1
        done = subprocess.run(command, stdout=handle, stderr=subprocess.STDOUT, timeout=900)
    text = log.read_text()
    assert done.returncode == 0, text[-3000:]
    lines = text.splitlines()
    total = int(lines[0].removeprefix("benchmark: ").removesuffix(" episodes to run"))
    progress = [line for line in lines if line.startswith("episode ")]
    assert progress[0].startswith(f"episode 1/{total} done (policy zero, scenario ")
    assert progress[-1].startswith(f"episode {total}/{total} done (policy zero, scenario ")
    assert all(", elapsed " in line for line in progress) and "\r" not in text


# ---------------------------------------------------------------- a task registered by a user
def steps_note_hook(scenario, env, policy_spec, policy):
    """A user task's episode hook: a 1 s time limit, a metric and an entry of its own."""
    from cfr_gym.evaluation.episode_hook import EpisodeHook

    class StepsNote(EpisodeHook):
        def metrics(self, record, metrics):
            assert "success" in metrics  # the task's own metrics come first
            return {"my_steps": float(record.steps)}

    return StepsNote(extra={"my_note": policy_spec.label}, time_limit_seconds=1.0)


@pytest.fixture
def user_task():
    """A task the package does not know, registered as a user would: the path task's env under another id."""
    from dataclasses import replace

    import gymnasium as gym

    from cfr_gym.envs.registration import register_envs
    from cfr_gym.tasks import add_task, remove_task

    spec = replace(TASKS["path"], name="mine", title="My task", env_id="CFRMyTask-v1", suites=(),
                   episode_hook=f"{__name__}:steps_note_hook", class_column=True, score_title=None,
                   pareto=(("max_traction_usage", "rms_cross_track", "peak traction", "RMS"),))  # fmt: skip
    add_task(spec)
    register_envs()
    try:
        yield spec
    finally:
        remove_task(spec.name)
        gym.registry.pop(spec.env_id, None)


def test_a_task_registered_by_a_user_runs_through_the_benchmark_its_hook_and_its_plots(user_task, tmp_path):
    from cfr_gym.evaluation.policies import PolicySpec
    from cfr_gym.evaluation.review_plots import plot_pareto

    line = {"env": user_task.env_id, "start_pose": None, "max_seconds": None, "seed": 0}
    runs = [scenario_from_dict({**line, "name": f"mine-{p}", "env_kwargs": {"path": p}}) for p in ("line", "circle")]
    assert [s.task for s in runs] == ["mine", "mine"]
    zero = [PolicySpec("zero", "baseline", "zero", ("mine",))]
    episodes = run_benchmark(runs, zero, workers=2, progress=False)  # the pool's workers register the task too
    here = run_benchmark(runs, zero, progress=False)  # in this process: the same episodes
    assert json.dumps([e["metrics"] for e in episodes]) == json.dumps([e["metrics"] for e in here])
    for episode in episodes:
        assert episode["task"] == "mine" and episode["my_note"] == "zero"  # the hook's extra, on the episode's line
        assert episode["metrics"]["my_steps"] == episode["steps"] <= 20  # the hook's 1 s limit at 20 Hz
    markdown = write_outputs(tmp_path, "mine", 0, episodes, runs, plots=False)
    assert "## My task" in markdown and "| policy | completed |" in markdown  # no class known: no class column
    assert plot_pareto(episodes, tmp_path) == [tmp_path / "pareto_mine.png"]
