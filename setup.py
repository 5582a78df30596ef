"""The package list of cfr-gym, computed from the tree; the rest of the configuration is in pyproject.toml.

``baselines/`` and ``agents/`` install as ``cfr_gym.baselines`` and ``cfr_gym.agents``
(``[tool.setuptools.package-dir]``). Every folder of the tree whose files the wheel ships, and whose name
can be imported, is a package of its own: the code packages and the data folders ``agents/hyperparams/``
and ``agents/shipped/...`` (namespace packages). setuptools installs a folder's files as data of a parent
package only when the folder's name cannot be imported (the rl-baselines3-zoo folders such as
``CFRParking-v1_1``); otherwise it warns that the folder "would be ignored" and that installing it as data is
deprecated. Computed here, a newly shipped agent needs no entry in pyproject.toml.
"""

from pathlib import Path

from setuptools import find_namespace_packages, find_packages, setup

ROOT = Path(__file__).resolve().parent


def _importable(name: str) -> bool:
    return all(part.isidentifier() for part in name.split("."))


def package_list() -> list[str]:
    """Every package the wheel installs, by dotted name, sorted."""
    code = find_packages(ROOT, include=["cfr_gym", "cfr_gym.*"])
    baselines = ["cfr_gym.baselines", *(f"cfr_gym.baselines.{p}" for p in find_packages(ROOT / "baselines"))]
    agents = ["cfr_gym.agents"] + [
        f"cfr_gym.agents.{p}"
        for p in find_namespace_packages(ROOT / "agents", exclude=["__pycache__", "*.__pycache__"])
        if _importable(p)
    ]
    return sorted({*code, *baselines, *agents})


# setuptools runs this file as __main__; tests import package_list() without running setup()
if __name__ == "__main__":
    setup(packages=package_list())
