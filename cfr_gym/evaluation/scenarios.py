"""Scenario suites: fixed, versioned, seeded sets of starts and paths, and user scenario files.

A scenario is one episode's set-up: which env, its keyword arguments, the start pose, a time
limit and the reset seed. Suites:

* ``thesis``: the chapter VI starts (e0 = 3 m, phi0 in {0, pi/2, pi, 3pi/2}, theta0 in
  {pi/4, 3pi/4, 5pi/4, 7pi/4}) and the thesis's paths (line, sine, 1 m circle at 0.1 m/s).
* ``standard``: 50 seeded parking starts (1-3 m, any bearing and heading), paths (line, sine,
  circle, random) at 0.05, 0.1 and 0.2 m/s from several offsets, and the trajectory references.
* ``quick``: a few of each, for CI.
* ``trajectory``: the trajectory-tracking references (line, circle, figure-eight, random).

Each task contributes its part of each suite (``TaskSpec.suites``, its folder's ``scenarios.py``); a
suite is the parts of every registered task, in the registry's order.

User files: a JSON (or YAML) list of objects with ``name``, ``env``, ``env_kwargs``,
``start_pose``, ``max_seconds`` and ``seed``; paths in ``env_kwargs["path"]`` take the same forms
as CFRPathFollow-v1's ``path=``. A missing, unknown or misspelt field gets a ``ValueError`` that
names it and the scenario.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path as FilePath
from typing import Any

from cfr_gym.tasks import TASKS, current_env_id, older_id_message, task_of


def scenario_env_ids() -> tuple[str, ...]:
    """The ids a scenario may name: each registered task's plain form."""
    return tuple(task.env_id for task in TASKS.values())


FIELDS = ("name", "env", "env_kwargs", "start_pose", "max_seconds", "seed")
SUITE_VERSION = "2"  # 2: parking scenarios take the fair time limit (max_seconds null)


@dataclass(frozen=True)
class Scenario:
    """One episode's set-up.

    Attributes:
        name: unique within its suite.
        env: "CFRParking-v1" or "CFRPathFollow-v1".
        env_kwargs: keyword arguments of the env (e.g. ``{"path": "sine", "s_des": 0.1}``).
        start_pose: ``[x, y, phi]`` [m, m, rad], or None for the env's own random start.
        max_seconds: [s] episode time limit; it wins over every other limit. None (``null`` in a
            file): the fair limit of the policy's motion class for parking (3 x the bounded-curvature
            bound + a settling allowance, :mod:`cfr_gym.evaluation.fair`), else the task's
            registered limit. The built-in parking suites use None.
        seed: reset seed.
    """

    name: str
    env: str
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    start_pose: tuple[float, float, float] | None = None
    max_seconds: float | None = None
    seed: int = 0

    @property
    def task(self) -> str:
        """The name of its task in :mod:`cfr_gym.tasks` ("parking", "path")."""
        return task_of(self.env).name

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["start_pose"] = None if self.start_pose is None else list(self.start_pose)
        return data


