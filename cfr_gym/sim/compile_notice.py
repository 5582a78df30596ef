"""One line on stderr before cfr-gym's kernels are first compiled (a cold numba cache).

The simulator and task kernels are compiled with ``cache=True``: the first process on a machine
(or after cfr-gym or numba changed, or with a new ``NUMBA_CACHE_DIR``) spends 10 to 40 s on two
cores compiling them, later ones load the machine code from the cache in well under a second.
So that the first wait is not a silent one, :func:`install` registers a listener on numba's
``"numba:compile"`` event, which numba raises only when a function is really compiled (after a
cache miss, never on a cache hit); on the first compile of a cached cfr-gym function it writes
:data:`COMPILE_NOTICE` to stderr, once per process. A warm cache prints nothing.

The small source probes that each kernel module compiles at import (``_compiled_sources``, see
:func:`cfr_gym.sim.readers.discard_stale_kernels`) are compiled :func:`silenced`: they take a
fraction of a second, and announcing them would put a second line before the one-line error of
a command that fails its argument checks before any kernel runs.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, TextIO

from numba.core import event
from numba.core.caching import NullCache

COMPILE_NOTICE = "cfr-gym: compiling the simulator kernels once (10 to 40 s; cached afterwards)"
"""The line written before the first compile of a cfr-gym kernel in a process."""


def is_cached_cfr_gym_kernel(dispatcher: Any) -> bool:
    """True for a numba dispatcher of a cfr-gym function compiled with ``cache=True``."""
    module = getattr(getattr(dispatcher, "py_func", None), "__module__", "") or ""
    cache = getattr(dispatcher, "_cache", None)
    return module.split(".")[0] == "cfr_gym" and cache is not None and not isinstance(cache, NullCache)


class CompileNotice(event.Listener):
    """Writes :data:`COMPILE_NOTICE` to ``stream`` (stderr by default) at the first cfr-gym compile."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream
        self.announced = False
        self.silenced = False

    def on_start(self, ev: event.Event) -> None:
        if self.announced or self.silenced or not is_cached_cfr_gym_kernel((ev.data or {}).get("dispatcher")):
            return
        self.announced = True
        stream = self.stream if self.stream is not None else sys.stderr
        stream.write(COMPILE_NOTICE + "\n")
        stream.flush()

    def on_end(self, ev: event.Event) -> None:
        pass


_LISTENER = CompileNotice()
_installed = False


def install() -> None:
    """Register the process's :class:`CompileNotice` (idempotent; the kernel modules' import does it)."""
    global _installed
    if not _installed:
        event.register("numba:compile", _LISTENER)
        _installed = True


@contextmanager
def silenced() -> Iterator[None]:
    """Compiles inside this block are not announced (the import-time source probes)."""
    before = _LISTENER.silenced
    _LISTENER.silenced = True
    try:
        yield
    finally:
        _LISTENER.silenced = before
