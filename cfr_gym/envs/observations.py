"""Named observation layouts: each task's observation written down once.

One :class:`ObservationLayout` per task lists its entries in order with their meaning, unit and
bounds; each task defines its own in its env module (``cfr_gym/tasks/<name>/env.py``, e.g.
``parking_layout``) from the pieces here. From it come the task kernel's write offsets
(module-level integers, compile-time constants to numba), the ``Box``, the table in the env
docstring (and so in ``docs/environments.md``), and the indices policies read: every env
publishes its layout as ``env.unwrapped.observation_layout``, so a policy asks for
``layout.index("lateral_error")`` instead of a magic number.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from gymnasium import spaces


@dataclass(frozen=True)
class ObsEntry:
    """One named entry (or block of ``size`` entries) of an observation.

    Attributes:
        name: the key policies use.
        meaning: what it is, for the docs table.
        unit: SI unit ("-" for none).
        bound: the bounds as the docs state them (the ``Box`` gets the numbers).
        size: how many floats (e.g. 10 for a 5-point (x, y) preview).
    """

    name: str
    meaning: str
    unit: str
    bound: str
    size: int = 1


class ObservationLayout:
    """An ordered set of named entries; the last may take the action's size.

    Args:
        task: the task it belongs to ("parking", "path").
        entries: the entries in order.
    """

    def __init__(self, task: str, entries: Sequence[ObsEntry]) -> None:
        self.task = task
        self.entries = tuple(entries)
        names = [e.name for e in self.entries]
        if len(set(names)) != len(names):
            raise ValueError(f"observation entry names must be unique, got {names}")
        self._start: dict[str, int] = {}
        offset = 0
        for entry in self.entries:
            self._start[entry.name] = offset
            offset += entry.size
        self.size = offset

    @property
    def names(self) -> tuple[str, ...]:
        """Entry names in order."""
        return tuple(e.name for e in self.entries)

    def index(self, name: str) -> int:
        """Position of entry ``name`` (its first float for a block)."""
        try:
            return self._start[name]
        except KeyError:
            raise ValueError(f"no observation entry {name!r}; entries: {list(self.names)}") from None

    def slice(self, name: str) -> slice:
        """The floats of entry ``name``."""
        start = self.index(name)
        return slice(start, start + self._entry(name).size)

    def _entry(self, name: str) -> ObsEntry:
        return self.entries[self.names.index(name)]

    def box(self, bounds: Mapping[str, tuple[float, float]]) -> spaces.Box:
        """The float32 ``Box`` with ``bounds[name] = (low, high)`` for every entry (no more, no fewer)."""
        if set(bounds) != set(self.names):
            raise ValueError(f"bounds must name exactly the entries {list(self.names)}, got {sorted(bounds)}")
        low = np.empty(self.size, dtype=np.float32)
        high = np.empty(self.size, dtype=np.float32)
        for entry in self.entries:
            piece = self.slice(entry.name)
            low[piece], high[piece] = bounds[entry.name]
        return spaces.Box(low, high, dtype=np.float32)

    def markdown(self) -> str:
        """The docs table: index, entry name, meaning, unit, bounds."""
        lines = ["| index | name | observation | unit | bounds |", "|---|---|---|---|---|"]
        for entry in self.entries:
            start = self.index(entry.name)
            where = str(start) if entry.size == 1 else f"{start}-{start + entry.size - 1}"
            lines.append(f"| {where} | `{entry.name}` | {entry.meaning} | {entry.unit} | {entry.bound} |")
        return "\n".join(lines)


def with_action(entries: Sequence[ObsEntry], task: str, action_dim: int) -> ObservationLayout:
    """``entries`` followed by the previous action (``action_dim`` floats)."""
    previous = ObsEntry("previous_action", "previous action (4 entries in wheel mode)", "-", "[-1, 1]", action_dim)
    return ObservationLayout(task, [*entries, previous])


def document_observation(docstring: str | None, layout: ObservationLayout) -> str:
    """``docstring`` with its ``{observation_table}`` placeholder replaced by ``layout``'s table."""
    if docstring is None or "{observation_table}" not in docstring:
        raise ValueError("the env docstring needs an {observation_table} placeholder")
    table = layout.markdown().replace("\n", "\n    ")
    return docstring.replace("{observation_table}", table)
