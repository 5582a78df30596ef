"""Policies by name: ``zero``, every baseline, every shipped agent, and any SB3 model by path."""

from __future__ import annotations

import importlib.util
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from cfr_gym.tasks import TASKS, task_of

SB3_ALGOS = ("ppo", "sac", "td3", "a2c", "ddpg", "tqc")  # tqc: from sb3-contrib


@dataclass(frozen=True)
class PolicySpec:
    """A policy the benchmark can build in any process.

    Attributes:
        label: the name shown in tables.
        kind: "baseline", "shipped" or "sb3".
        target: baseline name, shipped name, or model path.
        tasks: the tasks it can run ("parking", "path"); an SB3 model's is read from its spaces.
        goal_conditioned: it takes the ``Dict`` observation of the task's goal form (HER), so it runs
            on ``CFRParkingGoal-v0`` where a scenario names ``CFRParking-v0``.
        seed_run: the training seed, when the label stands for every seed of a shipped agent (its
            episodes are pooled under the label, and the seed statistics take one run per seed).
    """

    label: str
    kind: str
    target: str
    tasks: tuple[str, ...]
    goal_conditioned: bool = False
    seed_run: int | None = None

    def build(self, env: Any) -> Any:
        """The policy for ``env``."""
        if self.kind == "baseline":
            from cfr_gym.baselines import POLICIES

            return POLICIES[self.target](env)
        if self.kind == "shipped":
            from cfr_gym.evaluation.array_policy import shipped_loader

            return shipped_loader(self.target)(env)
        # a HER model's replay buffer needs its env to load (SB3); the others load without one
        model = load_sb3_model(self.target, self.label.removesuffix(NORMALISED), env if self.goal_conditioned else None)
        statistics = normalisation_file(self.target)
        return NormalisedModel(model, statistics) if statistics is not None else model


#: appended to the table label of an SB3 model run with the observation statistics found beside it
NORMALISED = " (normalised)"
VECNORMALIZE_FILE = "vecnormalize.pkl"


def _model_file(path: str) -> Path:
    file = Path(path)
    return file if file.exists() or file.suffix == ".zip" else Path(path + ".zip")


def normalisation_file(path: str) -> Path | None:
    """The ``vecnormalize.pkl`` beside an SB3 model file (as ``cfr-gym train`` and rl-zoo3 save it), or None.

    A model whose run config beside it (``config.yml``, as ``cfr-gym train`` writes it) says
    ``normalize: true`` but has no statistics raises ``ValueError``: without them it would run on
    raw observations it never saw in training, and score as if it had never learned.
    """
    folder = _model_file(path).parent
    statistics = folder / VECNORMALIZE_FILE
    if statistics.is_file():
        return statistics
    config = folder / "config.yml"
    if config.is_file():
        import yaml

        try:
            normalize = (yaml.safe_load(config.read_text()) or {}).get("normalize", False)
        except (yaml.YAMLError, AttributeError):
            normalize = False
        if normalize:
            raise ValueError(
                f"model {path!r} was trained with normalize: true ({config}) but {statistics} is missing: "
                "its observations cannot be normalised as in training"
            )
    return None


class NormalisedModel:
    """An SB3 model that sees observations normalised by the ``VecNormalize`` statistics it was trained with.

    The statistics come from ``vecnormalize.pkl``; ``VecNormalize.normalize_obs`` applies them
    (``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``), exactly as in training.
    """

    def __init__(self, model: Any, statistics: Path) -> None:
        import pickle

        with statistics.open("rb") as file:
            self.normaliser = pickle.load(file)  # SB3's own format (VecNormalize.load reads it the same way)
        self.normaliser.training = False
        self.model = model
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, Any]:
        normalised = self.normaliser.normalize_obs(observation)
        return self.model.predict(normalised, state=state, episode_start=episode_start, deterministic=deterministic)


def sb3_model_is_goal_conditioned(path: str) -> bool:
    """Whether the SB3 model at ``path`` takes a ``Dict`` observation (read from the zip, no env needed)."""
    from stable_baselines3.common.save_util import load_from_zip_file

    try:
        data, _, _ = load_from_zip_file(path, device="cpu", load_data=True)
    except Exception as exc:  # not an SB3 zip: say so in one line
        raise ValueError(f"cannot read an SB3 model from {path!r}: {exc}") from None
    return hasattr((data or {}).get("observation_space"), "spaces")


def _sb3_class(name: str) -> Any:
    """The SB3 (or, for ``tqc``, sb3-contrib) algorithm class called ``name``."""
    if name == "tqc":
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3 as sb3

    return getattr(sb3, name.upper())


