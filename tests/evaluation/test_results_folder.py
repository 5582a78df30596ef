"""A results folder handed over cannot write or delete outside itself, nor pass forged or mismatched episodes.

And nothing is lost: ``--force`` deletes only once the arguments are checked, a half-written last
line is cut off (not appended onto) by ``--resume``, two benchmarks cannot write into one folder.
"""

import json
import re

import pytest

from cfr_gym.cli import main
from cfr_gym.evaluation import benchmark as bench

PARK = {"name": "p", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0], "max_seconds": 2,
        "seed": 0}  # fmt: skip


def scenario_file(tmp_path, count=3, name="s.json"):
    file = tmp_path / name
    file.write_text(json.dumps([{**PARK, "name": f"p{i}", "seed": i} for i in range(count)]))
    return file


def benchmark(out, scenarios, *extra, policies="zero"):
    return main(["benchmark", "--scenarios", str(scenarios), "--policies", policies, "--out", str(out), "--workers",
                 "1", "--no-progress", "--no-plots", *extra])  # fmt: skip


@pytest.fixture
def finished_run(tmp_path):
    """A finished benchmark of the zero policy on three scenarios, and its scenario file."""
    scenarios = scenario_file(tmp_path)
    out = tmp_path / "out"
    assert benchmark(out, scenarios) == 0
    return out, scenarios


def one_error_line(capsys):
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    return err


# ---------------------------------------------------------------- links
def test_resume_refuses_a_symlinked_results_json_and_leaves_its_target_alone(finished_run, tmp_path, capsys):
    out, scenarios = finished_run
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    (out / "results.json").unlink()
    (out / "results.json").symlink_to(victim)
    assert benchmark(out, scenarios, "--resume") == 2
    assert re.search(r"holds a symbolic link, .*results\.json: a benchmark never writes or deletes through one",
                     one_error_line(capsys))  # fmt: skip
    assert victim.read_text() == "precious"


def test_force_refuses_a_symlinked_sub_folder_and_deletes_nothing_through_it(finished_run, tmp_path, capsys):
    out, scenarios = finished_run
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "keep.png").write_bytes(b"png")
    (out / "trajectories").symlink_to(elsewhere, target_is_directory=True)
    assert benchmark(out, scenarios, "--force") == 2
    assert "holds a symbolic link" in one_error_line(capsys)
    assert (elsewhere / "keep.png").exists() and (out / "results.json").exists()


def test_a_link_inside_a_plot_folder_is_refused(finished_run, tmp_path, capsys):
    out, scenarios = finished_run
    (out / "bounds").mkdir()
    (out / "bounds" / "p0.png").symlink_to(tmp_path / "victim.png")
    assert benchmark(out, scenarios, "--force") == 2
    assert "bounds/p0.png" in one_error_line(capsys)


# ---------------------------------------------------------------- forged or mismatched episodes
def test_resume_refuses_an_edited_episode_line(finished_run, capsys):
    out, scenarios = finished_run
    lines = (out / "episodes.jsonl").read_text().splitlines()
    episode = json.loads(lines[1])
    episode["metrics"]["success"] = 1.0  # a forged success
    lines[1] = json.dumps(episode)
    (out / "episodes.jsonl").write_text("\n".join(lines[:2]) + "\n")
    assert benchmark(out, scenarios, "--resume") == 2
    assert re.search(r"line 2 of .*episodes\.jsonl was edited or corrupted", one_error_line(capsys))


def test_resume_refuses_another_label_set(finished_run, capsys):
    out, scenarios = finished_run
    assert benchmark(out, scenarios, "--resume", policies="zero,indiveri") == 2
    assert re.search(r"ran policies \['zero'\], this one \['indiveri', 'zero'\]", one_error_line(capsys))


def test_resume_refuses_another_scenario_set(finished_run, tmp_path, capsys):
    out, _ = finished_run
    fewer = scenario_file(tmp_path, count=2, name="fewer.json")
    assert benchmark(out, fewer, "--resume") == 2
    assert re.search(r"ran other scenarios \(3: \['p0', 'p1', 'p2'\]\) than this one \(2\)", one_error_line(capsys))