def scenario_from_dict(data: Any, where: str = "scenario") -> Scenario:
    """A :class:`Scenario` from a mapping; a missing, unknown or ill-typed field raises ``ValueError`` naming it."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be an object with fields {list(FIELDS)}, got {type(data).__name__}")
    label = f"{where} ({data['name']!r})" if isinstance(data.get("name"), str) else where
    unknown = sorted(set(data) - set(FIELDS))
    if unknown:
        raise ValueError(f"{label}: unknown field(s) {unknown}; allowed: {list(FIELDS)}")
    missing = [f for f in FIELDS if f not in data]
    if missing:
        raise ValueError(f"{label}: missing field(s) {missing}; every scenario needs {list(FIELDS)}")
    if not isinstance(data["name"], str) or not data["name"]:
        raise ValueError(f"{label}: field 'name' must be a non-empty string, got {data['name']!r}")
    env_ids = scenario_env_ids()
    if isinstance(data["env"], str) and data["env"] not in env_ids and current_env_id(data["env"]):
        raise ValueError(f"{label}: field 'env': {older_id_message(data['env'], str(current_env_id(data['env'])))}")
    if data["env"] not in env_ids:
        raise ValueError(f"{label}: field 'env' must be one of {list(env_ids)}, got {data['env']!r}")
    if not isinstance(data["env_kwargs"], dict):
        raise ValueError(f"{label}: field 'env_kwargs' must be an object, got {data['env_kwargs']!r}")
    if "max_episode_steps" in data["env_kwargs"]:
        raise ValueError(f"{label}: the time limit is the field 'max_seconds', not env_kwargs['max_episode_steps']")
    start = data["start_pose"]
    if start is not None:
        try:
            pose = tuple(float(v) for v in start)
        except (TypeError, ValueError):
            raise ValueError(f"{label}: field 'start_pose' must be null or [x, y, phi], got {start!r}") from None
        if len(pose) != 3 or not all(math.isfinite(v) for v in pose):
            raise ValueError(f"{label}: field 'start_pose' must be null or three finite numbers, got {start!r}")
        start = pose
    seconds = data["max_seconds"]
    if seconds is not None and (
        isinstance(seconds, bool) or not isinstance(seconds, int | float) or not 0 < seconds <= 3600
    ):
        raise ValueError(f"{label}: field 'max_seconds' must be null or a number in (0, 3600] s, got {seconds!r}")
    seed = data["seed"]
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ValueError(f"{label}: field 'seed' must be an integer >= 0, got {seed!r}")
    return Scenario(
        data["name"], data["env"], dict(data["env_kwargs"]), start, None if seconds is None else float(seconds), seed
    )


def load_scenarios(path: str | FilePath) -> list[Scenario]:
    """Scenarios from a JSON (or, with PyYAML installed, YAML) file holding a list of objects."""
    file = FilePath(path)
    if not file.is_file():
        raise ValueError(f"scenario file {str(file)!r} does not exist")
    text = file.read_text()
    if file.suffix.lower() in (".yaml", ".yml"):
        from cfr_gym.evaluation.yaml_files import read_yaml

        data = read_yaml(text, f"scenario file {str(file)!r}")  # aliases and deep nesting refused
    else:
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"scenario file {str(file)!r} is not valid JSON: {exc}") from None
        except RecursionError:
            raise ValueError(f"scenario file {str(file)!r}: nested too deeply to be a scenario file") from None
    if not isinstance(data, list) or not data:
        raise ValueError(f"scenario file {str(file)!r} must hold a non-empty list of scenarios")
    scenarios = [scenario_from_dict(item, f"scenario {i}") for i, item in enumerate(data)]
    counts = Counter(s.name for s in scenarios)  # linear: 40k scenarios load in well under a second
    duplicates = sorted(name for name, count in counts.items() if count > 1)
    if duplicates:
        raise ValueError(f"scenario file {str(file)!r}: duplicate scenario name(s) {duplicates}")
    return scenarios


def suite_names() -> list[str]:
    """Every suite some registered task has a part in, in the order the tasks name them."""
    return list(dict.fromkeys(name for task in TASKS.values() for name, _ in task.suites))


def thesis_suite() -> list[Scenario]:
    """The chapter VI starts and paths (every task's ``thesis`` part)."""
    return suite("thesis")


def standard_suite() -> list[Scenario]:
    """Every task's ``standard`` part (version ``SUITE_VERSION``)."""
    return suite("standard")


def quick_suite() -> list[Scenario]:
    """A few scenarios of each task, for CI."""
    return suite("quick")


def suite(name: str) -> list[Scenario]:
    """The named suite; an unknown name raises ``ValueError`` listing the suites."""
    names = suite_names()
    if name not in names:
        raise ValueError(f"unknown suite {name!r}; suites: {sorted(names)}")
    return [scenario for task in TASKS.values() for scenario in task.suite_scenarios(name)]
