"""Where the package data is: the shipped agents and the hyperparameter files, by name.

A checkout keeps them in ``agents/shipped/`` and ``agents/hyperparams/``; a wheel installs them as
package data under ``cfr_gym/agents/`` in site-packages, where no checkout path reaches. These
functions find them in either, so a command or a script names a shipped agent (``ppo_parking``,
``ppo_parking@1``) or a hyperparameter file (``ppo.yml``, ``ppo_finetune``) instead of a path::

    from cfr_gym.agents import hyperparams_path, shipped_path

    shipped_path("ppo_parking")       # the agent's folder (model card, family.json, seed_<n>/)
    shipped_path("ppo_parking@1")     # the policy folder of training seed 1
    hyperparams_path("ppo_finetune")  # .../cfr_gym/agents/hyperparams/ppo_finetune.yml

``cfr-gym agents`` lists both; ``cfr-gym agents --path NAME`` prints one path.
"""

from __future__ import annotations

from pathlib import Path

from cfr_gym.evaluation.array_policy import shipped_dir, shipped_families, shipped_family_and_seed, split_seed

HYPERPARAMS_SUFFIX = ".yml"


def hyperparams_dir() -> Path:
    """The folder of the packaged hyperparameter files (``agents/hyperparams`` in a checkout)."""
    return Path(__file__).resolve().parent / "hyperparams"


def hyperparams_files() -> dict[str, Path]:
    """File name (``ppo.yml``) -> path of every packaged hyperparameter file, sorted by name."""
    folder = hyperparams_dir()
    if not folder.is_dir():
        raise ValueError(f"the hyperparameter files' folder {folder} is missing: the installation is incomplete")
    return {file.name: file for file in sorted(folder.glob(f"*{HYPERPARAMS_SUFFIX}")) if file.is_file()}


def hyperparams_path(name: str) -> Path:
    """The packaged hyperparameter file ``name``: an algorithm or file name, ``ppo`` or ``ppo.yml``.

    ``ValueError`` naming ``name`` and the packaged files when there is none of that name.
    """
    files = hyperparams_files()
    file_name = name if name.endswith(HYPERPARAMS_SUFFIX) else name + HYPERPARAMS_SUFFIX
    if file_name not in files:
        raise ValueError(f"no packaged hyperparameter file {name!r}; packaged: {', '.join(files)}")
    return files[file_name]


def shipped_path(name: str) -> Path:
    """The folder of shipped agent ``name`` (its model card, ``family.json`` and one folder per training
    seed; :func:`~cfr_gym.evaluation.array_policy.load_policy` reads it as the default seed), or with
    ``name@seed`` the policy folder of that training seed.

    ``ValueError`` naming ``name`` and the shipped agents (or the agent's seeds) when there is none.
    """
    family, seed = shipped_family_and_seed(name, noun="agent")
    return family.folder if seed is None else family.seeds[seed]


def package_data_path(name: str) -> Path:
    """``name`` as a shipped agent (``ppo_parking``, ``ppo_parking@1``) or a hyperparameter file (``ppo.yml``,
    ``ppo``); ``ValueError`` listing both kinds when it is neither."""
    family_name, _ = split_seed(name)
    if family_name in shipped_families():
        return shipped_path(name)
    try:
        return hyperparams_path(name)
    except ValueError:
        raise ValueError(
            f"{name!r} is neither a shipped agent ({', '.join(sorted(shipped_families()))}) nor a packaged "
            f"hyperparameter file ({', '.join(hyperparams_files())})"
        ) from None


def config_file_path(value: str | Path, option: str = "config_file") -> Path:
    """A hyperparameter file given as a path, or by the name of a packaged one (``ppo_finetune.yml``).

    A file that exists at ``value`` is the user's and wins; a bare name that is no file here is looked
    up among the packaged files; anything else is refused naming ``option`` and the packaged files.
    """
    path = Path(value)
    if path.is_file():
        return path
    if path.name == str(value):  # a bare name, no folder: the packaged file of that name
        try:
            return hyperparams_path(str(value))
        except ValueError:
            pass
    raise ValueError(
        f"{option} {str(value)!r}: no such file, and no packaged hyperparameter file of that name "
        f"(packaged: {', '.join(hyperparams_files())})"
    )


def policy_folder_path(value: str | Path, option: str = "init_from") -> Path:
    """A shipped-format policy folder given as a path, or by the name of a shipped agent (``ppo_parking``,
    ``ppo_parking@1``).

    A folder that exists at ``value`` is the user's and wins; a bare name that is no folder here is
    looked up among the shipped agents; anything else is refused naming ``option`` and the shipped agents.
    """
    path = Path(value)
    if path.is_dir():
        return path
    families = shipped_families()
    if path.name == str(value) and split_seed(str(value))[0] in families:
        return shipped_path(str(value))
    raise ValueError(
        f"{option} {str(value)!r}: no such folder, and no shipped agent of that name "
        f"(shipped: {', '.join(sorted(families))}; a seed as NAME@SEED)"
    )


__all__ = [
    "config_file_path",
    "hyperparams_dir",
    "hyperparams_files",
    "hyperparams_path",
    "package_data_path",
    "policy_folder_path",
    "shipped_dir",
    "shipped_path",
]
