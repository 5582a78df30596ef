"""Stable-Baselines3 training on the native batched simulator, configured by rl-zoo-style YAML.

    cfr-gym train --env CFRParking-v1 --algo ppo --timesteps 2000000 --seed 0

One run folder ``runs/<env>_<algo>_<n>/`` holds everything (``n`` numbers the runs of that env and
algorithm from 1, as rl-zoo3 does, so a new run never replaces an earlier one's model,
statistics, config or TensorBoard logs): ``model.zip`` (SB3),
``vecnormalize.pkl``, ``config.yml`` (the resolved hyperparameters), TensorBoard logs, the
EvalCallback's ``best_model.zip`` and ``evaluations.npz``, ``policy/`` (the model exported
as a safe shipped policy: arrays and a manifest), ``summary.json`` (steps, wall and CPU seconds)
and ``learning_curve.png`` (the evaluations against environment steps).
"""

from __future__ import annotations

import ast
import importlib.util
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import yaml

from cfr_gym.agents.locate import config_file_path, hyperparams_dir
from cfr_gym.envs.config import is_real
from cfr_gym.envs.robot_batch import SimConfig  # the env layer publishes it: agents stay off the simulator
from cfr_gym.evaluation.array_policy import sha256
from cfr_gym.evaluation.yaml_files import read_yaml
from cfr_gym.tasks import task_of

if TYPE_CHECKING:
    from stable_baselines3.common.base_class import BaseAlgorithm
    from stable_baselines3.common.callbacks import BaseCallback

    from cfr_gym.agents.curriculum import CurriculumSpec

HYPERPARAMS = hyperparams_dir()
ALGOS = ("ppo", "sac", "td3", "tqc")  # tqc: sb3-contrib (the train extra installs it)
#: what ``jax=True`` trains on SBX (SB3's API on JAX, the ``jax`` extra): the off-policy algorithms, whose
#: one-update-per-step loop SBX's jitted updates run 2-10 times faster here; PPO runs faster on torch
JAX_ALGOS = ("sac", "td3", "tqc")
#: one XLA thread unless the user says otherwise: the simulator and the learner share the cores
XLA_ONE_THREAD = "--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1"
#: keys of an rl-zoo section that are not algorithm arguments
ZOO_KEYS = ("n_envs", "n_timesteps", "policy", "normalize", "env_kwargs", "noise_type", "noise_std", "env_wrapper")
#: section keys of cfr-gym's own (rl-zoo3 would pass them to the algorithm: a file using them trains with cfr-gym)
CFR_KEYS = ("sim_config", "curriculum", "initial_action_mean")
#: the statistics best_model.zip was evaluated with (vecnormalize.pkl holds those at the end of the run)
BEST_STATISTICS_FILE = "best_vecnormalize.pkl"
EVAL_SEED_OFFSET = 10_000  # held-back starts: evaluation seeds never meet the training seeds


#: the activation functions a config may name (rl-zoo's), with or without ``nn.`` / ``th.nn.`` / ``torch.nn.``
ACTIVATIONS = ("ReLU", "Tanh", "ELU", "LeakyReLU", "SiLU", "GELU")
_MODULE_PREFIXES = ((), ("nn",), ("th", "nn"), ("torch", "nn"))


def _dotted(node: ast.expr) -> tuple[str, ...] | None:
    """``a.b.c`` as ``("a", "b", "c")``; None for anything but names joined by dots."""
    if isinstance(node, ast.Name):
        return (node.id,)
    if isinstance(node, ast.Attribute):
        head = _dotted(node.value)
        return None if head is None else (*head, node.attr)
    return None


def _literal(node: ast.expr, text: str) -> Any:
    """The value of one node of a config expression; anything not on the list raises ``ValueError``."""
    if isinstance(node, ast.Constant) and (node.value is None or isinstance(node.value, bool | int | float | str)):
        return node.value
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
        value = _literal(node.operand, text)
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"config expression {text!r}: a sign may only precede a number")
        return -value if isinstance(node.op, ast.USub) else value
    if isinstance(node, ast.List):
        return [_literal(item, text) for item in node.elts]
    if isinstance(node, ast.Tuple):
        return tuple(_literal(item, text) for item in node.elts)
    if isinstance(node, ast.Dict):
        if any(key is None for key in node.keys):
            raise ValueError(f"config expression {text!r}: ** inside a dict literal is not allowed")
        keys = [_literal(k, text) for k in node.keys if k is not None]  # none is None (refused above)
        if not all(isinstance(k, str | int | float | bool) or k is None for k in keys):
            raise ValueError(f"config expression {text!r}: dict keys must be strings or numbers")
        return dict(zip(keys, (_literal(v, text) for v in node.values), strict=True))
    if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "dict":
        if node.args or any(keyword.arg is None for keyword in node.keywords):
            raise ValueError(
                f"config expression {text!r}: dict(...) takes keyword arguments only, e.g. dict(net_arch=[64, 64])"
            )
        return {keyword.arg: _literal(keyword.value, text) for keyword in node.keywords}
    dotted = _dotted(node)
    if dotted is not None and dotted[-1] in ACTIVATIONS and dotted[:-1] in _MODULE_PREFIXES:
        import torch

        return getattr(torch.nn, dotted[-1])
    shown = ast.get_source_segment(text, node) or type(node).__name__
    raise ValueError(
        f"config expression {text!r}: {shown!r} is not allowed; a config may hold dict(...), {{...}}, lists, "
        f"tuples, numbers, strings, True/False/None and the activations {', '.join(ACTIVATIONS)} (as nn.X)"
    )


def _expression(text: Any) -> Any:
    """rl-zoo writes ``policy_kwargs`` as Python expressions such as ``dict(net_arch=[64, 64], activation_fn=nn.ReLU)``.

    They are parsed (``ast``), never evaluated: a config holds data, and an ``eval``'d string can
    run any code (``().__class__.__base__.__subclasses__()`` reaches past any restricted globals).
    Accepted: ``dict(key=value, ...)``, ``{...}``, lists, tuples, numbers, strings, True/False/None and
    the activation classes of :data:`ACTIVATIONS`; anything else raises ``ValueError`` naming it.
    A value that is not a string (YAML already parsed it) is returned as it is.
    """
    if not isinstance(text, str):
        return text
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as err:
        raise ValueError(f"config expression {text!r} is not a valid expression: {err.msg}") from None
    return _literal(tree.body, text.strip())


