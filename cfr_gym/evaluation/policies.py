"""Policies by name: ``zero``, every baseline, every shipped agent, and any SB3 model by path."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from cfr_gym.tasks import TASKS, task_of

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
            from cfr_gym.evaluation.array_policy import shipped_loader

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
    """Baseline name -> the tasks it serves (``zero`` serves every task)."""
    from cfr_gym.baselines import POLICY_TASKS

    return {name: tuple(TASKS) if task is None else (task,) for name, task in POLICY_TASKS.items()}


def available_policies() -> dict[str, PolicySpec]:
    """Every policy known by name."""
    specs = {name: PolicySpec(name, "baseline", name, t) for name, t in baseline_tasks().items()}
    import json

    from cfr_gym.evaluation.array_policy import shipped_policies

    for name, folder in shipped_policies().items():
        manifest = json.loads((folder / "manifest.json").read_text())
        specs[name] = PolicySpec(name, "shipped", name, (task_of(manifest.get("env", "")).name,))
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
            specs.append(PolicySpec(label, "sb3", path, tuple(TASKS)))
        elif item in known:
            specs.append(known[item])
        else:
            raise ValueError(f"unknown policy {item!r}; known: {sorted(known)} or label=path/to/model.zip")
    return specs


def default_policy_names() -> list[str]:
    """The thesis controllers, the shipped agents and the do-nothing floor."""
    names = [name for task in TASKS.values() for name in task.thesis_policies]
    names += [n for n, s in available_policies().items() if s.kind == "shipped"]
    return [*names, "zero"]
