"""A user's mistake on the command line is one line naming the input and what is allowed, exit code 2."""

import json

import pytest

from cfr_gym.cli import main


@pytest.fixture(autouse=True)
def in_an_empty_folder(tmp_path, monkeypatch):
    """Each command runs in a folder of its own: its default outputs (``benchmark_out/``) never meet those
    that the README's main command leaves in the checkout."""
    monkeypatch.chdir(tmp_path)


def one_line_error(capsys, argv):
    """Run ``cfr-gym argv``: it must exit with 2 and write exactly one line to stderr; returns that line."""
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's own errors
        code = exc.code
    err = capsys.readouterr().err.strip()
    assert code == 2, err
    assert "\n" not in err and "Traceback" not in err, err
    return err


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["train", "--env", "CFRParking-v1", "--algo", "ppo", "--timesteps", "-5"], "--timesteps: must be >= 1"),
        (["soak", "--steps", "-1"], "--steps: must be >= 1, got -1"),
        (["render", "--max-seconds", "-2"], "--max-seconds: must be > 0.0"),
        (["render", "--every", "0"], "--every: must be >= 1, got 0"),
        (["benchmark", "--workers", "0"], "--workers: must be >= 1"),
        (["evaluate", "--policy", "zero", "--workers", "-3"], "--workers: must be >= 1"),
        (["manoeuvre", "--duration", "0"], "--duration: must be >= 1.0, got 0"),
        (["soak", "--steps", "many"], "--steps: must be an integer, got 'many'"),
        (["train", "--env", "CFRParking-v1", "--algo", "dqn"], "argument --algo: invalid choice"),
        (["render", "--seed", "-1"], "--seed: must be >= 0, got -1"),
        (["train", "--env", "CFRParking-v1", "--algo", "ppo", "--seed", "-2"], "--seed: must be >= 0, got -2"),
        (["soak", "--seed", "x"], "--seed: must be an integer, got 'x'"),
        (["render", "--out", "/nonexistent-folder/x.gif"], "--out '/nonexistent-folder/x.gif': the folder"),
        (["robustness", "--policies", "zero", "--task", "parking", "--out", "/"], "--out '/' is a folder"),
    ],
)
def test_out_of_range_arguments_are_refused_before_anything_runs(capsys, argv, expected):
    assert expected in one_line_error(capsys, argv)


def test_an_unknown_suite_names_the_suites(capsys):
    from cfr_gym.evaluation.scenarios import suite_names

    err = one_line_error(capsys, ["benchmark", "--suite", "nope", "--no-plots"])
    assert {"quick", "standard", "thesis"} <= set(suite_names())  # every task's parts, the built-in ones among them
    assert f"unknown suite 'nope'; suites: {sorted(suite_names())}" in err


def test_the_task_choices_and_the_suites_in_the_help_come_from_the_registry(capsys):
    from dataclasses import replace

    from cfr_gym.cli import build_parser
    from cfr_gym.tasks import TASKS, add_task, remove_task

    mine = replace(TASKS["parking"], name="mine", env_id="MineOnly-v1", goal_env_id=None,
                   suites=(("my_suite", "cfr_gym.tasks.parking.scenarios:quick_parking"),))  # fmt: skip
    add_task(mine)
    try:
        parser = build_parser()
        with pytest.raises(SystemExit):
            parser.parse_args(["benchmark", "--help"])
        assert "my_suite" in " ".join(capsys.readouterr().out.split())
        assert parser.parse_args(["robustness", "--policies", "zero", "--task", "mine"]).task == "mine"
    finally:
        remove_task("mine")
    err = one_line_error(capsys, ["robustness", "--policies", "zero", "--task", "mine"])
    assert "argument --task: invalid choice: 'mine'" in err


def test_a_bad_argument_is_named_before_the_output_folder_a_finished_run_left(tmp_path, capsys):
    # what a user who ran the README's main command first meets: benchmark_out/ holds that benchmark
    assert main(["benchmark", "--suite", "quick", "--policies", "zero", "--no-plots", "--no-progress"]) == 0
    capsys.readouterr()
    assert (tmp_path / "benchmark_out" / "results.json").is_file()
    err = one_line_error(capsys, ["benchmark", "--suite", "nope", "--no-plots"])
    assert "unknown suite 'nope'" in err
    err = one_line_error(capsys, ["benchmark", "--suite", "quick", "--policies", "zero", "--no-plots"])
    assert "already holds a benchmark" in err  # the folder's own check still holds once the arguments are good


def test_an_unknown_policy_names_the_known_ones(capsys):
    err = one_line_error(capsys, ["evaluate", "--policy", "nope", "--env", "CFRParking-v1"])
    assert "unknown policy 'nope'" in err and "indiveri" in err


