"""mkdocs hook: the API reference reads the package laid out as it installs.

The repository keeps ``baselines/`` and ``agents/`` beside ``cfr_gym/``; they install as
``cfr_gym.baselines`` and ``cfr_gym.agents`` (``[tool.setuptools.package-dir]``). mkdocstrings reads
sources from folders without importing them and cannot follow that mapping, so before the build this
hook copies the package's Python files into a temporary folder in the installed layout and points
mkdocstrings' Python handler there (``paths``). Named in mkdocs.yml under ``hooks``.
"""

from __future__ import annotations

import atexit
import shutil
import tempfile
from pathlib import Path
from typing import Any

from mkdocs.plugins import event_priority

ROOT = Path(__file__).resolve().parent.parent

#: source folder -> where it sits in the installed package
LAYOUT: dict[str, str] = {"cfr_gym": "cfr_gym", "baselines": "cfr_gym/baselines", "agents": "cfr_gym/agents"}


def lay_out_package(destination: Path) -> None:
    """Copy every ``.py`` file of the package into ``destination`` in the installed layout."""
    for source, installed in LAYOUT.items():
        for file in (ROOT / source).rglob("*.py"):
            target = destination / installed / file.relative_to(ROOT / source)
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(file, target)


@event_priority(100)  # before mkdocstrings' own on_config, which may create the handler
def on_config(config: Any, **_: Any) -> Any:
    """Lay the package out in a temporary folder and make it mkdocstrings' search path."""
    folder = Path(tempfile.mkdtemp(prefix="cfr_gym_api_"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    lay_out_package(folder)
    # the Python handler is created from this dict, when mkdocstrings first needs it
    handlers = config.plugins["mkdocstrings"].config.handlers
    handlers.setdefault("python", {})["paths"] = [str(folder)]
    return config
