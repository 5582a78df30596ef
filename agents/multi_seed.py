"""One training run per seed: one after another here, or each a Ray task with its CPU reservation.

    cfr-gym train --env CFRParking-v1 --algo ppo --seeds 0-4                  # seeds 0..4, one by one
    cfr-gym train --env CFRParking-v1 --algo ppo --seeds 0,2,5 --backend ray  # three Ray tasks at once

Each seed is an ordinary :func:`cfr_gym.agents.train.train` run in its own numbered run folder
(``runs/<env>_<algo>_<n>/``, claimed atomically, so runs started at the same moment never share
one); its ``config.yml`` records its seed. On a cluster the run folders are written on the node that
ran the task: give ``--out`` a folder on a file system every node shares (NFS, a mounted bucket) to
find them all in one place.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

#: a training task lost with its worker or node runs again once (in a new run folder: the lost one's stays)
TRAIN_RETRIES = 1
_RANGE = re.compile(r"^(\d+)-(\d+)$")


def parse_seeds(text: str) -> list[int]:
    """``"0-4"`` -> ``[0, 1, 2, 3, 4]``; ``"0,2,5"`` -> ``[0, 2, 5]``; ranges and lists mix (``"0-2,7"``).

    Raises:
        ValueError: naming ``--seeds`` for anything else: a negative seed, a range that runs
            backwards, a seed given twice, an empty list.
    """
    seeds: list[int] = []
    for part in text.split(","):
        part = part.strip()
        match = _RANGE.match(part)
        if match:
            first, last = int(match.group(1)), int(match.group(2))
            if last < first:
                raise ValueError(f"--seeds {text!r}: the range {part!r} runs backwards; write {last}-{first}")
            seeds.extend(range(first, last + 1))
        elif part.isdigit():
            seeds.append(int(part))
        else:
            raise ValueError(
                f"--seeds {text!r}: {part!r} is not a seed (an integer >= 0) or a range such as 0-4; "
                "write e.g. 0-4 or 0,2,5"
            )
    duplicates = sorted({s for s in seeds if seeds.count(s) > 1})
    if duplicates:
        raise ValueError(f"--seeds {text!r}: seed {duplicates[0]} is given twice")
    return seeds


def _train_one(env_id: str, algo: str, seed: int, train_kwargs: dict[str, Any]) -> str:
    """One seed's run (in a Ray worker or here); returns its run folder as text (a path of the node that ran it)."""
    from cfr_gym.agents.train import train

    return str(train(env_id, algo, seed=seed, **train_kwargs))


def train_seeds(
    env_id: str,
    algo: str,
    seeds: list[int],
    backend: str = "local",
    address: str | None = None,
    cpus_per_run: float = 1.0,
    init_from: str | Path | None = None,
    **train_kwargs: Any,
) -> dict[int, Path]:
    """Train one run per seed; returns each seed's run folder.

    Args:
        env_id, algo: as :func:`cfr_gym.agents.train.train`.
        seeds: the seeds (each one run, :func:`parse_seeds` reads the command line's).
        backend: ``"local"`` (one run after another in this process) or ``"ray"`` (each run a Ray
            task reserving ``cpus_per_run`` CPUs; as many run at once as the Ray CPUs allow).
        address: the Ray cluster to join (``backend="ray"``; None starts Ray on this machine).
        cpus_per_run: [CPUs] the reservation of each Ray task (> 0).
        init_from: a shipped PPO policy folder every seed's run starts from (``train``'s ``init_from``,
            ``--init-from``); on a cluster a path every node can read.
        train_kwargs: passed to every run (``timesteps``, ``config_file``, ``out_dir``, ...; not ``seed``).
    """
    if backend not in ("local", "ray"):
        raise ValueError(f"backend must be 'local' or 'ray', got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address!r} joins a Ray cluster: it needs --backend ray")
    if not seeds:
        raise ValueError("--seeds: no seed to train")
    if not cpus_per_run > 0:
        raise ValueError(f"cpus_per_run must be > 0, got {cpus_per_run}")
    if "seed" in train_kwargs:
        raise ValueError("train_seeds takes its seeds in seeds, not seed")
    if init_from is not None:  # given only when set: a plain run's call is the same with or without fine-tuning
        train_kwargs = {**train_kwargs, "init_from": str(init_from)}
    if backend == "local":
        return {seed: Path(_train_one(env_id, algo, seed, train_kwargs)) for seed in seeds}

    from cfr_gym.evaluation.ray_backend import cancelling, ray_session

    with ray_session(address, None) as ray:
        task = ray.remote(num_cpus=cpus_per_run, max_retries=TRAIN_RETRIES, retry_exceptions=False)(_train_one)
        quiet = {**train_kwargs, "progress_bar": False}  # a worker's progress bar would reach no terminal
        refs = [task.remote(env_id, algo, seed, quiet) for seed in seeds]
        with cancelling(ray, refs):  # Ctrl-C or a failed run: stop the others
            folders = ray.get(refs)
    return {seed: Path(folder) for seed, folder in zip(seeds, folders, strict=True)}
