"""The documentation builds as a site, so that a broken link or a page left out of the nav fails a test."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _nav_pages(nav: list) -> set[str]:
    """The pages of an mkdocs nav, its sections' pages included."""
    pages = set()
    for entry in nav:
        for value in entry.values():
            pages |= _nav_pages(value) if isinstance(value, list) else {value}
    return pages


def test_the_docs_site_builds_strictly(tmp_path):
    pytest.importorskip("mkdocs")
    pytest.importorskip("mkdocstrings")
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-f", str(ROOT / "mkdocs.yml"),
                             "-d", str(tmp_path / "site")], capture_output=True, text=True, timeout=300)  # fmt: skip
    assert result.returncode == 0, result.stderr[-3000:]
    for page in ("index.html", "installing/index.html", "training/index.html", "environments/index.html"):
        assert (tmp_path / "site" / page).is_file(), page
    # the API reference documents the package as it installs: baselines/ is cfr_gym.baselines
    for page, anchor in (("envs", "cfr_gym.tasks.parking.env.CFRParkingEnv"), ("sim", "cfr_gym.sim.CFRSimulator"),
                         ("baselines", "cfr_gym.baselines.IndiveriParking")):  # fmt: skip
        assert f'id="{anchor}"' in (tmp_path / "site" / "api" / page / "index.html").read_text(), anchor


def test_every_docs_page_is_in_the_nav():
    yaml = pytest.importorskip("yaml")
    nav = yaml.safe_load((ROOT / "mkdocs.yml").read_text())["nav"]
    assert _nav_pages(nav) == {p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md")}


def test_the_package_metadata_carries_citation_changelog_and_typing():
    for name in ("CITATION.cff", "CHANGELOG.md", "cfr_gym/py.typed"):
        assert (ROOT / name).is_file(), name
    text = (ROOT / "pyproject.toml").read_text()
    assert '"Programming Language :: Python :: 3.11"' in text and '"Typing :: Typed"' in text
    assert "Albiston" in (ROOT / "CITATION.cff").read_text()
