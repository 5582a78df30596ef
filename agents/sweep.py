"""Hyperparameter sweeps: Optuna with a database, rl-zoo3's samplers, cfr-gym's own training loop.

    cfr-gym sweep --env CFRParking-v1 --algo ppo --trials 50 --timesteps 500000 --out sweeps
    cfr-gym sweep ... --storage postgresql://user:pass@db-host/cfr   # several machines, one study
    cfr-gym sweep ... --journal /shared/cfr_sweep.log                # several machines, a shared file

Each trial takes the env's section of our hyperparameter file (``agents/hyperparams/<algo>.yml``,
or ``--config``), overrides it with what rl-zoo3's sampler for the algorithm draws
(``rl_zoo3.hyperparams_opt.HYPERPARAMS_SAMPLER``: the zoo's search space), writes that as an
ordinary config file (``<out>/trials/trial_<n>.yml``, so ``cfr-gym train --config`` reruns any trial)
and trains it with :func:`cfr_gym.agents.train.train` on the native batched simulator; the trial's
value is the mean reward of the run's last evaluation (held-back seeds, as ``cfr-gym train``
evaluates). ``python -m rl_zoo3.train -optimize`` is not used because the zoo builds its envs with
``make_vec_env`` (one Gymnasium env per robot) and has no hook for our batched ``VecEnv``.

The study lives in a database: by default SQLite in ``<out>/<study>.db`` (embedded, nothing to
start); ``--storage`` takes any SQLAlchemy URL (PostgreSQL, MySQL: every machine running the same
command with the same ``--study`` works on one study), ``--journal`` an Optuna journal file on a
shared file system. ``--trials N`` runs until the study holds N finished trials, so the same command
resumes an interrupted sweep and several machines share the count. A trial left running by a
killed process is marked failed after two missed heartbeats (database storage) and tried again once.
"""

from __future__ import annotations

import re
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any, cast

import yaml

if TYPE_CHECKING:
    import optuna

#: the algorithms whose rl-zoo3 sampler returns what a cfr-gym config holds (TD3's draws noise objects)
SWEEP_ALGOS = ("ppo", "sac")
HEARTBEAT_SECONDS = 60
#: what rl-zoo3's samplers read besides the trial: SAC's asks whether HER relabels (never in a sweep)
ZOO_ARGS: dict[str, Any] = {"using_her_replay_buffer": False, "her_kwargs": {}}
_IDENTIFIER = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def config_expression(value: Any) -> str:
    """``value`` written as a config expression that ``cfr_gym.agents.train`` reads back.

    Dicts become ``dict(key=value)``, torch activation classes ``nn.Name``, the rest their ``repr``
    (numbers, strings, lists, tuples, booleans, None); anything else raises ``ValueError``.
    """
    if isinstance(value, dict):
        keys = [k for k in value if not (isinstance(k, str) and _IDENTIFIER.match(k))]
        if keys:
            raise ValueError(f"config expression: dict key {keys[0]!r} is not a Python identifier")
        return "dict(" + ", ".join(f"{k}={config_expression(v)}" for k, v in value.items()) + ")"
    if isinstance(value, list):
        return "[" + ", ".join(config_expression(v) for v in value) + "]"
    if isinstance(value, tuple):
        inner = ", ".join(config_expression(v) for v in value)
        return f"({inner},)" if len(value) == 1 else f"({inner})"
    if isinstance(value, type) and value.__module__.startswith("torch.nn"):
        return f"nn.{value.__name__}"
    if value is None or isinstance(value, bool | int | float | str):
        return repr(value)
    raise ValueError(f"config expression: {value!r} ({type(value).__name__}) cannot be written to a config file")


def trial_section(base: Any, sampled: dict[str, Any]) -> dict[str, Any]:
    """A config file section: the resolved ``base`` (:class:`~cfr_gym.agents.train.TrainConfig`), overridden
    by the sampled hyperparameters (``policy_kwargs`` merged key by key, so e.g. ``log_std_init`` stays)."""
    kwargs = dict(base.algo_kwargs)
    for key, value in sampled.items():
        if key == "policy_kwargs":
            kwargs[key] = {**kwargs.get(key, {}), **value}
        else:
            kwargs[key] = value
    section: dict[str, Any] = {
        "n_envs": base.n_envs,
        "n_timesteps": base.n_timesteps,
        "policy": base.policy,
        "normalize": base.normalize,
        "env_kwargs": base.env_kwargs,
    }
    if base.noise_std is not None:
        section.update(noise_type="normal", noise_std=base.noise_std)
    if base.curriculum is not None:  # each trial trains with the base's curriculum
        section["curriculum"] = base.curriculum.record()
    for key, value in kwargs.items():
        if key in ("policy_kwargs", "replay_buffer_kwargs"):
            section[key] = config_expression(value)
        elif isinstance(value, type):
            section[key] = value.__name__  # e.g. replay_buffer_class: HerReplayBuffer
        else:
            section[key] = value.item() if hasattr(value, "item") else value
    return section


