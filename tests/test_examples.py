"""Each script in examples/ runs as a user runs it (a fresh process, another working directory) on a tiny
budget, exits 0 and reports a finite mean return; a script whose RL library is not installed is skipped."""

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
SHORT_EPISODES = ["--max-episode-steps", "30"]  # episodes end within the budget, so returns are reported

#: script -> (the modules it imports beyond cfr-gym, its tiny-budget arguments)
CASES = {
    "cleanrl_ppo.py": (
        ["torch"],
        ["--timesteps", "512", "--num-envs", "4", "--num-steps", "64", "--update-epochs", "2"],
    ),
    "sb3_her.py": (["stable_baselines3"], ["--timesteps", "200", "--learning-starts", "64", "--eval-episodes", "2"]),
    "sbx_ppo.py": (
        ["sbx", "stable_baselines3"],
        ["--timesteps", "256", "--n-envs", "4", "--n-steps", "64", "--eval-episodes", "2"],
    ),
    "torchrl_ppo.py": (
        ["torchrl", "tensordict"],
        ["--timesteps", "512", "--num-envs", "4", "--num-steps", "64", "--epochs", "2", "--minibatch-size", "128"],
    ),
    "skrl_ppo.py": (
        ["skrl", "torch"],
        ["--timesteps", "512", "--num-envs", "4", "--rollouts", "64", "--eval-episodes", "2"],
    ),
}


def test_every_example_script_has_a_case_here():
    assert sorted(p.name for p in EXAMPLES.glob("*.py")) == sorted(CASES)


@pytest.mark.parametrize("script", sorted(CASES))
def test_the_example_trains_on_a_tiny_budget_and_reports_a_finite_mean_return(script, tmp_path):
    modules, arguments = CASES[script]
    for module in modules:
        pytest.importorskip(module)
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *arguments, *SHORT_EPISODES],
                          cwd=tmp_path, capture_output=True, text=True, timeout=600)  # fmt: skip
    assert done.returncode == 0, f"{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
    (line,) = [line for line in done.stdout.splitlines() if line.startswith('{"example"')]
    result = json.loads(line)
    assert result["example"] == script.removesuffix(".py")
    assert result["episodes"] >= 1 and math.isfinite(result["mean_return"])


def test_an_example_refuses_a_budget_below_one_step_naming_it(tmp_path):
    pytest.importorskip("torch")
    done = subprocess.run([sys.executable, str(EXAMPLES / "cleanrl_ppo.py"), "--timesteps", "0"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=120)  # fmt: skip
    assert done.returncode == 2 and "--timesteps must be >= 1, got 0" in done.stderr