@dataclass
class TrainConfig:
    """One env's section of a hyperparameter file, resolved."""

    env_id: str
    algo: str
    n_envs: int
    n_timesteps: int
    policy: str
    normalize: bool
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    noise_std: float | None = None
    #: rl-zoo's ``normalize: {norm_obs: ..., norm_reward: ...}`` form: VecNormalize's arguments
    normalize_kwargs: dict[str, Any] = field(default_factory=dict)
    #: the section's ``curriculum:`` (a success curriculum, :mod:`cfr_gym.agents.curriculum`); None without
    curriculum: CurriculumSpec | None = None
    #: the section's ``initial_action_mean:`` (PPO): the Gaussian's mean at the start, one entry per action
    initial_action_mean: list[float] | None = None

    @property
    def sim_config(self) -> SimConfig:
        """The simulator settings of ``env_kwargs["sim_config"]`` (a mapping of its fields; defaults without)."""
        return SimConfig(**(self.env_kwargs.get("sim_config") or {}))

    def env_arguments(self) -> dict[str, Any]:
        """``env_kwargs`` as the envs are built with: ``sim_config`` as a :class:`~cfr_gym.sim.SimConfig`.

        ``env_kwargs`` itself keeps the mapping, which the run's records (``config.yml``, the
        policy manifest, a sweep's trial files) hold as plain YAML and JSON.
        """
        if "sim_config" not in self.env_kwargs:
            return dict(self.env_kwargs)
        return {**self.env_kwargs, "sim_config": self.sim_config}


#: algorithm arguments cfr-gym sets itself: a config may not set them
RESERVED_KEYS = {
    "seed": "the seed is --seed",
    "device": "cfr-gym trains on the CPU",
    "verbose": "cfr-gym sets it",
    "tensorboard_log": "the logs go into the run folder",
    "env": "the env is --env",
    "policy_class": "the policy is the key 'policy'",
    "_init_setup_model": "cfr-gym sets it",
}
#: VecNormalize arguments rl-zoo's ``normalize`` dict may set
NORMALIZE_KEYS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon")
#: arguments rl-zoo reads a ``lin_<value>`` schedule for
SCHEDULE_KEYS = ("learning_rate", "clip_range", "clip_range_vf")


@dataclass(frozen=True)
class LinearSchedule:
    """rl-zoo's ``lin_<initial>``: the value falls linearly from ``initial`` to 0 over training."""

    initial: float

    def __call__(self, progress_remaining: float) -> float:
        return progress_remaining * self.initial


def _typed(file: Path, env_id: str, key: str, value: Any, kind: str) -> Any:
    """``value`` of ``key`` checked for ``kind`` ("count": an integer >= 1, "text", "mapping"), else ``ValueError``."""
    where = f"{file}: {env_id}: {key!r}"
    if kind == "count":
        integral = isinstance(value, float) and value.is_integer()
        if isinstance(value, bool) or not (isinstance(value, int) or integral) or value < 1:
            raise ValueError(f"{where} must be an integer >= 1, got {value!r} ({type(value).__name__})")
        return int(value)
    if kind == "text":
        if not isinstance(value, str):
            raise ValueError(f"{where} must be a name such as MlpPolicy, got {value!r} ({type(value).__name__})")
        return value
    if value is not None and not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping, got {value!r} ({type(value).__name__})")
    return dict(value or {})


def _normalize(file: Path, env_id: str, value: Any) -> tuple[bool, dict[str, Any]]:
    """``normalize``: true, false, or rl-zoo's dict of VecNormalize arguments (normalising, with those)."""
    if isinstance(value, bool):
        return value, {}
    if isinstance(value, dict):
        unknown = sorted(set(value) - set(NORMALIZE_KEYS))
        if unknown:
            raise ValueError(f"{file}: {env_id}: 'normalize' key(s) {unknown} unknown; allowed: {list(NORMALIZE_KEYS)}")
        return True, dict(value)
    raise ValueError(
        f"{file}: {env_id}: 'normalize' must be true, false or a mapping of {list(NORMALIZE_KEYS)}, "
        f"got {value!r} ({type(value).__name__})"
    )


def _schedules(file: Path, env_id: str, kwargs: dict[str, Any]) -> None:
    """rl-zoo's ``lin_<value>`` strings as :class:`LinearSchedule`; any other string for a schedule refused."""
    for key in SCHEDULE_KEYS:
        value = kwargs.get(key)
        if not isinstance(value, str):
            continue
        try:
            initial = float(value.removeprefix("lin_")) if value.startswith("lin_") else None
        except ValueError:
            initial = None
        if initial is None or not math.isfinite(initial):
            raise ValueError(f"{file}: {env_id}: {key!r} must be a number or lin_<number>, got {value!r}")
        kwargs[key] = LinearSchedule(initial)


def _sim_config(file: Path, env_id: str, section: dict[str, Any], env_kwargs: dict[str, Any]) -> None:
    """``sim_config`` of a section, as a section key or in ``env_kwargs``, checked and put into ``env_kwargs``.

    A mapping of :class:`~cfr_gym.sim.SimConfig` fields (``{threads: 1}``, ``{contact: rolling}``):
    an unknown field, or a value SimConfig refuses, raises ``ValueError`` naming the file, the
    section and SimConfig's own message (which names the field and its allowed values).
    """
    if "sim_config" in section:
        if "sim_config" in env_kwargs:
            raise ValueError(f"{file}: {env_id}: 'sim_config' is given twice, as a section key and in env_kwargs: "
                             "keep one")  # fmt: skip
        env_kwargs["sim_config"] = section["sim_config"]
    if env_kwargs.get("sim_config") is None:
        env_kwargs.pop("sim_config", None)
        return
    value = env_kwargs["sim_config"]
    where = f"{file}: {env_id}: 'sim_config'"
    allowed = [f.name for f in fields(SimConfig)]
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be a mapping of SimConfig fields {allowed}, e.g. {{threads: 1}}, "
                         f"got {value!r} ({type(value).__name__})")  # fmt: skip
    unknown = sorted(str(k) for k in set(value) - set(allowed))
    if unknown:
        raise ValueError(f"{where}: unknown SimConfig field(s) {unknown}; allowed: {allowed}")
    try:
        SimConfig(**value)
    except ValueError as err:
        raise ValueError(f"{where}: {err}") from None
    env_kwargs["sim_config"] = dict(value)


