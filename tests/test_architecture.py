"""The layers import one way, and compiled physics never runs stale (see docs/architecture.md)."""

from __future__ import annotations

import ast
import os
import runpy
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: what each part of the package may import from cfr_gym (itself included); imports in functions count too
ALLOWED = {
    # the registry and each task's spec: nothing but each other, so every layer may read them
    "cfr_gym.tasks": {"cfr_gym.tasks"},
    "cfr_gym.model": {"cfr_gym.model"},
    "cfr_gym.sim": {"cfr_gym.model", "cfr_gym.sim"},
    "cfr_gym.paths": {"cfr_gym.model", "cfr_gym.paths"},
    "cfr_gym.envs": {"cfr_gym.model", "cfr_gym.sim", "cfr_gym.paths", "cfr_gym.envs", "cfr_gym.tasks"},
    # policies see what any agent sees: no simulator
    "cfr_gym.baselines": {"cfr_gym.model", "cfr_gym.paths", "cfr_gym.envs", "cfr_gym.baselines", "cfr_gym.tasks"},
    "cfr_gym.evaluation": {
        "cfr_gym.model",
        "cfr_gym.paths",
        "cfr_gym.envs",
        "cfr_gym.baselines",
        "cfr_gym.evaluation",
        "cfr_gym.tasks",
        "cfr_gym",  # the version, for results.json
    },
    "cfr_gym.agents": {
        "cfr_gym.model",
        "cfr_gym.paths",
        "cfr_gym.envs",
        "cfr_gym.baselines",
        "cfr_gym.evaluation",
        "cfr_gym.tasks",
        "cfr_gym.agents",
        "cfr_gym",
    },
}
#: the command-line layer on top may import anything
TOP = ("cfr_gym.cli", "cfr_gym.commands", "cfr_gym.soak", "cfr_gym.speed", "cfr_gym.manoeuvre", "cfr_gym.__init__")
#: a task folder spans the layers: each of its modules sits in the layer its name says
TASK_MODULE_LAYERS = {
    "references": "cfr_gym.paths",  # geometry of the task's references: model maths only
    "env": "cfr_gym.envs",
    "policies": "cfr_gym.baselines",
    "metrics": "cfr_gym.evaluation",
    "scenarios": "cfr_gym.evaluation",
}


def _modules() -> dict[str, Path]:
    """Every module of the package by dotted name (baselines/ and agents/ are cfr_gym.baselines, cfr_gym.agents)."""
    out: dict[str, Path] = {}
    for folder, package in ((ROOT / "cfr_gym", "cfr_gym"), (ROOT / "baselines", "cfr_gym.baselines"),
                            (ROOT / "agents", "cfr_gym.agents")):  # fmt: skip
        for file in folder.rglob("*.py"):
            parts = file.relative_to(folder).with_suffix("").parts
            out[".".join((package, *parts))] = file
    return out


def _cfr_imports(file: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(file.read_text())):
        names = [a.name for a in node.names] if isinstance(node, ast.Import) else []
        if isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [node.module]
        found.update(n for n in names if n == "cfr_gym" or n.startswith("cfr_gym."))
    return found


def _part(module: str) -> str | None:
    pieces = module.split(".")
    if len(pieces) == 4 and pieces[:2] == ["cfr_gym", "tasks"] and pieces[3] != "__init__":
        return TASK_MODULE_LAYERS.get(pieces[3])
    for part in sorted(ALLOWED, key=len, reverse=True):
        if module == part or module.startswith(part + "."):
            return part
    return None


def test_every_module_belongs_to_a_layer():
    unplaced = [m for m in _modules() if _part(m) is None and not m.startswith(TOP)]
    assert unplaced == []


def test_no_layer_imports_a_higher_one():
    wrong = []
    for module, file in _modules().items():
        part = _part(module)
        if part is None:
            continue
        for imported in _cfr_imports(file):
            target = _part(imported) or imported
            if target not in ALLOWED[part]:
                wrong.append(f"{module} imports {imported}")
    assert wrong == []


