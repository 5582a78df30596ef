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
        kind: "baseline", "shipped", "sb3" or "folder" (a policy folder, as ``cfr-gym train`` exports
            in ``RUN/policy/``: ``manifest.json`` + ``policy.npz``, arrays only).
        target: baseline name, shipped name, model path or folder path.
        tasks: the tasks it can run ("parking", "path"); an SB3 model's is read from its spaces.
        goal_conditioned: it takes the ``Dict`` observation of the task's goal form (HER), so it runs
            on ``CFRParkingGoal-v1`` where a scenario names ``CFRParking-v1``.
        seed_run: the training seed, when the label stands for every seed of a shipped agent (its
            episodes are pooled under the label, and the seed statistics take one run per seed).
        allow_pickle: an SB3 model and its statistics are unpickled in full (they may run code);
            by default they are read without running anything (:mod:`cfr_gym.evaluation.model_files`).
    """

    label: str
    kind: str
    target: str
    tasks: tuple[str, ...]
    goal_conditioned: bool = False
    seed_run: int | None = None
    allow_pickle: bool = False

    def fingerprint(self) -> str:
        """What the episodes of this policy depend on, as text: the SHA-256 of its model file and statistics
        (SB3), its manifest's hash (shipped), or its name and the cfr-gym version (baseline)."""
        if self.kind == "baseline":
            import cfr_gym

            return f"baseline {self.target}, cfr-gym {cfr_gym.__version__}"
        if self.kind in ("shipped", "folder"):
            import json

            from cfr_gym.evaluation.array_policy import shipped_folder

            folder = shipped_folder(self.target) if self.kind == "shipped" else Path(self.target)
            return f"{self.kind} " + str(json.loads((folder / "manifest.json").read_text())["sha256"])
        from cfr_gym.evaluation.array_policy import sha256

        statistics = normalisation_file(self.target)
        return f"sb3 {sha256(Path(self.target))}" + (f" + {sha256(statistics)}" if statistics is not None else "")

    def build(self, env: Any) -> Any:
        """The policy for ``env``."""
        if self.kind == "baseline":
            from cfr_gym.baselines import reference_policies

            return reference_policies()[self.target](env)
        if self.kind == "shipped":
            from cfr_gym.evaluation.array_policy import shipped_loader

            return shipped_loader(self.target)(env)
        if self.kind == "folder":
            from cfr_gym.evaluation.array_policy import load_policy

            return load_policy(self.target, env)
        # a HER model's replay buffer needs its env to load (SB3); the others load without one
        label = self.label.removesuffix(NORMALISED)
        model = load_sb3_model(self.target, label, env if self.goal_conditioned else None, self.allow_pickle)
        statistics = normalisation_file(self.target)
        return NormalisedModel(model, statistics, self.allow_pickle) if statistics is not None else model


#: appended to the table label of an SB3 model run with the observation statistics found beside it
NORMALISED = " (normalised)"
VECNORMALIZE_FILE = "vecnormalize.pkl"
#: what ``cfr-gym train`` (SB3's EvalCallback) saves at the best evaluation, and the statistics it saves with it
BEST_MODEL_FILE = "best_model.zip"
BEST_STATISTICS_FILE = "best_vecnormalize.pkl"


def _model_file(path: str) -> Path:
    file = Path(path)
    return file if file.exists() or file.suffix == ".zip" else Path(path + ".zip")


def _run_folders(path: str) -> list[Path]:
    """Where an SB3 model's run files lie: beside it (``cfr-gym train``) and, in rl-zoo3's layout, in the
    sub-folder named after it (``ENV_1/ENV.zip`` with ``ENV_1/ENV/vecnormalize.pkl``), that one first."""
    file = _model_file(path)
    return [file.parent / file.stem, file.parent]


def _config_normalize(config: Path) -> bool | None:
    """The ``normalize`` of a run's ``config.yml`` (rl-zoo3's dict form counts as true), None if it says nothing."""
    from cfr_gym.evaluation.yaml_files import read_yaml

    try:
        data = read_yaml(config.read_text(), str(config))
    except ValueError:
        return None
    value = data.get("normalize") if isinstance(data, dict) else None
    if value is None:
        return None
    return bool(value) if isinstance(value, bool | dict) else None