def storage_of(out_dir: Path, study: str, storage: str | None, journal: str | None) -> Any:
    """The Optuna storage: ``--journal`` file, ``--storage`` URL, or SQLite in ``out_dir/<study>.db``."""
    import optuna

    if storage is not None and journal is not None:
        raise ValueError("--storage and --journal exclude each other: give one place for the study")
    if journal is not None:
        from optuna.storages.journal import JournalFileBackend

        if not Path(journal).parent.is_dir():
            raise ValueError(f"--journal {str(journal)!r}: the folder {str(Path(journal).parent)!r} does not exist")
        return optuna.storages.JournalStorage(JournalFileBackend(str(journal)))
    url = storage or f"sqlite:///{(out_dir / f'{study}.db').resolve()}"
    try:
        with warnings.catch_warnings():  # heartbeats are "experimental" in Optuna since 2.9; chosen knowingly
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            # Optuna 4.9 renamed the callback that retries a trial whose process stopped sending heartbeats
            retry: dict[str, Any]
            if hasattr(optuna.storages, "RetryHeartbeatStaleTrialCallback"):
                stale = optuna.storages.RetryHeartbeatStaleTrialCallback(max_retry=1)
                retry = {"heartbeat_stale_trial_callback": stale}
            else:
                retry = {"failed_trial_callback": optuna.storages.RetryFailedTrialCallback(max_retry=1)}
            return optuna.storages.RDBStorage(url, heartbeat_interval=HEARTBEAT_SECONDS, **retry)
    except Exception as exc:  # SQLAlchemy's refusals of a URL (unknown dialect, missing driver, no server)
        message = " ".join(str(exc).split())
        raise ValueError(f"--storage {redacted(url)!r}: {redacted(message, url)}") from None


def redacted(text: str, url: str | None = None) -> str:
    """``text`` with the password of a database URL in it (or of ``url``) replaced by ``***``."""
    secrets = {match.group(1) for match in re.finditer(r"://[^/@:\s]*:([^@\s]+)@", url or text)}
    for secret in secrets:
        text = text.replace(secret, "***")
    return text


#: a study name: it names the SQLite file in --out, so it stays a plain file name
STUDY_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,127}")


def check_study_name(name: str) -> str:
    """``name`` if it is a plain file name (letters, digits, ``_ . -``; no path), else ``ValueError``."""
    if not STUDY_NAME.fullmatch(name) or ".." in name:
        raise ValueError(
            f"--study {name!r}: a study name may hold letters, digits, '_', '.' and '-' (no '/' or '..', at most "
            "128 characters): it names the study's file in --out"
        )
    return name


class _NamesDrawn:
    """A stand-in for an Optuna trial that answers each suggestion with its lowest choice and notes its name."""

    def __init__(self) -> None:
        self.names: list[str] = []

    def suggest_int(self, name: str, low: int, high: int, **_: Any) -> int:
        self.names.append(name)
        return low

    def suggest_float(self, name: str, low: float, high: float, **_: Any) -> float:
        self.names.append(name)
        return low

    def suggest_categorical(self, name: str, choices: Any) -> Any:
        self.names.append(name)
        return choices[0]

    def set_user_attr(self, key: str, value: Any) -> None:
        pass


def search_space(algo: str) -> list[str]:
    """The Optuna parameter names rl-zoo3's sampler for ``algo`` draws (what ``--fix`` may hold)."""
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER

    trial = _NamesDrawn()
    HYPERPARAMS_SAMPLER[algo](cast("optuna.Trial", trial), 2, 1, dict(ZOO_ARGS))  # it answers what they call
    return trial.names


def last_evaluation(run: Path) -> float:
    """The mean reward of the run's last evaluation (``evaluations.npz``, written by the EvalCallback)."""
    import numpy as np

    with np.load(run / "evaluations.npz") as data:
        results = data["results"]
    if results.size == 0:
        raise ValueError(f"{run}: no evaluation ran (timesteps below the evaluation interval)")
    return float(np.mean(results[-1]))


