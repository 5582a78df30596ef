"""A fresh process: what importing cfr-gym and making an environment loads."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

HEAVY_MODULES = (
    "scipy.signal",
    "matplotlib",
    "pygame",
    "torch",
    "stable_baselines3",
    "casadi",
    "ompl",
    "mujoco",
    "pandas",
)
"""Modules that only rendering, training, plotting, the planners or the MuJoCo engine need."""


def loaded_after(code: str, cwd: Path) -> set[str]:
    """The names of HEAVY_MODULES in ``sys.modules`` after ``code`` runs in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(n for n in {HEAVY_MODULES!r} if n in sys.modules))"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))}
    done = subprocess.run([sys.executable, "-c", probe], cwd=cwd, env=env, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    return set(done.stdout.split())


def test_making_each_env_loads_none_of_the_heavy_modules(tmp_path):
    code = (
        "import cfr_gym, gymnasium as gym\n"
        "for name in ('CFRParking-v1', 'CFRParkingGoal-v1', 'CFRPathFollow-v1'):\n"
        "    env = gym.make(name)\n"
        "    env.reset(seed=0)\n"
        "    env.step(env.action_space.sample())\n"
    )
    assert loaded_after(code, tmp_path) == set()


def test_the_probe_sees_a_heavy_module_once_it_is_imported(tmp_path):
    # the check above could pass by never seeing anything; scipy.signal is a dependency, so it is there
    assert loaded_after("import cfr_gym, scipy.signal", tmp_path) == {"scipy.signal"}
