"""mypy over the package in its installed layout: ``python tools/typecheck.py [mypy options]``.

The repository keeps ``baselines/`` and ``agents/`` beside ``cfr_gym/``; they install as
``cfr_gym.baselines`` and ``cfr_gym.agents`` (``[tool.setuptools.package-dir]`` in pyproject.toml).
mypy names a file's module after its folders (``baselines/base.py`` would be ``baselines.base``) and
cannot follow the editable install's import hook, so plain ``mypy`` finds no ``cfr_gym.baselines``.
This runner takes mypy's own options (``[tool.mypy]`` in pyproject.toml, the files to check included),
renames each source after where it installs, and checks them in one build: errors name the files in the
repository (``baselines/base.py:12: error: ...``). It checks the whole package, as the modules of
``baselines/`` and ``agents/`` resolve each other only as sources of the same build. It is what
``make typecheck``, pre-commit and ``.ci/run`` run. Exit status as mypy's: 0 clean, 1 type errors, 2 a
blocking error.
"""

from __future__ import annotations

import os
import sys
import tomllib
from pathlib import Path

from mypy import build
from mypy.errors import CompileError
from mypy.fscache import FileSystemCache
from mypy.main import process_options
from mypy.modulefinder import BuildSource

ROOT = Path(__file__).resolve().parent.parent


def layout() -> dict[Path, str]:
    """Each source folder of the package -> the package it installs as."""
    with (ROOT / "pyproject.toml").open("rb") as file:
        package_dir: dict[str, str] = tomllib.load(file)["tool"]["setuptools"]["package-dir"]
    return {ROOT / "cfr_gym": "cfr_gym", **{ROOT / folder: package for package, folder in package_dir.items()}}


def installed_name(path: Path, folders: dict[Path, str]) -> str | None:
    """The module name ``path`` has once installed, or None for a file outside the package's folders."""
    path = path.resolve()
    for folder, package in folders.items():
        if path.is_relative_to(folder):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts and parts[-1] == "__init__":
                parts = parts[:-1]
            return ".".join((package, *parts))
    return None


def installed_layout(sources: list[BuildSource]) -> list[BuildSource]:
    """``sources`` with each file of the package renamed after its installed module."""
    folders = layout()
    renamed = []
    for source in sources:
        module = installed_name(Path(source.path), folders) if source.path is not None else None
        if module is not None:
            source = BuildSource(source.path, module, source.text, base_dir=str(ROOT))
        renamed.append(source)
    return renamed


def main(args: list[str]) -> int:
    """Run mypy with ``args`` (mypy's command line) on the installed layout; return its exit status."""
    os.chdir(ROOT)  # pyproject.toml's [tool.mypy] is found there, and errors name paths relative to it
    fscache = FileSystemCache()
    sources, options = process_options(args, fscache=fscache)
    try:
        result = build.build(installed_layout(sources), options, fscache=fscache)
    except CompileError as error:  # a blocking error (a syntax error, a module found twice)
        print("\n".join(error.messages), file=sys.stderr)
        return 2
    for message in result.errors:
        print(message)
    errors = [message for message in result.errors if ": error:" in message]
    checked = len(sources)
    if errors:
        files = len({message.split(":", 1)[0] for message in errors})
        print(
            f"Found {len(errors)} error{'s' * (len(errors) != 1)} in {files} file{'s' * (files != 1)} "
            f"(checked {checked} source files)"
        )
        return 1
    print(f"Success: no issues found in {checked} source files")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
