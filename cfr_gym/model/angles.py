"""Angle wrapping, written once for Python, NumPy and compiled code."""

from __future__ import annotations

import math
from typing import Any, overload

import numba as nb
import numpy as np
from numpy.typing import ArrayLike, NDArray


def _wrap(angle: Any) -> Any:
    # one expression for floats, NumPy arrays and numba; -pi (the only value of the first part
    # outside (-pi, pi]) moves to +pi
    wrapped = (angle + math.pi) % (2.0 * math.pi) - math.pi
    return wrapped + (2.0 * math.pi) * (wrapped == -math.pi)


#: ``wrap_angle`` for compiled code (numba inlines it into the task kernels)
wrap_angle_compiled = nb.njit(inline="always")(_wrap)


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: NDArray[Any]) -> NDArray[np.float64]: ...
@overload
def wrap_angle(angle: ArrayLike) -> float | NDArray[np.float64]: ...
def wrap_angle(angle: ArrayLike) -> float | NDArray[np.float64]:
    """``angle`` [rad] wrapped to (-pi, pi] (+pi and -pi both map to +pi); a float for a scalar."""
    wrapped = _wrap(np.asarray(angle, dtype=np.float64))
    return float(wrapped) if wrapped.ndim == 0 else wrapped
