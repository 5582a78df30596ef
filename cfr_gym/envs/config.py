"""Typed configuration shared by the environments: the validation helpers and randomisation.

Each task's reward weights and settings are dataclasses in its env module
(``cfr_gym/tasks/<name>/env.py``), built from these helpers.

Dataclasses, never untyped nested dicts: a mapping with a key the dataclass does not know raises
``ValueError`` naming the key and listing the allowed ones (a silently ignored config key is a
known way to lose days of training).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, fields
from typing import Any, SupportsFloat, TypeVar, cast

import numpy as np

T = TypeVar("T")


def is_real(value: Any) -> bool:
    """True for a real number: a Python int or float, a NumPy scalar or a 0-d array of one; never a bool or a string."""
    if isinstance(value, np.ndarray):
        if value.ndim != 0:
            return False
        value = value[()]
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def real_number(value: Any, name: str, unit: str = "") -> float:
    """``value`` as a float when it is a real number (see :func:`is_real`), else ``ValueError`` naming ``name``.

    NumPy scalars (``np.float32(0.1)``) and 0-d arrays (``np.array(0.1)``) are accepted wherever a
    float is; strings (``"0.5"``), bools, None and sequences are refused rather than converted.
    Range checks are the caller's (the message of a range error is more useful there).
    """
    if not is_real(value):
        what = f" [{unit}]" if unit else ""
        raise ValueError(f"{name} must be a real number{what}, got {value!r} ({type(value).__name__})")
    return float(value)


def real_numbers(value: Any, name: str, count: int | tuple[int, ...], meaning: str) -> tuple[float, ...]:
    """``value`` as a tuple of floats when it is a sequence (or 1-d array) of ``count`` real numbers.

    ``count`` is one allowed length or several; ``meaning`` describes the expected form in the
    error message (e.g. ``"three finite numbers (x [m], y [m], phi [rad])"``). Finiteness is checked.
    """
    counts = (count,) if isinstance(count, int) else count
    if isinstance(value, np.ndarray) and value.ndim == 1:
        items: list[Any] = list(value)
    elif isinstance(value, list | tuple):
        items = list(value)
    else:
        raise ValueError(f"{name} must be {meaning}, got {value!r} ({type(value).__name__})")
    if len(items) not in counts or not all(is_real(v) for v in items):
        raise ValueError(f"{name} must be {meaning}, got {value!r}")
    numbers_ = tuple(float(v) for v in items)
    if not all(math.isfinite(v) for v in numbers_):
        raise ValueError(f"{name} must be {meaning}, got {value!r}")
    return numbers_


def from_mapping(cls: type[T], values: T | dict[str, Any] | None, what: str) -> T:
    """``cls(**values)`` for a mapping, ``values`` itself if already a ``cls``, ``cls()`` for None.

    Unknown keys raise ``ValueError`` naming them (``what`` says where they came from).
    """
    if values is None:
        return cls()
    if isinstance(values, cls):
        return values
    if not isinstance(values, dict):
        raise ValueError(f"{what} must be a dict or a {cls.__name__}, got {type(values).__name__}")
    allowed = sorted(f.name for f in fields(cls))  # type: ignore[arg-type]
    unknown = sorted(set(values) - set(allowed))
    if unknown:
        raise ValueError(f"unknown {what} key(s) {unknown}; allowed: {allowed}")
    return cls(**values)


def check_weights(obj: object) -> None:
    """Each field of a weights dataclass as a finite float >= 0, else ``ValueError`` naming it."""
    for f in fields(obj):  # type: ignore[arg-type]
        value = getattr(obj, f.name)
        if not is_real(value) or not math.isfinite(value) or value < 0:
            raise ValueError(f"{type(obj).__name__}.{f.name} must be a finite weight >= 0, got {value!r}")
        object.__setattr__(obj, f.name, float(value))


Range = tuple[float, float]


def _as_range(name: str, value: float | Range | None, low: float, high: float) -> Range | None:
    if value is None:
        return None
    meaning = "a number or a (low, high) pair of numbers"
    if is_real(value):
        real = cast(SupportsFloat, value)  # is_real: a real number (or a 0-d array of one)
        pair = (float(real), float(real))
        if not math.isfinite(pair[0]):
            raise ValueError(f"RandomisationConfig.{name} must be {meaning}, got {value!r}")
    else:
        pair = cast(Range, real_numbers(value, f"RandomisationConfig.{name}", 2, meaning))
    if pair[0] > pair[1]:
        raise ValueError(f"RandomisationConfig.{name} must be {meaning} with low <= high, got {value!r}")
    if pair[0] < low or pair[1] > high:
        raise ValueError(f"RandomisationConfig.{name} must lie within [{low:g}, {high:g}], got {value!r}")
    return pair


@dataclass(frozen=True)
class RandomisationConfig:
    """What changes from episode to episode (drawn at each reset from the env's generator).

    The default changes nothing: the thesis robot as it was (its four wheels already differ).

    Attributes:
        plant_mismatch: each wheel's plant gain and pole are scaled by an independent factor drawn
            uniformly from ``[1 - m, 1 + m]``; ``m`` in [0, 0.5].
        encoder_counts: counts per revolution, a fixed int or an inclusive ``(low, high)`` range
            drawn uniformly; within [50, 100000]. ``None`` keeps the robot's 500.
        friction: wheel-ground ``mu``, a number or a ``(low, high)`` range drawn uniformly; within
            [0.05, 2]. ``None`` keeps the robot's 0.6.
        odometry_noise: each wheel's travel per count as odometry believes it is off by a factor
            drawn uniformly from ``[1 - n, 1 + n]`` (a wrongly measured wheel radius); ``n`` in [0, 0.1].
    """

    plant_mismatch: float = 0.0
    encoder_counts: int | tuple[int, int] | None = None
    friction: float | tuple[float, float] | None = None
    odometry_noise: float = 0.0

    def __post_init__(self) -> None:
        if not (is_real(self.plant_mismatch) and 0.0 <= self.plant_mismatch <= 0.5):
            raise ValueError(f"RandomisationConfig.plant_mismatch must lie in [0, 0.5], got {self.plant_mismatch!r}")
        if not (is_real(self.odometry_noise) and 0.0 <= self.odometry_noise <= 0.1):
            raise ValueError(f"RandomisationConfig.odometry_noise must lie in [0, 0.1], got {self.odometry_noise!r}")
        object.__setattr__(self, "plant_mismatch", float(self.plant_mismatch))
        object.__setattr__(self, "odometry_noise", float(self.odometry_noise))
        counts = _as_range("encoder_counts", self.encoder_counts, 50, 100000)
        if counts is not None and not all(float(v).is_integer() for v in counts):
            raise ValueError(f"RandomisationConfig.encoder_counts must be integers, got {self.encoder_counts!r}")
        object.__setattr__(self, "friction", _as_range("friction", self.friction, 0.05, 2.0))
        object.__setattr__(self, "encoder_counts", None if counts is None else (int(counts[0]), int(counts[1])))

    @property
    def changes_robot(self) -> bool:
        """True when a reset draws new robot parameters."""
        return self.plant_mismatch > 0.0 or self.encoder_counts is not None or self.friction is not None
