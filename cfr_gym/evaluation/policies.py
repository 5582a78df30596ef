"""Policies by name: ``zero``, every baseline, every shipped agent, and any SB3 model by path."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

SB3_ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg")


@dataclass(frozen=True)
class PolicySpec:
    """A policy the benchmark can build in any process.

    Attributes:
        label: the name shown in tables.
        kind: "baseline", "shipped" or "sb3".
        target: baseline name, shipped name, or model path.
        tasks: the tasks it can run ("parking", "path"); an SB3 model's is read from its spaces.
    """

    label: str
    kind: str
    target: str
    tasks: tuple[str, ...]

    def build(self, env: Any) -> Any:
        """The policy for ``env``."""
        if self.kind == "baseline":
            from cfr_gym.baselines import POLICIES

            return POLICIES[self.target](env)
        if self.kind == "shipped":
            from cfr_gym.agents.registry import shipped_loader

            return shipped_loader(self.target)(env)
        return load_sb3_model(self.target, self.label)


def load_sb3_model(path: str, label: str) -> Any:
    """An SB3 model from ``path`` (algorithm from the label, e.g. ``sac=...``, else tried in turn)."""
    import stable_baselines3 as sb3

    algos = [label.lower()] if label.lower() in SB3_ALGOS else list(SB3_ALGOS)
    errors = []
    for name in algos:
        try:
            return getattr(sb3, name.upper()).load(path, device="cpu")
        except Exception as exc:  # try the next algorithm
            errors.append(f"{name}: {exc}")
    raise ValueError(f"cannot load an SB3 model from {path!r}: " + "; ".join(errors))


def baseline_tasks() -> dict[str, tuple[str, ...]]:
    from cfr_gym.baselines import PARKING_POLICIES, PATH_POLICIES

    tasks: dict[str, tuple[str, ...]] = {name: ("parking",) for name in PARKING_POLICIES}
    tasks.update({name: ("path",) for name in PATH_POLICIES})
    tasks["zero"] = ("parking", "path")
    return tasks


def available_policies() -> dict[str, PolicySpec]:
    """Every policy known by name."""
    specs = {name: PolicySpec(name, "baseline", name, t) for name, t in baseline_tasks().items()}
    try:
        from cfr_gym.agents.registry import shipped_policies
    except ImportError:
        return specs
    import json

    for name, folder in shipped_policies().items():
        manifest = json.loads((folder / "manifest.json").read_text())
        task = "parking" if manifest.get("env", "").startswith("CFRParking") else "path"
        specs[name] = PolicySpec(name, "shipped", name, (task,))
    return specs


def parse_policies(text: str | None, default: list[str]) -> list[PolicySpec]:
    """``a,b,label=path/to/model.zip`` into specs; an unknown name raises ``ValueError`` listing the known."""
    known = available_policies()
    items = default if not text else [item.strip() for item in text.split(",") if item.strip()]
    specs = []
    for item in items:
        if "=" in item:
            label, path = (part.strip() for part in item.split("=", 1))
            if not Path(path).exists() and not Path(path + ".zip").exists():
                raise ValueError(f"policy {label!r}: no model file at {path!r}")
            specs.append(PolicySpec(label, "sb3", path, ("parking", "path")))
        elif item in known:
            specs.append(known[item])
        else:
            raise ValueError(f"unknown policy {item!r}; known: {sorted(known)} or label=path/to/model.zip")
    return specs


def default_policy_names() -> list[str]:
    """The thesis controllers, the shipped agents and the do-nothing floor."""
    names = ["indiveri", "signed_polar_parking", "signed_polar"]
    names += [n for n, s in available_policies().items() if s.kind == "shipped"]
    return [*names, "zero"]
