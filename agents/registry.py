"""Shipped trained policies, listed by name for the benchmark and ``cfr-gym evaluate``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

SHIPPED_DIR = Path(__file__).parent / "shipped"


def shipped_policies() -> dict[str, Path]:
    """Name -> folder of every shipped policy (each folder holds weights, a manifest and a model card)."""
    if not SHIPPED_DIR.is_dir():
        return {}
    return {p.name: p for p in sorted(SHIPPED_DIR.iterdir()) if (p / "manifest.json").is_file()}


def shipped_loader(name: str) -> Callable[[Any], Any]:
    """A factory ``env -> policy`` for shipped policy ``name``."""
    from cfr_gym.agents.safe_io import load_policy

    folder = shipped_policies()[name]
    return lambda env: load_policy(folder, env)