def normalisation_file(path: str) -> Path | None:
    """The ``vecnormalize.pkl`` of an SB3 model file (as ``cfr-gym train`` and rl-zoo3 save it), or None.

    It is looked for in rl-zoo3's sub-folder named after the model (``ENV_1/ENV/``), then beside
    the model. A model whose run config (``config.yml``, in either place) says ``normalize: true``
    but has no statistics raises ``ValueError``: without them it would run on raw observations it
    never saw in training, and score as if it had never learned. Statistics beside a model whose
    config says ``normalize: false`` raise ``ValueError`` too: they belong to another run.
    """
    folders = _run_folders(path)
    config = next((f / "config.yml" for f in folders if (f / "config.yml").is_file()), None)
    normalize = _config_normalize(config) if config is not None else None
    if _model_file(path).name == BEST_MODEL_FILE:  # saved mid-run: its statistics are those of that moment
        best = _model_file(path).parent / BEST_STATISTICS_FILE
        if best.is_file():
            return best
        if normalize or (_model_file(path).parent / VECNORMALIZE_FILE).is_file():
            raise ValueError(
                f"model {path!r} was saved at its best evaluation but {best} (its statistics then) is missing: "
                f"{VECNORMALIZE_FILE} holds the end-of-run statistics, which it never ran with"
            )
        return None
    statistics = next((f / VECNORMALIZE_FILE for f in folders if (f / VECNORMALIZE_FILE).is_file()), None)
    if statistics is not None:
        if normalize is False:
            raise ValueError(
                f"model {path!r} was trained with normalize: false ({config}) but {statistics} lies beside it: "
                "those statistics belong to another run; move them away"
            )
        return statistics
    if normalize:
        raise ValueError(
            f"model {path!r} was trained with normalize: true ({config}) but {folders[-1] / VECNORMALIZE_FILE} "
            "is missing: its observations cannot be normalised as in training"
        )
    return None


class NormalisedModel:
    """An SB3 model that sees observations normalised by the ``VecNormalize`` statistics it was trained with.

    The statistics come from ``vecnormalize.pkl``, read without running anything it holds unless
    ``allow_pickle`` (:func:`cfr_gym.evaluation.model_files.load_statistics`) and checked against the
    model's observation space; ``VecNormalize.normalize_obs`` applies them
    (``clip((obs - mean) / sqrt(var + epsilon), -clip_obs, clip_obs)``), exactly as in training.
    """

    def __init__(self, model: Any, statistics: Path, allow_pickle: bool = False) -> None:
        from cfr_gym.evaluation.model_files import check_statistics, load_statistics

        self.normaliser = load_statistics(statistics, allow_pickle)
        check_statistics(self.normaliser, statistics, model.observation_space)
        self.model = model
        self.observation_space = model.observation_space
        self.action_space = model.action_space

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, Any]:
        normalised = self.normaliser.normalize_obs(observation)
        return self.model.predict(normalised, state=state, episode_start=episode_start, deterministic=deterministic)


def sb3_model_is_goal_conditioned(path: str, allow_pickle: bool = False) -> bool:
    """Whether the SB3 model at ``path`` takes a ``Dict`` observation (read from the zip, no env needed)."""
    from cfr_gym.evaluation.model_files import model_observation_space

    try:
        space = model_observation_space(path, allow_pickle)
    except ValueError:
        raise
    except Exception as exc:  # not an SB3 zip: say so in one line
        raise ValueError(f"cannot read an SB3 model from {path!r}: {exc}") from None
    return hasattr(space, "spaces")


def _sb3_class(name: str) -> Any:
    """The SB3 (or, for ``tqc``, sb3-contrib) algorithm class called ``name``."""
    if name == "tqc":
        from sb3_contrib import TQC

        return TQC
    import stable_baselines3 as sb3

    return getattr(sb3, name.upper())


def load_sb3_model(path: str, label: str, env: Any = None, allow_pickle: bool = False) -> Any:
    """An SB3 model from ``path`` (algorithm from the label, e.g. ``sac=...``, else tried in turn).

    Without ``allow_pickle`` nothing in the zip runs: its pickled fields are read by a restricted
    unpickler or replaced (:func:`cfr_gym.evaluation.model_files.sb3_custom_objects`), its weights
    by ``torch.load(weights_only=True)``, and a NaN or infinite weight is refused.
    """
    from cfr_gym.evaluation.model_files import check_parameters, sb3_custom_objects

    custom_objects = None if allow_pickle else sb3_custom_objects(path)  # refuses, naming the field, first
    algos = [label.lower()] if label.lower() in SB3_ALGOS else list(SB3_ALGOS)
    errors = []
    for name in algos:
        try:
            model = _sb3_class(name).load(path, env=env, device="cpu", custom_objects=custom_objects)
        except Exception as exc:  # try the next algorithm
            errors.append(f"{name}: {exc}")
            continue
        check_parameters(model, path)
        return model
    raise ValueError(f"cannot load an SB3 model from {path!r}: " + "; ".join(errors))


def baseline_tasks() -> dict[str, tuple[str, ...]]:
    """Baseline name -> the tasks it serves (``zero`` serves every task; a task's own policies serve it)."""
    from cfr_gym.baselines import reference_policy_tasks

    return {name: tuple(TASKS) if task is None else (task,) for name, task in reference_policy_tasks().items()}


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
    tasks = (task_of(manifest.get("env", ""), older_versions=True).name,)
    if seed is not None:
        return [PolicySpec(name, "shipped", name, tasks, goal)]
    seeds = shipped_families()[family_name].seeds
    if len(seeds) == 1:
        return [PolicySpec(name, "shipped", name, tasks, goal)]
    return [PolicySpec(name, "shipped", f"{name}{SEED_SEPARATOR}{s}", tasks, goal, seed_run=s) for s in seeds]