def load_config(env_id: str, algo: str, config_file: str | Path | None = None) -> TrainConfig:
    """The section ``env_id`` of ``config_file``: a path, or the name of a packaged file (``ppo_finetune.yml``,
    see :func:`cfr_gym.agents.locate.config_file_path`); default the packaged ``<algo>.yml``."""
    if algo not in ALGOS:
        raise ValueError(f"algo must be one of {ALGOS}, got {algo!r}")
    file = config_file_path(config_file, "hyperparameter file") if config_file else HYPERPARAMS / f"{algo}.yml"
    sections = read_yaml(file.read_text(), f"hyperparameter file {str(file)!r}") or {}  # no aliases, bounded
    if not isinstance(sections, dict):
        raise ValueError(f"hyperparameter file {str(file)!r} must map env ids to sections")
    if env_id not in sections:
        raise ValueError(f"{file} has no section for {env_id!r}; sections: {sorted(sections)}")
    if not isinstance(sections[env_id], dict):
        raise ValueError(f"{file}: the section {env_id!r} must be a mapping of hyperparameters")
    section = dict(sections[env_id])
    kwargs = {k: v for k, v in section.items() if k not in ZOO_KEYS and k not in CFR_KEYS}
    reserved = sorted(set(kwargs) & set(RESERVED_KEYS))
    if reserved:
        raise ValueError(f"{file}: {env_id}: {reserved[0]!r} may not be set in a config: {RESERVED_KEYS[reserved[0]]}")
    _schedules(file, env_id, kwargs)
    normalize, normalize_kwargs = _normalize(file, env_id, section.get("normalize", False))
    if "policy_kwargs" in kwargs:
        kwargs["policy_kwargs"] = _expression(kwargs["policy_kwargs"])
    if "replay_buffer_kwargs" in kwargs:
        kwargs["replay_buffer_kwargs"] = _expression(kwargs["replay_buffer_kwargs"])
    noise = section.get("noise_std") if section.get("noise_type") == "normal" else None
    env_kwargs = _typed(file, env_id, "env_kwargs", section.get("env_kwargs"), "mapping")
    _sim_config(file, env_id, section, env_kwargs)
    curriculum = _curriculum(file, env_id, section.get("curriculum"))
    initial_mean = _initial_action_mean(file, env_id, algo, section.get("initial_action_mean"))
    return TrainConfig(
        env_id=env_id,
        algo=algo,
        n_envs=_typed(file, env_id, "n_envs", section.get("n_envs", 1), "count"),
        n_timesteps=_typed(file, env_id, "n_timesteps", section.get("n_timesteps", 100_000), "count"),
        policy=_typed(file, env_id, "policy", section.get("policy", "MlpPolicy"), "text"),
        normalize=normalize,
        env_kwargs=env_kwargs,
        algo_kwargs=kwargs,
        noise_std=noise,
        normalize_kwargs=normalize_kwargs,
        curriculum=curriculum,
        initial_action_mean=initial_mean,
    )


def _initial_action_mean(file: Path, env_id: str, algo: str, value: Any) -> list[float] | None:
    """A section's ``initial_action_mean:`` (PPO only): a list of finite numbers in [-1, 1], or absent.

    PPO's Gaussian starts with mean 0. In a forward-only env (speed in [0, 1]) half of the speed
    samples then clip to a stop and the agent never leaves the do-nothing return; a positive initial
    speed mean (``[0.5, 0.0]``) starts it moving. Set as the bias of the action layer (its weights
    start near 0 in SB3), so the mean is this value at the first step whatever the observation.
    """
    if value is None:
        return None
    where = f"{file}: {env_id}: 'initial_action_mean'"
    if algo != "ppo":
        raise ValueError(f"{where} sets PPO's Gaussian mean; {algo} has none")
    if not isinstance(value, list) or not value:
        raise ValueError(f"{where} must be a list of numbers in [-1, 1] (one per action), got {value!r}")
    for entry in value:
        if not is_real(entry) or not -1.0 <= float(entry) <= 1.0:
            raise ValueError(f"{where} must be a list of numbers in [-1, 1] (one per action), got {value!r}")
    return [float(v) for v in value]


def set_initial_action_mean(model: Any, mean: list[float]) -> None:
    """Put PPO's action-layer bias at ``mean``; refuses a length other than the action space's."""
    import torch

    layer = model.policy.action_net
    if len(mean) != layer.bias.shape[0]:
        raise ValueError(f"initial_action_mean has {len(mean)} entries; the action space has {layer.bias.shape[0]}")
    with torch.no_grad():
        layer.bias.copy_(torch.as_tensor(mean, dtype=layer.bias.dtype))


def _curriculum(file: Path, env_id: str, value: Any) -> CurriculumSpec | None:
    """A section's ``curriculum:`` (``true``, ``false`` / absent, or a mapping), refused for a task without one."""
    if value is None or value is False:
        return None
    from cfr_gym.agents.curriculum import CurriculumSpec

    try:
        spec = CurriculumSpec.from_config(value)
    except ValueError as err:
        raise ValueError(f"{file}: {env_id}: {err}") from None
    _check_curriculum_task(env_id)
    return spec


def _check_curriculum_task(env_id: str) -> None:
    if task_of(env_id).name != "parking":
        raise ValueError(f"a success curriculum tightens the parking success test: {env_id} has none "
                         "(CFRParking-v1 and CFRParkingGoal-v1 have)")  # fmt: skip


def resolve_curriculum(config: TrainConfig, curriculum: bool | CurriculumSpec | None) -> CurriculumSpec | None:
    """The curriculum a run trains with: ``None`` the config's; ``True`` the config's or the defaults;
    ``False`` none; a :class:`~cfr_gym.agents.curriculum.CurriculumSpec` that one."""
    if curriculum is None:
        return config.curriculum
    if curriculum is False:
        return None
    from cfr_gym.agents.curriculum import CurriculumSpec

    spec = (config.curriculum or CurriculumSpec()) if curriculum is True else curriculum
    if not isinstance(spec, CurriculumSpec):
        raise ValueError(f"curriculum must be None, True, False or a CurriculumSpec, got {curriculum!r}")
    _check_curriculum_task(config.env_id)
    return spec


def her_learning_starts(config: TrainConfig, episode_steps: int) -> int:
    """``learning_starts`` raised, if need be, to one whole episode of every env.

    SB3's ``HerReplayBuffer`` samples finished episodes only: with ``n_envs`` envs the first ones end
    after ``n_envs * episode_steps`` steps, and a gradient step before then fails ("Unable to sample
    before the end of the first episode").
    """
    needed = config.n_envs * episode_steps
    starts = int(config.algo_kwargs.get("learning_starts", 100))
    if starts < needed:
        print(
            f"HER: learning_starts {starts} is shorter than one episode of each of the {config.n_envs} envs; "
            f"raised to {needed} (= {config.n_envs} x {episode_steps} steps)",
            file=sys.stderr,
        )
        return needed
    return starts