def load_sb3_model(path: str, label: str, env: Any = None) -> Any:
    """An SB3 model from ``path`` (algorithm from the label, e.g. ``sac=...``, else tried in turn)."""
    algos = [label.lower()] if label.lower() in SB3_ALGOS else list(SB3_ALGOS)
    errors = []
    for name in algos:
        try:
            return _sb3_class(name).load(path, env=env, device="cpu")
        except Exception as exc:  # try the next algorithm
            errors.append(f"{name}: {exc}")
    raise ValueError(f"cannot load an SB3 model from {path!r}: " + "; ".join(errors))


def baseline_tasks() -> dict[str, tuple[str, ...]]:
    """Baseline name -> the tasks it serves (``zero`` serves every task)."""
    from cfr_gym.baselines import POLICY_TASKS

    return {name: tuple(TASKS) if task is None else (task,) for name, task in POLICY_TASKS.items()}


def available_policies() -> dict[str, PolicySpec]:
    """Every policy known by name (a shipped agent by its name, standing for its default seed)."""
    specs = {name: PolicySpec(name, "baseline", name, t) for name, t in baseline_tasks().items()}
    for name in shipped_policy_names():
        specs[name] = replace(shipped_specs(name)[0], target=name, seed_run=None)
    return specs


def shipped_policy_names() -> list[str]:
    """The names of the shipped agents."""
    from cfr_gym.evaluation.array_policy import shipped_families

    return sorted(shipped_families())


def shipped_specs(name: str) -> list[PolicySpec]:
    """The benchmark specs of shipped agent ``name``: one per training seed, all labelled ``name``.

    ``name@seed`` gives that seed alone, labelled ``name@seed``. Reporting an agent by every seed it
    was trained with, rather than by one chosen seed, is what makes its figures comparable.
    """
    import json

    from cfr_gym.evaluation.array_policy import SEED_SEPARATOR, shipped_families, shipped_folder, split_seed

    family_name, seed = split_seed(name)
    folder = shipped_folder(name)  # refuses an unknown agent or seed, naming the known
    manifest = json.loads((folder / "manifest.json").read_text())
    goal = manifest.get("observation_keys") is not None
    tasks = (task_of(manifest.get("env", "")).name,)
    if seed is not None:
        return [PolicySpec(name, "shipped", name, tasks, goal)]
    seeds = shipped_families()[family_name].seeds
    if len(seeds) == 1:
        return [PolicySpec(name, "shipped", name, tasks, goal)]
    return [PolicySpec(name, "shipped", f"{name}{SEED_SEPARATOR}{s}", tasks, goal, seed_run=s) for s in seeds]


def parse_policies(text: str | None, default: list[str]) -> list[PolicySpec]:
    """``a,b,label=path/to/model.zip`` into specs; an unknown name raises ``ValueError`` listing the known.

    A shipped agent's name runs every training seed it ships (:func:`shipped_specs`); ``name@seed``
    runs one.

    An SB3 model with ``vecnormalize.pkl`` beside it runs on observations normalised by those
    statistics and its label gets " (normalised)"; one trained with ``normalize: true`` whose
    statistics are missing is refused (:func:`normalisation_file`).
    """
    known = available_policies()
    items = default if not text else [item.strip() for item in text.split(",") if item.strip()]
    specs = []
    for item in items:
        if "=" in item:
            label, path = (part.strip() for part in item.split("=", 1))
            if not Path(path).exists() and not Path(path + ".zip").exists():
                raise ValueError(f"policy {label!r}: no model file at {path!r}")
            file = path if Path(path).exists() else path + ".zip"
            if importlib.util.find_spec("stable_baselines3") is None:
                raise ValueError(
                    f'policy {label!r}: an SB3 model needs stable-baselines3, pip install "cfr-gym[train]"'
                )
            if normalisation_file(file) is not None:
                label += NORMALISED
            if sb3_model_is_goal_conditioned(file):
                tasks = tuple(name for name, task in TASKS.items() if task.goal_env_id is not None)
                specs.append(PolicySpec(label, "sb3", file, tasks, goal_conditioned=True))
            else:
                specs.append(PolicySpec(label, "sb3", file, tuple(TASKS)))
        elif item.split("@", 1)[0] in shipped_policy_names():
            specs.extend(shipped_specs(item))
        elif item in known:
            specs.append(known[item])
        else:
            raise ValueError(
                f"unknown policy {item!r}; known: {sorted(known)}, a shipped agent's single seed as name@seed, "
                "or label=path/to/model.zip"
            )
    return specs


def default_policy_names() -> list[str]:
    """The thesis controllers, the shipped agents and the do-nothing floor."""
    names = [name for task in TASKS.values() for name in task.thesis_policies]
    names += [n for n, s in available_policies().items() if s.kind == "shipped"]
    return [*names, "zero"]
