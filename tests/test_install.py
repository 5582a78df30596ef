"""cfr-gym as users get it: the built wheel, installed outside the checkout, run from another directory.

The wheel is built once per session (``python -m build``). The installs reuse this environment's
dependencies (a ``.pth`` line adds its site-packages to the fresh venv, whose own ``.pth`` files, the
editable install's included, are not run), so nothing is downloaded but OpenAI's ``baselines``.
The slow tests run in CI (``.ci/run``); the default run checks the wheel's contents.
"""

import json
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

import cfr_gym
from cfr_gym.tasks import current_env_id

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = sorted(p.name for p in (ROOT / "agents" / "shipped").iterdir() if p.is_dir())


def policy_folders(name):
    """The policy folders of shipped agent ``name``, relative to agents/shipped: one per training seed of a family."""
    family = ROOT / "agents" / "shipped" / name / "family.json"
    if not family.exists():
        return [name]
    return [f"{name}/{sub}" for sub in json.loads(family.read_text())["seeds"].values()]


def run(command, cwd, timeout=600):
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    result = subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=env)
    assert result.returncode == 0, f"{command}\n{result.stdout[-3000:]}\n{result.stderr[-3000:]}"
    return result.stdout


@pytest.fixture(scope="session")
def wheel(tmp_path_factory):
    pytest.importorskip("build")
    out = tmp_path_factory.mktemp("dist")
    run([sys.executable, "-m", "build", "--wheel", "--outdir", str(out), str(ROOT)], cwd=out)
    (wheel_file,) = out.glob("cfr_gym-*.whl")
    return wheel_file


def installed_venv(wheel, folder):
    """A fresh venv outside the checkout with the wheel installed (--no-deps) and this env's dependencies."""
    run([sys.executable, "-m", "venv", "--without-pip", str(folder)], cwd=folder.parent)
    python = folder / "bin" / "python"
    purelib = run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"], cwd=folder)
    Path(purelib.strip(), "_cfr_gym_test_dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", str(wheel)], cwd=folder)
    return python


def test_the_wheel_holds_the_package_data_and_only_namespaced_packages(wheel):
    names = set(zipfile.ZipFile(wheel).namelist())
    assert wheel.name.startswith(f"cfr_gym-{cfr_gym.__version__}-")  # pyproject reads the package's version
    assert "cfr_gym/py.typed" in names
    for algo in ("ppo", "sac", "td3", "tqc"):
        assert f"cfr_gym/agents/hyperparams/{algo}.yml" in names
    for name in SHIPPED:
        assert f"cfr_gym/agents/shipped/{name}/MODEL_CARD.md" in names, name
        for folder in policy_folders(name):
            manifest = json.loads((ROOT / "agents" / "shipped" / folder / "manifest.json").read_text())
            # the manifest keeps the id the policy was trained on; the zoo folder is named by this release's id
            env_id = current_env_id(manifest["env"])
            sb3 = f"sb3/ppo/{env_id}_1"
            for file in ("manifest.json", "policy.npz", "policy.onnx", f"{sb3}/{env_id}.zip",
                         f"{sb3}/{env_id}/vecnormalize.pkl"):  # fmt: skip
                assert f"cfr_gym/agents/shipped/{folder}/{file}" in names, f"{folder}/{file}"
    top_level = {n.split("/", 1)[0] for n in names if not n.split("/", 1)[0].endswith(".dist-info")}
    assert top_level == {"cfr_gym"}  # no bare baselines/ or agents/ to collide with other packages


@pytest.mark.slow
def test_the_installed_wheel_benchmarks_evaluates_and_trains_from_another_directory(wheel, tmp_path):
    python = installed_venv(wheel, tmp_path / "venv")
    work = tmp_path / "elsewhere"
    work.mkdir()
    where = run([str(python), "-c", "import cfr_gym, cfr_gym.agents; print(cfr_gym.__file__, cfr_gym.agents.__file__)"],
                cwd=work)  # fmt: skip
    assert all(path.startswith(str(tmp_path / "venv")) for path in where.split()), where
    # making an env from the wheel loads none of SciPy's heavy modules (cold starts stay quick)
    heavy = "('scipy.signal', 'scipy.optimize', 'matplotlib', 'torch')"
    probe = ("import sys, cfr_gym, gymnasium as gym; gym.make('CFRParking-v1').reset(seed=0); "
             f"print(sorted(m for m in {heavy} if m in sys.modules))")  # fmt: skip
    assert run([str(python), "-c", probe], cwd=work).strip().splitlines()[-1] == "[]"
    cli = str(tmp_path / "venv" / "bin" / "cfr-gym")
    table = run([cli, "benchmark", "--suite", "quick", "--no-progress", "--out", "bench"], cwd=work)
    for name in [*SHIPPED, "indiveri", "signed_polar", "zero"]:
        assert f"| {name} | " in table, name
    assert list((work / "bench").rglob("*.png"))
    table = run([cli, "evaluate", "--policy", "ppo_parking", "--env", "CFRParking-v1", "--suite", "quick"], cwd=work)
    assert "| ppo_parking | " in table
    for name in ("ppo_parking", "ppo_parking@1", "ppo_finetune.yml"):  # the package data by name, not by checkout path
        assert run([cli, "agents", "--path", name], cwd=work).startswith(str(tmp_path / "venv")), name
    out = run([cli, "train", "--env", "CFRParking-v1", "--algo", "ppo", "--timesteps", "2000", "--no-progress"],
              cwd=work)  # fmt: skip
    assert list((work / "runs").rglob("model.zip")) and list((work / "runs").rglob("policy/policy.npz")), out


@pytest.mark.slow
def test_openai_baselines_installed_beside_cfr_gym_does_not_replace_its_policies(wheel, tmp_path):
    python = installed_venv(wheel, tmp_path / "venv")
    run([sys.executable, "-m", "pip", "--python", str(python), "install", "--no-deps", "-q", "baselines==0.1.5"],
        cwd=tmp_path)  # fmt: skip
    work = tmp_path / "elsewhere"
    work.mkdir()
    probe = "import baselines, cfr_gym.baselines as ours; print(baselines.__file__); print(ours.__file__)"
    openai, ours = run([str(python), "-c", probe], cwd=work).split()
    assert "cfr_gym" not in openai and ours.endswith("cfr_gym/baselines/__init__.py")
    table = run([str(tmp_path / "venv" / "bin" / "cfr-gym"), "benchmark", "--suite", "quick", "--no-plots",
                 "--no-progress", "--out", "bench"], cwd=work)  # fmt: skip
    for name in [*SHIPPED, "indiveri", "signed_polar", "zero"]:
        assert f"| {name} | " in table, name