def test_resume_refuses_a_folder_without_the_description_of_its_run(finished_run, capsys):
    out, scenarios = finished_run
    (out / "run.json").unlink()
    assert benchmark(out, scenarios, "--resume") == 2
    assert "holds no run.json" in one_error_line(capsys)


def test_resume_refuses_episodes_of_another_model_file_under_the_same_label(tmp_path, capsys):
    pytest.importorskip("stable_baselines3")
    from stable_baselines3 import PPO

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    scenarios = scenario_file(tmp_path, count=2)
    venv = make_sb3_vec_env("CFRParking-v1", 1, seed=0)
    model_file = tmp_path / "model.zip"
    PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=0).save(model_file)
    out = tmp_path / "out"
    assert benchmark(out, scenarios, policies=f"mine={model_file}") == 0
    PPO("MlpPolicy", venv, n_steps=8, batch_size=8, device="cpu", seed=1).save(model_file)  # another model
    assert benchmark(out, scenarios, "--resume", policies=f"mine={model_file}") == 2
    assert re.search(r"the model file\(s\) of \['mine'\] differ from those of the earlier run", one_error_line(capsys))


def test_an_unchanged_resume_runs_nothing_again_and_gives_the_same_results(finished_run):
    out, scenarios = finished_run
    before = json.loads((out / "results.json").read_text())
    assert benchmark(out, scenarios, "--resume") == 0
    after = json.loads((out / "results.json").read_text())
    assert after["aggregates"] == before["aggregates"] and after["episodes_done"] == 3
    assert len((out / "episodes.jsonl").read_text().splitlines()) == 3  # nothing appended


# ---------------------------------------------------------------- nothing lost
def test_force_with_a_bad_argument_deletes_nothing(finished_run, capsys):
    out, scenarios = finished_run
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert benchmark(out, scenarios, "--force", policies="indiviri") == 2
    assert "unknown policy 'indiviri'" in one_error_line(capsys)
    assert benchmark(out, out / "missing.json", "--force") == 2
    assert {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()} == before


def test_resume_cuts_off_a_half_written_last_line_instead_of_appending_onto_it(finished_run):
    out, scenarios = finished_run
    lines = (out / "episodes.jsonl").read_text().splitlines()
    (out / "episodes.jsonl").write_text("\n".join(lines[:2]) + "\n" + lines[2][:50])  # as a kill -9 leaves it
    assert benchmark(out, scenarios, "--resume") == 0
    repaired = (out / "episodes.jsonl").read_text().splitlines()
    assert len(repaired) == 3 and all(json.loads(line)["digest"] for line in repaired)
    assert json.loads((out / "results.json").read_text())["episodes_done"] == 3


def test_a_second_benchmark_into_a_folder_in_use_is_refused(tmp_path, capsys):
    scenarios = scenario_file(tmp_path, count=1)
    out = tmp_path / "out"
    with bench.ResultsFolder(out) as running:
        running.start([])  # holds the folder as a running benchmark does
        assert benchmark(out, scenarios) == 2
        assert "another benchmark is writing into this folder" in one_error_line(capsys)
    assert benchmark(out, scenarios, "--force") == 0  # released when the first one ends


def test_a_full_disk_stops_the_run_keeping_what_was_written(tmp_path, monkeypatch, capsys):
    import errno

    scenarios = scenario_file(tmp_path, count=4)
    out = tmp_path / "out"
    real = bench.ResultsFolder.append
    written = []

    def fills_up_after_two(self, job, episode):
        if len(written) == 2:
            raise OSError(errno.ENOSPC, "No space left on device")
        written.append(job)
        real(self, job, episode)

    monkeypatch.setattr(bench.ResultsFolder, "append", fills_up_after_two)
    assert benchmark(out, scenarios) == 1
    err = one_error_line(capsys)
    assert re.search(r"stopped: cannot write .*episodes\.jsonl \(\[Errno 28\] No space left on device\): 2 of 4 "
                     r"episodes kept .*complete: false.*--resume", err)  # fmt: skip
    results = json.loads((out / "results.json").read_text())
    assert results["complete"] is False and results["episodes_done"] == 2
    monkeypatch.setattr(bench.ResultsFolder, "append", real)
    assert benchmark(out, scenarios, "--resume") == 0
    assert json.loads((out / "results.json").read_text())["episodes_done"] == 4