def test_a_missing_file_is_named(capsys, tmp_path):
    err = one_line_error(capsys, ["benchmark", "--scenarios", str(tmp_path / "none.json"), "--no-plots"])
    assert "none.json' does not exist" in err
    err = one_line_error(capsys, ["evaluate", "--policy", f"mine={tmp_path / 'model.zip'}"])
    assert "policy 'mine': no model file at" in err


def test_a_bad_scenario_field_is_named(capsys, tmp_path):
    file = tmp_path / "s.json"
    file.write_text(json.dumps([{"name": "a", "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": None,
                                 "max_seconds": -1, "seed": 0}]))  # fmt: skip
    err = one_line_error(capsys, ["benchmark", "--scenarios", str(file), "--no-plots"])
    assert "field 'max_seconds' must be null or a number in (0, 3600] s, got -1" in err


def test_malformed_yaml_is_named(capsys, tmp_path):
    pytest.importorskip("yaml")
    bad = tmp_path / "bad.yml"
    bad.write_text("CFRParking-v1: [unclosed\n")
    err = one_line_error(capsys, ["benchmark", "--scenarios", str(bad), "--no-plots"])
    assert "bad.yml' is not valid YAML" in err
    pytest.importorskip("stable_baselines3")
    err = one_line_error(capsys, ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--config", str(bad)])
    assert "hyperparameter file" in err and "is not valid YAML" in err


def test_her_with_an_on_policy_algorithm_or_a_task_without_a_goal_form_is_refused(capsys):
    pytest.importorskip("stable_baselines3")
    err = one_line_error(capsys, ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--her"])
    assert "HER needs an off-policy algorithm: use --algo sac, td3 or tqc" in err
    err = one_line_error(capsys, ["train", "--env", "CFRPathFollow-v1", "--algo", "sac", "--her"])
    assert "--her needs a goal-conditioned env; CFRPathFollow-v1 has none" in err


def test_an_unknown_env_names_the_ids(capsys):
    err = one_line_error(capsys, ["evaluate", "--policy", "zero", "--env", "CFRNope-v0"])
    assert "unknown env id 'CFRNope-v0'" in err


def test_a_bug_still_shows_its_traceback(monkeypatch):
    import cfr_gym.manoeuvre

    def broken(**kwargs):
        raise KeyError("a bug")

    monkeypatch.setattr(cfr_gym.manoeuvre, "arc_manoeuvre", broken)
    with pytest.raises(KeyError, match="a bug"):
        main(["manoeuvre"])


def test_a_missing_optional_dependency_is_named_before_the_first_episode(capsys, monkeypatch):
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "matplotlib" else real(name, *a))
    err = one_line_error(capsys, ["benchmark", "--suite", "quick"])
    assert 'needs matplotlib, which is not installed: pip install "cfr-gym[render]" or run with --no-plots' in err
    assert capsys.readouterr().out == ""  # refused before any episode ran


def test_the_scale_out_commands_name_their_extra_when_it_is_missing(capsys, monkeypatch, tmp_path):
    import importlib.util

    real = importlib.util.find_spec
    absent = {"ray", "optuna", "rl_zoo3"}  # all three hidden, installed or not, so that the message is fixed
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name in absent else real(name, *a))
    err = one_line_error(capsys, ["benchmark", "--suite", "quick", "--no-plots", "--backend", "ray", "--out",
                                  str(tmp_path / "b")])  # fmt: skip
    assert 'benchmark --backend ray needs ray, which is not installed: pip install "cfr-gym[ray]"' in err
    err = one_line_error(capsys, ["train", "--env", "CFRParking-v1", "--algo", "ppo", "--seeds", "0-1", "--backend",
                                  "ray"])  # fmt: skip
    assert 'train --backend ray needs ray, which is not installed: pip install "cfr-gym[ray]"' in err
    err = one_line_error(capsys, ["sweep", "--env", "CFRParking-v1", "--algo", "ppo", "--trials", "1",
                                  "--timesteps", "10", "--out", str(tmp_path / "s")])  # fmt: skip
    assert 'sweep needs optuna, rl_zoo3, which are not installed: pip install "cfr-gym[sweep]"' in err


def test_no_plots_does_not_promise_plots(capsys, tmp_path):
    out_dir = tmp_path / "out"
    assert main(["benchmark", "--suite", "quick", "--policies", "zero", "--no-plots", "--workers", "1",
                 "--out", str(out_dir), "--no-progress"]) == 0  # fmt: skip
    assert capsys.readouterr().out.splitlines()[-1] == f"results.json, summary.md, episodes.jsonl in {out_dir}/"
    assert not list(out_dir.glob("*.png"))


def test_a_plain_policy_on_the_goal_conditioned_env_is_refused(capsys):
    err = one_line_error(capsys, ["evaluate", "--policy", "ppo_parking", "--env", "CFRParkingGoal-v1"])
    assert "policy 'ppo_parking' is plain: evaluate it with --env CFRParking-v1, not CFRParkingGoal-v1" in err