def test_the_bare_names_baselines_and_agents_are_not_ours(tmp_path):
    # installed, cfr-gym claims only cfr_gym (OpenAI's baselines or an old "agents" may sit beside it);
    # asked from outside the checkout, as a user's script is
    code = (
        "import importlib.util, cfr_gym.baselines, cfr_gym.agents; "
        "print(importlib.util.find_spec('baselines'), importlib.util.find_spec('agents'), cfr_gym.baselines.__file__)"
    )
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, check=True)
    bare_baselines, bare_agents, ours = done.stdout.split()
    assert (bare_baselines, bare_agents) == ("None", "None")
    assert Path(ours).parent.name == "baselines"


def test_the_wheel_lists_every_package_of_the_tree_and_every_importable_data_folder():
    # setup.py computes the list; run as a file (not as __main__) it defines package_list() without building
    listed = set(runpy.run_path(str(ROOT / "setup.py"))["package_list"]())
    code = {m.removesuffix(".__init__") for m in _modules() if m.endswith("__init__")}
    data = {
        ".".join(("cfr_gym.agents", *folder.relative_to(ROOT / "agents").parts))
        for top in ("hyperparams", "shipped")
        for folder in (ROOT / "agents" / top, *(ROOT / "agents" / top).rglob("*"))
        if folder.is_dir()
        and all(part.isidentifier() for part in folder.relative_to(ROOT / "agents").parts)
        and "__pycache__" not in folder.parts
    }
    assert "cfr_gym.agents.shipped.ppo_parking.seed_0" in data  # a shipped policy folder is a data package
    assert listed == code | data


PROBE = textwrap.dedent(
    """
    import warnings
    import numpy as np
    import gymnasium as gym
    from cfr_gym.sim import CFRSimulator
    import cfr_gym

    warnings.simplefilter("always")
    sim = CFRSimulator(1)
    sim.reset()
    sim.command_motion(np.array([0.2]), np.array([1.0]))
    sim.advance(300)
    env = gym.make("CFRParking-v1")
    env.reset(seed=0)
    for _ in range(10):
        obs, *_ = env.step(np.array([0.5, 0.5]))
    sim_env = env.unwrapped._batch.sim
    print(sim.measured_speed[0], sim.measured_curvature[0], obs[4], sim_env.measured_speed[0])
    """
)


def test_editing_the_state_layout_recompiles_the_cached_kernels(tmp_path):
    """Swap two state columns in a copy of the package: the cached kernels must notice and follow."""
    copy = tmp_path / "cfr_gym"
    shutil.copytree(ROOT / "cfr_gym", copy, ignore=shutil.ignore_patterns("__pycache__"))
    env = {**os.environ, "PYTHONPATH": str(tmp_path), "PYTHONWARNINGS": "default"}

    def run() -> tuple[list[float], str]:
        done = subprocess.run([sys.executable, "-c", PROBE], cwd=tmp_path, env=env, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert str(copy) in subprocess.run(
            [sys.executable, "-c", "import cfr_gym; print(cfr_gym.__file__)"], cwd=tmp_path, env=env,
            capture_output=True, text=True,
        ).stdout  # fmt: skip
        return [float(v) for v in done.stdout.split()], done.stderr

    before, first_err = run()  # compiles and caches
    assert "StaleKernelWarning" not in first_err
    layout = copy / "sim" / "layout.py"
    text = layout.read_text()
    assert "MEASURED_U = 53" in text and "MEASURED_C = 54" in text
    layout.write_text(text.replace("MEASURED_U = 53", "MEASURED_U = 54").replace("MEASURED_C = 54", "MEASURED_C = 53"))
    after, second_err = run()  # the cache is stale: it must be discarded, loudly
    assert "StaleKernelWarning" in second_err
    assert after == pytest.approx(before, abs=0.0)  # the same physics, read from the swapped columns
    assert after[2] == pytest.approx(after[3], rel=1e-6)  # the task kernel reads what the simulator wrote
    again, third_err = run()  # recompiled code was cached: no more warnings
    assert "StaleKernelWarning" not in third_err
    assert again == after
