"""The simulator's one door for compiled code: named readers of a robot's state row.

Code outside :mod:`cfr_gym.sim` never indexes the state columns of :mod:`cfr_gym.sim.layout`.
Python code reads :class:`~cfr_gym.sim.CFRSimulator`'s properties; compiled code (the envs'
task kernels, which read many values per robot per step) gets the rows from
:meth:`~cfr_gym.sim.CFRSimulator.state_view` and passes each row to these readers, which numba
inlines, so reading through the door costs nothing. A new state column is then a change inside
``cfr_gym/sim`` alone: the layout, the kernel that writes it, a reader and a property.

Stale machine code: numba's on-disk cache (``cache=True``) is keyed on the source file of each
compiled function, not on the modules whose constants it froze. A task kernel compiled against
an old layout would keep reading the old columns (and one that inlines a helper from another
module keeps the old helper). :func:`source_fingerprint` hashes the layout, this module and the
other modules a kernel inlines; every module with cached kernels compiles a probe returning that
hash and calls :func:`discard_stale_kernels` at import, which throws the module's cached code
away (it is recompiled on first use) when the probe disagrees.
"""

from __future__ import annotations

import hashlib
import math
import sys
import warnings
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numba as nb
import numpy as np
from numba.core.dispatcher import Dispatcher
from numba.core.registry import CPUDispatcher
from numpy.typing import NDArray

from cfr_gym.sim import compile_notice, layout

FloatArray = NDArray[np.float64]


def source_fingerprint(*modules: ModuleType) -> int:
    """Hash of the state layout, these readers and ``modules`` (the sources a kernel inlines)."""
    digest = hashlib.sha256()
    for file in (layout.__file__, __file__, *(m.__file__ for m in modules)):
        digest.update(Path(str(file)).read_bytes())
    return int(digest.hexdigest()[:15], 16)


class StaleKernelWarning(UserWarning):
    """Cached machine code compiled against other inlined sources (e.g. another state layout) was discarded."""


def discard_stale_kernels(module_name: str, probe: Dispatcher[Callable[[], int]], expected: int) -> None:
    """Drop module ``module_name``'s cached kernels if ``probe`` (compiled there) does not return ``expected``.

    ``expected`` is :func:`source_fingerprint` of what the module's kernels inline, held in a
    module global that ``probe`` returns (numba freezes it into the machine code). Call this at
    the end of every module that defines ``cache=True`` kernels reading the state; the kernels
    are recompiled on their first call. Warns :class:`StaleKernelWarning` when it acts.
    """
    with compile_notice.silenced():  # a fraction of a second: not the compile the notice announces
        matches = probe() == expected
    if matches:
        return
    module = sys.modules[module_name]
    for value in vars(module).values():
        if isinstance(value, CPUDispatcher) and value.py_func.__module__ == module_name and value is not probe:
            value.recompile()  # flushes its cache; recompiles the signatures it has loaded (none yet at import)
    probe.recompile()
    if probe() != expected:
        raise RuntimeError(f"{module_name}: compiled kernels disagree with their sources after recompiling")
    warnings.warn(
        f"{module_name}: discarded machine code cached for other inlined sources (state layout, readers); recompiling",
        StaleKernelWarning,
        stacklevel=2,
    )


# ------------------------------------------------------------------ readers (inlined)
@nb.njit(inline="always")
def true_pose(row: FloatArray) -> tuple[float, float, float]:
    """True pose of O: (x [m], y [m], phi [rad], unwrapped)."""
    return row[layout.X], row[layout.Y], row[layout.PHI]


@nb.njit(inline="always")
def odometry_pose(row: FloatArray) -> tuple[float, float, float]:
    """Pose of O integrated from encoder counts alone: (x [m], y [m], phi [rad])."""
    return row[layout.ODO_X], row[layout.ODO_Y], row[layout.ODO_PHI]


@nb.njit(inline="always")
def sensed_pose(row: FloatArray, truth: bool) -> tuple[float, float, float]:
    """The pose an agent is shown: odometry, or the true pose when ``truth`` [m, m, rad]."""
    if truth:
        return row[layout.X], row[layout.Y], row[layout.PHI]
    return row[layout.ODO_X], row[layout.ODO_Y], row[layout.ODO_PHI]


@nb.njit(inline="always")
def odometry_error(row: FloatArray) -> float:
    """Distance between the odometry position and the true position of O [m]."""
    return math.hypot(row[layout.ODO_X] - row[layout.X], row[layout.ODO_Y] - row[layout.Y])


@nb.njit(inline="always")
def true_speed(row: FloatArray) -> float:
    """True speed of O along the chord [m/s] (``(u_f cos delta_f + u_r cos delta_r) / 2``)."""
    return row[layout.TRUE_SPEED]


@nb.njit(inline="always")
def measured_speed(row: FloatArray) -> float:
    """Speed of O the robot measures from its sensed wheel speeds [m/s]."""
    return row[layout.MEASURED_U]


@nb.njit(inline="always")
def measured_curvature(row: FloatArray) -> float:
    """Equivalent curvature (16) of the odometry bend [1/m]."""
    return row[layout.MEASURED_C]


@nb.njit(inline="always")
def peak_traction(row: FloatArray) -> float:
    """Largest traction usage of the four wheels over the last advance (1.0 = at mu N)."""
    t = layout.PEAK_TRACTION
    return max(max(row[t], row[t + 1]), max(row[t + 2], row[t + 3]))


@nb.njit(inline="always")
def elapsed_time(row: FloatArray) -> float:
    """Simulated time since reset [s]."""
    return row[layout.TIME]
