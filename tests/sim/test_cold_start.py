"""A fresh process: what importing cfr-gym and making an environment loads, and the compile notice."""

import io
import os
import subprocess
import sys
from pathlib import Path

from numba.core import event

from cfr_gym.sim.compile_notice import COMPILE_NOTICE, CompileNotice, is_cached_cfr_gym_kernel

ROOT = Path(__file__).resolve().parents[2]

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


def run_python(code: str, cwd: Path, **env: str) -> subprocess.CompletedProcess[str]:
    """``python -c code`` in ``cwd`` with this checkout first on the path (and ``env`` added)."""
    path = os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))
    environment = {**os.environ, **env, "PYTHONPATH": path}
    done = subprocess.run([sys.executable, "-c", code], cwd=cwd, env=environment, capture_output=True, text=True,
                          timeout=600)  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    return done


def loaded_after(code: str, cwd: Path) -> set[str]:
    """The names of HEAVY_MODULES in ``sys.modules`` after ``code`` runs in a fresh interpreter."""
    probe = f"{code}\nimport sys\nprint(' '.join(n for n in {HEAVY_MODULES!r} if n in sys.modules))"
    return set(run_python(probe, cwd).stdout.split())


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


def test_a_cold_kernel_cache_is_announced_at_the_first_kernel_compile_once_and_a_warm_one_not(tmp_path):
    # deflection_for_curvature is a small cached kernel: a cheap cold compile to watch
    cache = tmp_path / "numba_cache"
    cache.mkdir()
    compile_one = "import cfr_gym.sim.kernels as k\nk.deflection_for_curvature(1.0, 0.5)"
    cold = run_python(compile_one, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert cold.stderr.splitlines().count(COMPILE_NOTICE) == 1
    assert any(cache.rglob("*.deflection_for_curvature-*.nbi"))  # cached now
    warm = run_python(compile_one, tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert COMPILE_NOTICE not in warm.stderr


def test_importing_the_kernels_on_a_cold_cache_says_nothing(tmp_path):
    # the import compiles only each module's source probe, silenced: a command failing its argument
    # checks right after the import keeps its one-line error
    cache = tmp_path / "numba_cache"
    cache.mkdir()
    cold = run_python("import cfr_gym.sim.kernels, cfr_gym.envs", tmp_path, NUMBA_CACHE_DIR=str(cache))
    assert any(cache.rglob("*._compiled_sources-*.nbi"))  # the probes did compile
    assert COMPILE_NOTICE not in cold.stderr


def test_a_usage_error_on_a_cold_cache_is_still_one_line(tmp_path):
    cache = tmp_path / "numba_cache"
    cache.mkdir()
    code = "from cfr_gym.cli import main\nraise SystemExit(main(['benchmark', '--suite', 'nope', '--no-plots']))"
    path = os.pathsep.join(filter(None, (str(ROOT), os.environ.get("PYTHONPATH"))))
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": path})  # fmt: skip
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["cfr-gym benchmark: error: unknown suite 'nope'; suites: "
                                                "['quick', 'standard', 'thesis', 'trajectory']"]  # fmt: skip


def compile_event(dispatcher):
    return event.Event("numba:compile", event.EventStatus.START, data={"dispatcher": dispatcher})


def test_the_notice_is_one_line_for_many_compiles_and_none_for_other_code():
    import numba as nb

    from cfr_gym.sim import kernels

    log = io.StringIO()
    notice = CompileNotice(log)
    notice.on_start(compile_event(nb.njit(cache=False)(lambda x: x + 1)))  # not cfr-gym's
    assert log.getvalue() == ""
    notice.on_start(compile_event(kernels.advance_serial))
    notice.on_start(compile_event(kernels.advance_parallel))
    assert log.getvalue() == COMPILE_NOTICE + "\n"


def test_only_cached_cfr_gym_functions_count_as_kernels():
    import numba as nb

    from cfr_gym.sim import kernels

    assert is_cached_cfr_gym_kernel(kernels.advance_serial)
    assert not is_cached_cfr_gym_kernel(nb.njit(cache=True)(lambda x: x))  # defined here, not in cfr_gym
    assert not is_cached_cfr_gym_kernel(None)