def _check_jax_run(algo: str, init_from: Any, residual: Any, resume: Any) -> None:
    """``ValueError`` for what an SBX run cannot do, naming it, before anything is built."""
    if algo not in JAX_ALGOS:
        raise ValueError(f"--jax trains SBX's off-policy algorithms {list(JAX_ALGOS)}, got {algo!r}: PPO runs "
                         "faster on torch here (docs/training.md)")  # fmt: skip
    if resume is not None:
        raise ValueError("a --jax run cannot be resumed: SBX's model.zip loads only by unpickling it")
    for given, what in ((init_from, "--init-from"), (residual, "--residual")):
        if given is not None:
            raise ValueError(f"{what} starts from torch weights: it does not combine with --jax")
    if importlib.util.find_spec("sbx") is None:
        raise ValueError('--jax needs sbx-rl, which is not installed: pip install "cfr-gym[jax]"')


def _make_model(config: TrainConfig, venv: Any, seed: int, tensorboard: str | None, jax: bool = False) -> Any:
    import numpy as np
    import stable_baselines3 as sb3
    from stable_baselines3.common.noise import NormalActionNoise

    kwargs = dict(config.algo_kwargs)
    if kwargs.get("replay_buffer_class") == "HerReplayBuffer":
        from stable_baselines3 import HerReplayBuffer

        kwargs["replay_buffer_class"] = HerReplayBuffer
    if config.noise_std is not None:
        dim = venv.action_space.shape[0]
        kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), config.noise_std * np.ones(dim))
    algo_cls: type[BaseAlgorithm]
    if jax:
        os.environ.setdefault("XLA_FLAGS", XLA_ONE_THREAD)  # read when JAX first starts
        import sbx

        algo_cls = getattr(sbx, config.algo.upper())
        return algo_cls(config.policy, venv, seed=seed, tensorboard_log=tensorboard, verbose=0, **kwargs)
    if config.algo == "tqc":
        from sb3_contrib import TQC

        algo_cls = TQC
    else:
        algo_cls = getattr(sb3, config.algo.upper())
    return algo_cls(config.policy, venv, seed=seed, tensorboard_log=tensorboard, device="cpu", verbose=0, **kwargs)


def _export_on_new_best(
    env_id: str, env_kwargs: dict[str, Any], folder: Path, residual: dict[str, Any] | None = None
) -> Any:
    """A callback for EvalCallback: export the new best model with the normalisation it was evaluated with."""
    from stable_baselines3.common.callbacks import BaseCallback

    from cfr_gym.agents.safe_io import export_policy

    class ExportBest(BaseCallback):
        def _on_step(self) -> bool:
            normalizer = self.model.get_vec_normalize_env()
            extra = {"training": {"timesteps_at_export": int(self.model.num_timesteps), "kind": "best by evaluation"}}
            export_policy(self.model, normalizer, env_id, env_kwargs, folder, extra, residual)
            if normalizer is not None:  # best_model.zip's own statistics, beside it (not the end-of-run ones)
                normalizer.save(str(folder.parent / BEST_STATISTICS_FILE))
            return True

    return ExportBest()


def next_run_folder(out_dir: str | Path, env_id: str, algo: str) -> Path:
    """``out_dir/<env>_<algo>_<n>`` with ``n`` one more than the highest existing run (1 for the first)."""
    parent = Path(out_dir)
    prefix = f"{env_id}_{algo}_"
    numbers = [int(p.name[len(prefix) :]) for p in parent.glob(prefix + "*") if p.name[len(prefix) :].isdigit()]
    return parent / f"{prefix}{max(numbers, default=0) + 1}"


def _claim_run_folder(out_dir: str | Path, env_id: str, algo: str) -> Path:
    """A new, empty run folder (the next number; a run started at the same moment takes the one after)."""
    while True:
        run = next_run_folder(out_dir, env_id, algo)
        try:
            run.mkdir(parents=True)  # exist_ok=False: never two runs in one folder
            return run
        except FileExistsError:
            continue


def steps_per_collection(model: Any) -> int | None:
    """Environment steps [steps, summed over the envs] between two of ``model``'s checks of the total.

    SB3 stops learning only between collections: PPO collects whole rollouts of ``n_steps`` per env;
    SAC, TD3 and TQC collect ``train_freq`` steps per env. None when ``train_freq`` counts episodes
    (their length is not known in advance).
    """
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.type_aliases import TrainFrequencyUnit

    if isinstance(model, OnPolicyAlgorithm):
        return int(model.n_steps) * int(model.n_envs)
    if model.train_freq.unit != TrainFrequencyUnit.STEP:
        return None
    return int(model.train_freq.frequency) * int(model.n_envs)


def collection_text(model: Any) -> str:
    """``steps_per_collection`` spelt out, e.g. ``n_steps x n_envs = 512 x 32 = 16,384 steps``."""
    per = steps_per_collection(model)
    if hasattr(model, "n_steps"):
        return f"n_steps x n_envs = {model.n_steps} x {model.n_envs} = {per:,} steps"
    return f"train_freq x n_envs = {model.train_freq.frequency} x {model.n_envs} = {per:,} steps"


