"""One version: ``cfr_gym.__version__``, which pyproject.toml reads, ``cfr-gym --version`` and CITATION.cff agree."""

import re
import tomllib
from pathlib import Path

import pytest

import cfr_gym
from cfr_gym.cli import main

ROOT = Path(__file__).resolve().parent.parent


def _citation() -> dict:
    yaml = pytest.importorskip("yaml")
    return yaml.safe_load((ROOT / "CITATION.cff").read_text())


def test_pyproject_takes_the_version_from_the_package():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "version" not in project["project"] and "version" in project["project"]["dynamic"]
    assert project["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "cfr_gym.__version__"}


def test_cfr_gym_version_prints_the_package_version(capsys):
    with pytest.raises(SystemExit) as done:
        main(["--version"])
    assert done.value.code == 0
    assert capsys.readouterr().out.strip() == f"cfr-gym {cfr_gym.__version__}"


def test_the_citation_cites_the_package_version_and_its_release_date():
    citation = _citation()
    assert str(citation["version"]) == cfr_gym.__version__
    assert str(citation["preferred-citation"]["version"]) == cfr_gym.__version__
    # the changelog's section of this version carries the date the citation gives
    released = str(citation["date-released"])
    heading = rf"^## \[{re.escape(cfr_gym.__version__)}\] - {released}$"
    assert re.search(heading, (ROOT / "CHANGELOG.md").read_text(), re.MULTILINE)
    assert str(citation["preferred-citation"]["date-released"]) == released


def test_the_citation_and_the_package_metadata_name_the_same_addresses():
    citation = _citation()
    urls = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["urls"]
    assert citation["url"] == urls["Documentation"]
    assert citation["repository-code"] == urls["Repository"]
    assert set(urls) >= {"Homepage", "Repository", "Documentation", "Changelog"}