def parse_policies(text: str | None, default: list[str], allow_pickle: bool = False) -> list[PolicySpec]:
    """``a,b,label=path/to/model.zip`` into specs; an unknown name raises ``ValueError`` listing the known.

    A shipped agent's name runs every training seed it ships (:func:`shipped_specs`); ``name@seed``
    runs one. A name or label given twice, and a model's label that is the name of another policy
    (``indiveri=model.zip``), raise ``ValueError``: their episodes would be pooled under one label.

    An SB3 model with ``vecnormalize.pkl`` beside it (or in rl-zoo3's sub-folder named after it)
    runs on observations normalised by those statistics and its label gets " (normalised)"; one
    trained with ``normalize: true`` whose statistics are missing is refused
    (:func:`normalisation_file`). The model and its statistics are read without running anything
    they hold unless ``allow_pickle`` (then one warning line per model on stderr).
    """
    known = available_policies()
    items = default if not text else [item.strip() for item in text.split(",") if item.strip()]
    specs = []
    seen: set[str] = set()
    for item in items:
        name = item.split("=", 1)[0].strip()
        if name in seen:
            raise ValueError(f"policy {name!r} is given twice: each label may name one policy")
        seen.add(name)
        if "=" in item:
            label, path = (part.strip() for part in item.split("=", 1))
            if label in known or label.split("@", 1)[0] in known or not label:
                raise ValueError(
                    f"policy {label!r}={path!r}: the label of a model file must be a new name, "
                    f"not empty and not one of {sorted(known)}"
                )
            if not Path(path).exists() and not Path(path + ".zip").exists():
                raise ValueError(f"policy {label!r}: no model file at {path!r}")
            if Path(path).is_dir():
                specs.append(_folder_spec(label, Path(path)))
                continue
            file = path if Path(path).exists() else path + ".zip"
            if importlib.util.find_spec("stable_baselines3") is None:
                raise ValueError(
                    f'policy {label!r}: an SB3 model needs stable-baselines3, pip install "cfr-gym[train]"'
                )
            if allow_pickle:
                from cfr_gym.evaluation.model_files import warn_full_unpickling

                warn_full_unpickling(file)
            if normalisation_file(file) is not None:
                label += NORMALISED
            if sb3_model_is_goal_conditioned(file, allow_pickle):
                tasks = tuple(name for name, task in TASKS.items() if task.goal_env_id is not None)
                specs.append(PolicySpec(label, "sb3", file, tasks, goal_conditioned=True, allow_pickle=allow_pickle))
            else:
                specs.append(PolicySpec(label, "sb3", file, tuple(TASKS), allow_pickle=allow_pickle))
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


def _folder_spec(label: str, folder: Path) -> PolicySpec:
    """A policy folder given as ``label=FOLDER``: checked now (hash, bounds, values), built per env later."""
    import json

    from cfr_gym.evaluation.array_policy import load_policy

    if not (folder / "manifest.json").is_file():
        raise ValueError(
            f"policy {label!r}: {folder} is a folder without manifest.json: give a model .zip or a policy folder "
            "(manifest.json + policy.npz, as cfr-gym train writes in RUN/policy/)"
        )
    try:
        manifest = json.loads((folder / "manifest.json").read_text())
        task = task_of(str(manifest.get("env")))
    except (ValueError, OSError, AttributeError) as err:
        raise ValueError(f"policy {label!r}: {folder / 'manifest.json'}: {err}") from None
    env = None
    if isinstance(manifest, dict) and "residual" in manifest:  # its base law is built from an env of its task
        import gymnasium as gym

        env = gym.make(task.env_id)
    load_policy(folder, env)  # refuses a tampered, truncated or nonsense folder before anything runs
    return PolicySpec(label, "folder", str(folder), (task.name,))


#: the classical parking peers the main command runs beside the thesis laws when OMPL (the ``bench`` extra,
#: which the bounds need anyway) is installed: the plan-then-track entries of each motion class
DEFAULT_PEERS = ("dubins_track", "reeds_shepp_track")


def default_policy_names() -> list[str]:
    """The thesis controllers, the plan-then-track peers (:data:`DEFAULT_PEERS`, when OMPL is installed),
    the shipped agents and the do-nothing floor."""
    names = [name for task in TASKS.values() for name in task.thesis_policies]
    if importlib.util.find_spec("ompl") is not None:
        names += list(DEFAULT_PEERS)
    names += [n for n, s in available_policies().items() if s.kind == "shipped"]
    return [*names, "zero"]