def planned_timesteps(model: Any, requested: int) -> int:
    """``requested`` environment steps rounded up to whole collections (what ``model.learn`` runs)."""
    per = steps_per_collection(model)
    if per is None:
        return requested
    return -(-requested // per) * per


def plain_value(value: Any) -> Any:
    """``value`` as YAML and JSON hold it: numbers, text, booleans, None, lists and mappings of them
    as they are; anything else (a schedule, a class, a non-finite number, which JSON lacks) as its ``repr``."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list | tuple):
        return [plain_value(v) for v in value]
    if isinstance(value, dict) and all(isinstance(k, str) for k in value):
        return {k: plain_value(v) for k, v in value.items()}
    return repr(value)


def train(
    env_id: str,
    algo: str,
    timesteps: int | None = None,
    seed: int = 0,
    config_file: str | Path | None = None,
    her: bool = False,
    out_dir: str | Path = "runs",
    eval_episodes: int = 16,
    eval_every: int = 100_000,
    progress_bar: bool = True,
    init_from: str | Path | None = None,
    critic_warmup_steps: int = 100_000,
    curriculum: bool | CurriculumSpec | None = None,
    progress_every: float = 30.0,
    progress_stream: TextIO | None = None,
    residual: str | None = None,
    residual_scale: float = 0.3,
    residual_fade: float | None = None,
    cost_budget: float | None = None,
    cost_learning_rate: float = 0.05,
    cost_per: str = "episode",
    jax: bool = False,
    _resume: ResumeRecord | None = None,
) -> Path:
    """Train ``algo`` on ``env_id``; returns the run folder (a new one: see :func:`next_run_folder`).

    ``residual``: train a bounded correction to that reference law (``indiveri``, ...; see
    :class:`cfr_gym.agents.residual.ResidualPolicyWrapper`, ``residual_scale`` its scale) instead
    of a policy from scratch; the envs are then single envs in SB3's ``DummyVecEnv`` (the law runs
    per env), and ``policy/`` loads as the whole controller (base law plus correction). The actor
    is frozen for the first ``critic_warmup_steps`` while the critic learns the law's returns.
    ``residual_fade`` [m] (parking): the correction fades out inside that distance of the goal,
    the law keeping its own final approach (:mod:`cfr_gym.evaluation.residual_policy`).

    ``cost_budget`` (PPO): train under the constraint ``mean episode cost <= cost_budget`` (the
    summed ``info["cost"]``, steps above mu N; at 20 Hz 20 is 1 s) by a Lagrange multiplier
    (:mod:`cfr_gym.agents.constrained`, dual step ``cost_learning_rate``); ``config.yml`` records
    the multiplier's history. ``cost_per="step"``: the constraint is ``mean cost per step <=
    cost_budget`` instead, the budget a fraction of the steps in [0, 1] (0.01: 1 % of the time above mu N).

    ``jax`` (``sac``, ``td3``, ``tqc``): train with SBX, SB3's API on JAX (``pip install
    "cfr-gym[jax]"``), instead of SB3's torch; the same configs, curriculum, HER, evaluation and
    exported policy folder. Its jitted updates pay off with ``train_freq`` = ``gradient_steps`` > 1
    (docs/training.md). Not with ``init_from``, ``residual`` or a resume (a torch warm start; SBX's
    ``model.zip`` loads only by unpickling).

    A run stopped with Ctrl-C is saved and marked (``config.yml`` says ``interrupted: true``);
    :func:`resume_training` continues it to its planned steps (``cfr-gym train --resume RUN``).

    ``timesteps`` (default: the config's ``n_timesteps``) is rounded up to whole collections
    (:func:`planned_timesteps`: PPO's ``n_steps x n_envs``, the off-policy ``train_freq x n_envs``),
    said once on stderr when that changes it; ``config.yml`` records ``n_timesteps`` (requested),
    ``timesteps_planned`` and ``timesteps_done``, ``summary.json`` ``timesteps_requested`` and
    ``timesteps`` (done).

    ``init_from``: a shipped PPO policy to start from, a folder or a shipped agent's name (``ppo_parking``,
    ``ppo_parking@1``; see :func:`cfr_gym.agents.locate.policy_folder_path`): its actor and observation
    statistics, the actor frozen for the first ``critic_warmup_steps`` while the critic learns (see
    :mod:`cfr_gym.agents.warm_start`).

    ``curriculum`` (parking only; see :func:`resolve_curriculum`): a success curriculum
    (:class:`cfr_gym.agents.curriculum.SuccessCurriculum`) tightens the training envs' success test
    to the env's own as the agent succeeds; the evaluation keeps the env's own test throughout.
    ``config.yml`` records the spec and the stages entered (``curriculum``), ``summary.json`` the
    stages entered (``curriculum_history``).

    ``progress_bar``: show progress on ``progress_stream`` (default stderr;
    :class:`cfr_gym.agents.progress.TrainingProgress`): a bar with the rolling success rate and
    env-steps/s on a terminal, else a plain line every ``progress_every`` [s] and one at the end.
    At the end ``learning_curve.png`` (:func:`cfr_gym.agents.curves.plot_run`) plots the
    evaluations against environment steps, with the CPU-seconds (``time.process_time()``) that
    ``summary.json`` records (``cpu_seconds``, ``evaluation_cpu_seconds``).
    """
    import torch
    from stable_baselines3.common.callbacks import EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    from cfr_gym.envs.sb3 import make_sb3_vec_env

    if jax:
        _check_jax_run(algo, init_from, residual, _resume)
    if her:
        if algo == "ppo":
            raise ValueError("HER needs an off-policy algorithm: use --algo sac, td3 or tqc")
        goal_id = task_of(env_id).goal_env_id
        if goal_id is None:
            raise ValueError(f"--her needs a goal-conditioned env; {env_id} has none (CFRParking-v1 has)")
        env_id = goal_id
    from cfr_gym.agents.progress import EvaluationClock, TrainingProgress, check_every

    check_every(progress_every)
    config = load_config(env_id, algo, config_file)
    spec = resolve_curriculum(config, curriculum)
    if timesteps is not None:
        config.n_timesteps = int(timesteps)
    if config.algo_kwargs.get("replay_buffer_class") == "HerReplayBuffer":
        config.algo_kwargs["learning_starts"] = her_learning_starts(
            config, int(config.env_kwargs.get("max_episode_steps", task_of(env_id).max_episode_steps))
        )
    torch.set_num_threads(1)  # the simulator is batched already; one thread per run trains fastest on 2 cores
    if residual_fade is not None and residual is None:
        raise ValueError("residual_fade fades the correction of a residual run: give residual (the base law) too")
    if residual is not None:
        from cfr_gym.agents.residual import make_residual_vec_env

        if her:
            raise ValueError("--residual corrects a law on the Box-observation env: it does not combine with --her")
        residual_spec: dict[str, Any] = {"base": residual, "scale": float(residual_scale), "observe_base_action": True}
        if residual_fade is not None:  # only where set: a record without it keeps its old hash
            residual_spec["fade_distance"] = float(residual_fade)
        residual_record: dict[str, Any] | None = residual_spec
        venv = make_residual_vec_env(env_id, config.n_envs, seed, residual, residual_scale, residual_fade,
                                     **config.env_arguments())  # fmt: skip
        eval_env = make_residual_vec_env(env_id, min(eval_episodes, 16), seed + EVAL_SEED_OFFSET, residual,
                                         residual_scale, residual_fade, **config.env_arguments())  # fmt: skip
    else:
        residual_record = None
        venv = make_sb3_vec_env(env_id, config.n_envs, seed=seed, **config.env_arguments())
        eval_env = make_sb3_vec_env(env_id, min(eval_episodes, 16), seed=seed + EVAL_SEED_OFFSET,
                                    **config.env_arguments())  # fmt: skip
    penalty = None
    if cost_per not in COST_PER:
        raise ValueError(f"cost_per must be one of {COST_PER}, got {cost_per!r}")
    if cost_per == "step" and cost_budget is not None and not 0.0 <= cost_budget <= 1.0:
        raise ValueError(f"a per-step cost budget is a fraction of the steps in [0, 1], got {cost_budget!r}")
    if cost_budget is not None:
        from cfr_gym.agents.constrained import CostPenaltyVecEnv, LagrangeMultiplier

        if algo != "ppo":
            raise ValueError(f"--cost-budget trains with a Lagrange multiplier on PPO's rollouts; {algo} is off-policy")
        start = 0.0 if _resume is None else float(_resume.cost_multiplier or 0.0)
        penalty = CostPenaltyVecEnv(venv, LagrangeMultiplier(cost_budget, cost_learning_rate, initial=start))
        venv = penalty  # under VecNormalize: the normalised reward is the penalised one
        # the evaluation env is wrapped alike (SB3 syncs the normalisation along matching wrapper chains), with
        # a multiplier that stays 0: its returns are the task's, unpenalised
        eval_env = CostPenaltyVecEnv(eval_env, LagrangeMultiplier(cost_budget, cost_learning_rate))
    if config.normalize:
        options = {"norm_obs": True, "norm_reward": True, "gamma": config.algo_kwargs.get("gamma", 0.99),
                   **config.normalize_kwargs}  # fmt: skip
        venv = VecNormalize(venv, **options)
        eval_env = VecNormalize(eval_env, **{**options, "norm_reward": False}, training=False)
    model = _make_model(config, venv, seed, None, jax)  # everything that can refuse the config runs before the folder
    if config.initial_action_mean is not None:
        set_initial_action_mean(model, config.initial_action_mean)
    if _resume is not None:
        _resume.restore_model(model, venv if config.normalize else None)
    started_from = None
    callbacks: list[BaseCallback] = []
    if penalty is not None:
        from cfr_gym.agents.constrained import LagrangianCallback

        callbacks.append(LagrangianCallback(penalty, per_step=cost_per == "step"))
    if residual is not None:
        from cfr_gym.agents.warm_start import critic_warmup

        # the correction starts at zero (the law); an untrained critic's noisy advantages would pull it off
        callbacks.append(critic_warmup(critic_warmup_steps))
    if init_from is not None and _resume is not None:
        started_from = _resume.init_from  # the weights come from the saved model; the critic warm-up is over
    elif init_from is not None:
        from cfr_gym.agents.warm_start import critic_warmup, warm_start

        started_from = warm_start(model, venv if config.normalize else None, init_from, env_id)
        callbacks.append(critic_warmup(critic_warmup_steps))
    schedule = None
    if spec is not None:
        from cfr_gym.agents.curriculum import SuccessCurriculum

        schedule = SuccessCurriculum(spec, verbose=1, state=None if _resume is None else _resume.curriculum_state)
        callbacks.append(schedule)  # on the training env only: the EvalCallback's keeps its test
    # a failed setup leaves no empty run folder behind
    run = _claim_run_folder(out_dir, env_id, algo) if _resume is None else _resume.run
    model.tensorboard_log = str(run / "tb")
    if importlib.util.find_spec("tensorboard") is None:
        print('TensorBoard logs skipped: tensorboard is not installed (pip install "cfr-gym[train]")', file=sys.stderr)
        model.tensorboard_log = None
    previous = ([], 0.0) if _resume is None else (_resume.evaluation_cpu_seconds, _resume.cpu_seconds)
    clock = EvaluationClock(*previous)
    callback = EvalCallback(
        eval_env,
        n_eval_episodes=eval_episodes,
        eval_freq=max(1, eval_every // config.n_envs),
        best_model_save_path=str(run),
        log_path=str(run),
        callback_on_new_best=_export_on_new_best(env_id, config.env_kwargs, run / "best_policy", residual_record),
        callback_after_eval=clock,
        deterministic=True,
        verbose=0,
    )
    if _resume is not None:
        _resume.restore_evaluations(callback)
    requested = config.n_timesteps
    planned = planned_timesteps(model, requested) if _resume is None else _resume.planned
    if planned != requested and _resume is None:
        print(f"training runs whole collections of {collection_text(model)}: {requested:,} steps requested, "
              f"{planned:,} will run", file=sys.stderr)  # fmt: skip
    progress = []
    if progress_bar:  # the rounded total keeps the progress and the learning-rate schedules in step with what runs
        progress.append(TrainingProgress(planned, progress_every, progress_stream, curriculum=schedule))
    started, cpu_started = time.perf_counter(), time.process_time()
    before_wall, before_cpu = (0.0, 0.0) if _resume is None else (_resume.wall_seconds, _resume.cpu_seconds)
    interrupted = False
    try:
        # resumed: learn() adds the steps to num_timesteps, so the schedules run on to the same total
        model.learn(planned - int(model.num_timesteps), callback=[*callbacks, callback, *progress],
                    reset_num_timesteps=_resume is None)  # fmt: skip
    except KeyboardInterrupt:  # Ctrl-C: the model so far is saved like a finished one, and marked
        interrupted = True
        for shown in progress:
            shown.close("interrupted")
    wall = before_wall + time.perf_counter() - started
    cpu = before_cpu + time.process_time() - cpu_started
    model.save(run / "model.zip")
    normalizer = venv if config.normalize else None
    if normalizer is not None:
        normalizer.save(str(run / "vecnormalize.pkl"))
    resolved = {
        "env_id": env_id,
        "algo": algo,
        "seed": seed,
        "n_envs": config.n_envs,
        "n_timesteps": requested,
        "timesteps_planned": planned,
        "policy": config.policy,
        "normalize": config.normalize,
        "env_kwargs": config.env_kwargs,
        "algo_kwargs": {k: plain_value(v) for k, v in config.algo_kwargs.items()},
        "wall_seconds": round(wall, 1),
        "cpu_seconds": round(cpu, 1),
        "interrupted": interrupted,
        "timesteps_done": int(model.num_timesteps),
    }
    if schedule is not None:
        resolved["curriculum"] = {**schedule.spec.record(), "history": schedule.history}
    if config.initial_action_mean is not None:
        resolved["initial_action_mean"] = config.initial_action_mean
    if residual_record is not None:
        resolved["residual"] = residual_record
        resolved["critic_warmup_steps"] = critic_warmup_steps
    resolved["library"] = "sbx" if jax else "stable-baselines3"
    if penalty is not None:
        multiplier = penalty.multiplier
        resolved["cost_constraint"] = {"budget": multiplier.budget, "per": cost_per,
                                       "learning_rate": multiplier.learning_rate, "multiplier": multiplier.value,
                                       "history": [list(h) for h in multiplier.history]}  # fmt: skip
    if _resume is not None:
        resolved["resumed_from_steps"] = [*_resume.resumed_from_steps, _resume.done]
    if started_from is not None:
        resolved["init_from"] = {**started_from, "critic_warmup_steps": critic_warmup_steps}
    (run / "config.yml").write_text(yaml.safe_dump(resolved, sort_keys=False))
    from cfr_gym.agents.safe_io import export_policy

    export_policy(model, normalizer, env_id, config.env_kwargs, run / "policy", {"training": resolved},
                  residual_record)  # fmt: skip
    summary: dict[str, Any] = {
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        "timesteps_requested": requested,
        "timesteps": int(model.num_timesteps),
        "evaluation_cpu_seconds": clock.cpu_seconds,  # one per evaluation of evaluations.npz
    }
    if schedule is not None:
        summary["curriculum_history"] = schedule.history
    (run / "summary.json").write_text(json.dumps(summary))
    _write_learning_curve(run, env_id, algo, seed, clock.cpu_seconds, schedule, quiet=interrupted)
    record = run / RESUME_FILE
    if interrupted and jax:
        raise TrainingInterrupted(run, int(model.num_timesteps), planned, resumable=False)
    if interrupted:
        ResumeRecord.write(run, config_file, config, seed, requested, planned, model, eval_episodes, eval_every,
                           spec, schedule, resolved, summary, critic_warmup_steps, init_from)  # fmt: skip
        raise TrainingInterrupted(run, int(model.num_timesteps), planned)
    if record.exists():
        record.unlink()  # finished: nothing left to resume
    return run


RESUME_FILE = "resume.json"
"""What an interrupted run needs to continue (written beside ``model.zip`` at Ctrl-C)."""
RESUME_VERSION = 1
#: fields a record written before they existed may lack (the dataclass gives their default)
OPTIONAL_RESUME_FIELDS = ("cost_per",)
#: what a cost budget is per: the mean episode cost (steps above mu N) or the mean cost per step (a rate)
COST_PER = ("episode", "step")


@dataclass
class ResumeRecord:
    """An interrupted run's own record of how to continue it (``resume.json``; :func:`resume_training`).

    Nothing in it is code: the model's weights are read with ``torch.load(weights_only=True)``
    (SB3's ``set_parameters``), the normalisation statistics through the restricted unpickler
    (:func:`cfr_gym.evaluation.model_files.load_statistics`), the hyperparameters again from the
    same config file, refused if that file changed since (its SHA-256 is recorded).
    """

    run: Path
    env_id: str
    algo: str
    seed: int
    config_file: str
    config_sha256: str
    timesteps: int
    planned: int
    done: int
    eval_episodes: int
    eval_every: int
    curriculum: dict[str, Any] | None
    curriculum_state: dict[str, Any] | None
    evaluation_cpu_seconds: list[float]
    cpu_seconds: float
    wall_seconds: float
    init_from: dict[str, Any] | None
    critic_warmup_steps: int
    resumed_from_steps: list[int]
    residual: dict[str, Any] | None
    cost_budget: float | None
    cost_learning_rate: float
    cost_multiplier: float | None
    cost_per: str = "episode"

    @staticmethod
    def write(run: Path, config_file: Any, config: TrainConfig, seed: int, requested: int, planned: int, model: Any,
              eval_episodes: int, eval_every: int, spec: Any, schedule: Any, resolved: dict[str, Any],
              summary: dict[str, Any], critic_warmup_steps: int, init_from: Any) -> None:  # fmt: skip
        default = HYPERPARAMS / f"{config.algo}.yml"
        file = config_file_path(config_file, "hyperparameter file") if config_file else default
        record = {
            "format": "cfr-gym-resume",
            "version": RESUME_VERSION,
            "env_id": config.env_id,
            "algo": config.algo,
            "seed": seed,
            "config_file": str(file.resolve()),
            "config_sha256": sha256(file),
            "timesteps": requested,
            "planned": planned,
            "done": int(model.num_timesteps),
            "eval_episodes": eval_episodes,
            "eval_every": eval_every,
            "curriculum": None if spec is None else spec.record(),
            "curriculum_state": None if schedule is None or schedule.schedule is None else schedule.schedule.state(),
            "evaluation_cpu_seconds": summary["evaluation_cpu_seconds"],
            "cpu_seconds": summary["cpu_seconds"],
            "wall_seconds": summary["wall_seconds"],
            "init_from": None if init_from is None else resolved.get("init_from"),
            "critic_warmup_steps": critic_warmup_steps,
            "resumed_from_steps": resolved.get("resumed_from_steps", []),
            "residual": resolved.get("residual"),
            "cost_budget": (resolved.get("cost_constraint") or {}).get("budget"),
            "cost_learning_rate": (resolved.get("cost_constraint") or {}).get("learning_rate", 0.05),
            "cost_multiplier": (resolved.get("cost_constraint") or {}).get("multiplier"),
            "cost_per": (resolved.get("cost_constraint") or {}).get("per", "episode"),
        }
        (run / RESUME_FILE).write_text(json.dumps(record, indent=2) + "\n")

    @classmethod
    def read(cls, run: str | Path) -> ResumeRecord:
        """The record of the interrupted run folder ``run``; ``ValueError`` naming what is missing or changed."""
        folder = Path(run)
        file = folder / RESUME_FILE
        if not folder.is_dir():
            raise ValueError(f"--resume {str(run)!r}: no such run folder")
        if not file.is_file():
            done = (folder / "summary.json").is_file()
            raise ValueError(f"--resume {str(run)!r}: " + ("the run finished; nothing to resume" if done else
                             f"no {RESUME_FILE} (only a run stopped with Ctrl-C can be resumed)"))  # fmt: skip
        try:
            data = json.loads(file.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
            raise ValueError(f"{file}: cannot be read as JSON ({err})") from None
        kind = (data.get("format"), data.get("version")) if isinstance(data, dict) else None
        if kind != ("cfr-gym-resume", RESUME_VERSION):
            raise ValueError(f"{file}: not a cfr-gym resume record of version {RESUME_VERSION}")
        for name in ("model.zip",):
            if not (folder / name).is_file():
                raise ValueError(f"--resume {str(run)!r}: {name} is missing")
        names = [f.name for f in fields(cls) if f.name != "run"]
        missing = [n for n in names if n not in data and n not in OPTIONAL_RESUME_FIELDS]
        if missing:
            raise ValueError(f"{file}: field(s) {missing} missing")
        record = cls(run=folder, **{n: data[n] for n in names if n in data})
        if not isinstance(record.done, int) or not isinstance(record.planned, int) or not 0 <= record.done:
            raise ValueError(f"{file}: 'done' and 'planned' must be whole numbers of steps")
        if record.done >= record.planned:
            raise ValueError(f"--resume {str(run)!r}: all {record.planned:,} planned steps ran; nothing to resume")
        config = Path(str(record.config_file))
        if not config.is_file():
            raise ValueError(f"--resume {str(run)!r}: its hyperparameter file {record.config_file} is gone")
        if sha256(config) != record.config_sha256:
            raise ValueError(f"--resume {str(run)!r}: its hyperparameter file {record.config_file} changed since "
                             "the run began; restore it or start a new run")  # fmt: skip
        return record

    def restore_model(self, model: Any, normalizer: Any) -> None:
        """The saved weights (and optimiser state) into ``model``, the saved statistics into ``normalizer``."""
        from cfr_gym.evaluation.model_files import load_statistics

        model.set_parameters(str(self.run / "model.zip"), exact_match=True, device="cpu")  # weights_only loading
        model.num_timesteps = self.done
        if normalizer is not None:
            statistics_file = self.run / "vecnormalize.pkl"
            if not statistics_file.is_file():
                raise ValueError(f"--resume {str(self.run)!r}: vecnormalize.pkl is missing (the config normalises)")
            saved = load_statistics(statistics_file)
            normalizer.obs_rms, normalizer.ret_rms = saved.obs_rms, saved.ret_rms

    def restore_evaluations(self, callback: Any) -> None:
        """The evaluations so far into ``callback`` (SB3's EvalCallback), so that ``evaluations.npz`` and
        the best model continue them instead of starting over."""
        import numpy as np

        file = self.run / "evaluations.npz"
        if not file.is_file():
            return
        with np.load(file, allow_pickle=False) as saved:
            callback.evaluations_timesteps = [int(t) for t in saved["timesteps"]]
            callback.evaluations_results = [list(r) for r in saved["results"]]
            callback.evaluations_length = [list(r) for r in saved["ep_lengths"]]
            if "successes" in saved:
                callback.evaluations_successes = [list(r) for r in saved["successes"]]
        if callback.evaluations_results:
            callback.best_mean_reward = float(max(np.mean(r) for r in callback.evaluations_results))


def resume_training(
    run: str | Path, progress_bar: bool = True, progress_every: float = 30.0, progress_stream: TextIO | None = None
) -> Path:
    """Continue the run folder ``run``, stopped with Ctrl-C, to its planned steps; returns ``run``.

    Everything is as it was when the run stopped: the hyperparameters (from the same file), the
    seed, the weights and optimiser state, the normalisation statistics, the evaluations, the
    curriculum's stage, the CPU-seconds. What is not restored: the random state of the envs and of
    the sampler (a resumed run is a valid continuation, not a bit-for-bit replay of an uninterrupted
    one) and the partial collection under way at Ctrl-C (collected again). ``config.yml`` records
    ``resumed_from_steps``.
    """
    from cfr_gym.agents.curriculum import CurriculumSpec

    record = ResumeRecord.read(run)
    curriculum = None if record.curriculum is None else CurriculumSpec.from_config(record.curriculum)
    return train(record.env_id, record.algo, timesteps=record.timesteps, seed=record.seed,
                 config_file=record.config_file, out_dir=record.run.parent, eval_episodes=record.eval_episodes,
                 eval_every=record.eval_every, progress_bar=progress_bar,
                 init_from=None if record.init_from is None else "resumed",
                 critic_warmup_steps=record.critic_warmup_steps, curriculum=curriculum if curriculum else False,
                 progress_every=progress_every, progress_stream=progress_stream,
                 residual=None if record.residual is None else record.residual["base"],
                 residual_scale=0.3 if record.residual is None else record.residual["scale"],
                 residual_fade=None if record.residual is None else record.residual.get("fade_distance"),
                 cost_budget=record.cost_budget, cost_learning_rate=record.cost_learning_rate, cost_per=record.cost_per,
                 _resume=record)  # fmt: skip


def _write_learning_curve(
    run: Path, env_id: str, algo: str, seed: int, cpu_seconds: list[float], schedule: Any, quiet: bool
) -> None:
    """``learning_curve.png`` of the run's evaluations; where it cannot be drawn, a line on stderr saying why
    (none with ``quiet``: after Ctrl-C the one line is the interruption's)."""
    from cfr_gym.agents.curves import RUN_CURVE_FILE, evaluation_curve, plot_run

    if importlib.util.find_spec("matplotlib") is None:
        if not quiet:
            print(f'{RUN_CURVE_FILE} skipped: matplotlib is not installed (pip install "cfr-gym[train]")',
                  file=sys.stderr)  # fmt: skip
        return
    try:
        curve = evaluation_curve(run)
    except ValueError as why:
        if not quiet:
            print(f"{RUN_CURVE_FILE} skipped: {why}", file=sys.stderr)
        return
    marks = [entry["timestep"] for entry in schedule.history[1:]] if schedule is not None else []
    title = f"{env_id} {algo} seed {seed}: evaluation on held-back starts"
    plot_run(curve, run / RUN_CURVE_FILE, title, cpu_seconds, marks)


class TrainingInterrupted(KeyboardInterrupt):
    """Ctrl-C during ``cfr-gym train``: the model so far was saved in ``run`` (``config.yml`` says
    ``interrupted: true``) after ``done`` of ``planned`` environment steps."""

    def __init__(self, run: Path, done: int, planned: int, resumable: bool = True) -> None:
        super().__init__(f"interrupted after {done} of {planned} steps; saved in {run}")
        self.run, self.done, self.planned, self.resumable = run, done, planned, resumable
