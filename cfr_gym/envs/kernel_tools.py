"""Pieces every task kernel shares: the action-change cost and the weighted reward (compiled inline), the row mask."""

from __future__ import annotations

import numba as nb
import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@nb.njit(inline="always")
def action_change(actions: FloatArray, previous: FloatArray, i: int) -> float:
    """Mean squared change of robot ``i``'s action since the last step (action units, [-1, 1])."""
    change = 0.0
    for j in range(actions.shape[1]):
        change += (actions[i, j] - previous[i, j]) ** 2
    return change / actions.shape[1]


@nb.njit(inline="always")
def weigh_terms(terms: FloatArray, weights: FloatArray, i: int) -> float:
    """Weigh robot ``i``'s reward terms in place; returns their sum, the reward."""
    total = 0.0
    for k in range(terms.shape[1]):
        terms[i, k] *= weights[k]
        total += terms[i, k]
    return total


def rows_of(indices: NDArray[np.intp], num_envs: int) -> NDArray[np.bool_]:
    """The row mask a task kernel takes: True at ``indices`` (the robots to evaluate, e.g. those just reset)."""
    rows = np.zeros(num_envs, dtype=bool)
    rows[indices] = True
    return rows