def finished_trials(study: Any) -> int:
    """How many of the study's trials finished (complete or pruned)."""
    from optuna.trial import TrialState

    return len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))


def run_sweep(
    env_id: str,
    algo: str,
    trials: int,
    timesteps: int,
    out_dir: str | Path = "sweeps",
    study_name: str | None = None,
    storage: str | None = None,
    journal: str | None = None,
    config_file: str | Path | None = None,
    seed: int = 0,
    eval_episodes: int = 16,
    eval_every: int | None = None,
    fixed: dict[str, Any] | None = None,
) -> Any:
    """Run trials until the study holds ``trials`` finished ones; returns the Optuna study.

    Args:
        env_id, algo: what to tune (``algo`` in :data:`SWEEP_ALGOS`).
        trials: the finished trials the study should hold (>= 1); reached already, nothing runs.
        timesteps: environment steps per trial (>= 1).
        out_dir: the trial configs (``trials/``), run folders (``runs/``) and the default SQLite file.
        study_name: default ``<env>_<algo>``.
        storage, journal: see :func:`storage_of`.
        config_file: the base hyperparameters (default ``agents/hyperparams/<algo>.yml``).
        seed: every trial's training seed (the same for all, so trials differ only in hyperparameters).
        eval_episodes, eval_every: the evaluation behind the value (default interval: ``timesteps``,
            one evaluation at the end).
        fixed: rl-zoo3 search-space parameters held at a value instead of sampled (``--fix``), by their
            Optuna names, e.g. ``{"n_steps_pow": 5, "net_arch": "tiny"}`` (Optuna's ``PartialFixedSampler``);
            a name the algorithm's sampler does not draw is refused.
    """
    import optuna
    from rl_zoo3.hyperparams_opt import HYPERPARAMS_SAMPLER

    from cfr_gym.agents.train import load_config, train

    if algo not in SWEEP_ALGOS:
        raise ValueError(f"--algo {algo!r}: sweeps support {SWEEP_ALGOS}")
    if trials < 1:
        raise ValueError(f"--trials must be >= 1, got {trials}")
    if timesteps < 1:
        raise ValueError(f"--timesteps must be >= 1, got {timesteps}")
    check_study_name(study_name or f"{env_id}_{algo}")
    base = load_config(env_id, algo, config_file)  # refuses an unknown env or file before anything starts
    base.n_timesteps = int(timesteps)
    out = Path(out_dir)
    (out / "trials").mkdir(parents=True, exist_ok=True)
    name = study_name or f"{env_id}_{algo}"
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    action_space = gym.make(env_id).action_space
    assert isinstance(action_space, gym.spaces.Box)  # every cfr-gym env acts in a Box
    n_actions = int(action_space.shape[0])
    sampler = HYPERPARAMS_SAMPLER[algo]
    fixed = dict(fixed or {})
    unknown = sorted(set(fixed) - set(search_space(algo)))
    if unknown:
        raise ValueError(f"--fix {unknown[0]!r}: rl-zoo3's {algo} sampler draws {', '.join(search_space(algo))}")
    sampler_of_study: optuna.samplers.BaseSampler = optuna.samplers.TPESampler(seed=seed)
    if fixed:
        with warnings.catch_warnings():  # "experimental" since Optuna 2.4, unchanged since
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            sampler_of_study = optuna.samplers.PartialFixedSampler(fixed, sampler_of_study)
    study = optuna.create_study(
        study_name=name,
        storage=storage_of(out, name, storage, journal),
        direction="maximize",
        sampler=sampler_of_study,
        load_if_exists=True,
    )

    def objective(trial: optuna.Trial) -> float:
        sampled = sampler(trial, n_actions, base.n_envs, dict(ZOO_ARGS))
        config = out / "trials" / f"trial_{trial.number}.yml"
        config.write_text(yaml.safe_dump({env_id: trial_section(base, sampled)}, sort_keys=False))
        trial.set_user_attr("config_file", str(config))
        run = train(env_id, algo, seed=seed, config_file=config, out_dir=out / "runs", eval_episodes=eval_episodes,
                    eval_every=eval_every or timesteps, progress_bar=False)  # fmt: skip
        trial.set_user_attr("run_folder", str(run))
        return last_evaluation(run)

    def enough(study: optuna.Study, _trial: Any) -> None:
        if finished_trials(study) >= trials:
            study.stop()

    if finished_trials(study) < trials:
        study.optimize(objective, callbacks=[enough], catch=())
    return study
