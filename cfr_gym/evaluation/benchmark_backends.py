"""Where the benchmark's episodes run on this machine: in this process or a process pool; its progress lines.

Each backend takes the jobs, the function that runs one (:func:`cfr_gym.evaluation.benchmark_jobs.run_job`,
passed in so the caller decides which: :func:`cfr_gym.evaluation.benchmark.run_benchmark` passes its
own) and ``done(index, episode)``, called in this process as each episode finishes. Ctrl-C stops a
backend with ``KeyboardInterrupt`` (the pool's queued jobs cancelled, its running workers ended);
the caller turns it into :class:`BenchmarkInterrupted`. The Ray backend is
:mod:`cfr_gym.evaluation.ray_backend`.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any, TextIO

from cfr_gym.evaluation.benchmark_jobs import Job, register_tasks, user_tasks
from cfr_gym.tasks import TaskSpec

#: where the episodes run: this machine's process pool, or Ray tasks (cfr_gym.evaluation.ray_backend)
BACKENDS = ("local", "ray")
#: prctl option: the signal a worker gets when the process that started it dies (Linux)
PR_SET_PDEATHSIG = 1

#: one job's episode (None: the policy does not fit the env)
RunJob = Callable[[Job], dict[str, Any] | None]
#: called with a job's index and its episode as each one finishes
Done = Callable[[int, dict[str, Any] | None], None]


class BenchmarkInterrupted(Exception):
    """Ctrl-C during a benchmark, or an episode that could not be kept (``cause``: the ``OSError``, e.g. a
    full disk): ``episodes`` holds the finished and kept ones (in job order), of ``planned``."""

    def __init__(self, episodes: list[dict[str, Any]], planned: int, cause: OSError | None = None) -> None:
        super().__init__(f"interrupted after {len(episodes)} of {planned} episodes")
        self.episodes = episodes
        self.planned = planned
        self.cause = cause


def _ignore_interrupt(parent: int | None = None) -> None:
    """Workers leave Ctrl-C to the main process, which stops them, and end with it however it ends.

    On Linux a worker asks the kernel for SIGTERM when the benchmark process dies (``prctl``
    ``PR_SET_PDEATHSIG``), so a ``kill -9`` of the benchmark leaves no worker running its episodes.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
        except (OSError, AttributeError):  # no prctl: the worker ends at its next task instead
            return
        if parent is not None and os.getppid() != parent:  # the benchmark died before prctl took effect
            os.kill(os.getpid(), signal.SIGTERM)


def _start_worker(parent: int | None = None, tasks: tuple[TaskSpec, ...] = ()) -> None:
    """A pool worker's start: Ctrl-C left to the main process (:func:`_ignore_interrupt`), and the tasks
    registered in the main process beyond the built-in ones registered here too (:func:`user_tasks`)."""
    _ignore_interrupt(parent)
    register_tasks(tasks)


def _stop_pool(pool: ProcessPoolExecutor, futures: dict[Future[Any], int]) -> None:
    """Cancel what is queued and end the running workers now (their episodes are lost, the rest kept)."""
    for future in futures:
        future.cancel()
    processes = list(getattr(pool, "_processes", {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5)


def run_in_process(jobs: list[Job], todo: list[int], run: RunJob, done: Done) -> None:
    """Run ``jobs[i]`` for each ``i`` of ``todo`` here, one after another, handing each to ``done``."""
    for i in todo:
        done(i, run(jobs[i]))


def run_on_pool(jobs: list[Job], todo: list[int], run: RunJob, done: Done, workers: int) -> None:
    """Run ``jobs[i]`` for each ``i`` of ``todo`` on ``workers`` spawned processes, handing each to ``done``
    as it finishes; on Ctrl-C or any exception (``done``'s included) the pool is stopped first."""
    context = multiprocessing.get_context("spawn")
    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_start_worker,
                               initargs=(os.getpid(), user_tasks()))  # fmt: skip
    futures: dict[Future[Any], int] = {}
    try:
        futures = {pool.submit(run, jobs[i]): i for i in todo}
        for future in as_completed(futures):
            done(futures[future], future.result())
    except BaseException:
        _stop_pool(pool, futures)
        raise
    pool.shutdown()


def format_elapsed(seconds: float) -> str:
    """``seconds`` [s] as ``"42s"``, ``"1m30s"`` or ``"2h05m00s"`` (whole seconds)."""
    total = int(seconds)
    hours, rest = divmod(total, 3600)
    minutes, secs = divmod(rest, 60)
    if hours:
        return f"{hours}h{minutes:02d}m{secs:02d}s"
    return f"{minutes}m{secs:02d}s" if minutes else f"{secs}s"


class Progress:
    """Benchmark progress on stderr (no dependency).

    On a terminal, a one-line bar redrawn after each episode. Elsewhere (``> log 2>&1``, CI), plain
    lines: one when the run starts, then ``episode 12/58 done (policy x, scenario y), elapsed 1m30s``
    at most every ``interval`` seconds, and always for the last episode. ``enabled=False``
    (``--no-progress``) prints neither.

    Args:
        total: episodes to run.
        enabled: print anything at all.
        interval: [s] least time between two plain lines (after the first episode line).
        stream: where to write; ``sys.stderr`` by default.
        clock: a monotonic clock [s]; ``time.monotonic`` by default.
    """

    def __init__(
        self,
        total: int,
        enabled: bool = True,
        interval: float = 10.0,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        if not (math.isfinite(interval) and interval >= 0.0):
            raise ValueError(f"Progress interval must be a finite number of seconds >= 0, got {interval!r}")
        self.total, self.done, self.interval, self.clock = total, 0, interval, clock
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.bar = enabled and self.stream.isatty()
        self.start = clock()
        self.last_line: float | None = None  # when the last plain episode line was written
        if enabled and not self.bar and total:
            self._write(f"benchmark: {total} episodes to run\n")

    def _write(self, text: str) -> None:
        self.stream.write(text)
        self.stream.flush()

    def update(self, policy: str, scenario: str) -> None:
        """Count one finished episode (of ``policy`` on ``scenario``) and report it as due."""
        self.done += 1
        if not self.enabled:
            return
        now = self.clock()
        elapsed = now - self.start
        if self.bar:
            width = 30
            filled = int(width * self.done / max(self.total, 1))
            bar = "#" * filled + "-" * (width - filled)
            label = f"{scenario} {policy}"
            end = "\n" if self.done == self.total else ""
            self._write(f"\r[{bar}] {self.done}/{self.total} {elapsed:5.0f} s  {label[:40]:<40}{end}")
            return
        due = self.last_line is None or now - self.last_line >= self.interval
        if due or self.done == self.total:
            self.last_line = now
            self._write(
                f"episode {self.done}/{self.total} done (policy {policy}, scenario {scenario}), "
                f"elapsed {format_elapsed(elapsed)}\n"
            )
