"""Training progress a person can read: the rolling success rate and the env-steps per second.

On a terminal :class:`TrainingProgress` draws a tqdm bar with the figures as its postfix;
anywhere else (a log file, a CI job, a pipe) it prints one plain line every ``every_seconds``
and a last one when training ends (one line, here folded):

    train: 49,152/2,000,000 steps (2 %) | 6,210 env-steps/s | success 0.31 (last 100 episodes)
        | return -41.2 | 8 s, 15 CPU-s

The success rate and the mean return are SB3's own rolling figures over the last 100 finished
training episodes (``model.ep_success_buffer``, ``model.ep_info_buffer``: stochastic actions, the
training env's test, the curriculum's stage where one runs). The rate is environment steps
(summed over the envs) per second of wall time since training began.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from typing import Any, TextIO

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

DEFAULT_EVERY_SECONDS = 30.0
#: [s] the shortest time between two updates of the bar's postfix (the bar itself redraws on its own)
BAR_POSTFIX_SECONDS = 1.0


def check_every(every_seconds: Any) -> float:
    """``every_seconds`` as a float >= 0 [s], else ``ValueError`` naming it."""
    if (
        isinstance(every_seconds, bool)
        or not isinstance(every_seconds, int | float)
        or not (math.isfinite(every_seconds) and every_seconds >= 0)
    ):
        raise ValueError(f"progress every_seconds must be a finite number of seconds >= 0, got {every_seconds!r}")
    return float(every_seconds)


def is_terminal(stream: TextIO) -> bool:
    """Whether ``stream`` is a terminal (a closed or odd stream counts as none)."""
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):
        return False


class TrainingProgress(BaseCallback):
    """SB3 callback: a progress bar with figures on a terminal, plain lines elsewhere.

    Args:
        total_steps: [environment steps] what the run will train (the bar's end and the percentage).
        every_seconds: [s] between two plain lines (0: a line at every step); the bar's figures
            change at most once a second.
        stream: where to write (default ``sys.stderr``, looked up when training starts).
        clock: [s] the wall clock (``time.monotonic``; replaceable for tests).
        curriculum: a :class:`~cfr_gym.agents.curriculum.SuccessCurriculum` whose stage to show.
    """

    def __init__(
        self,
        total_steps: int,
        every_seconds: float = DEFAULT_EVERY_SECONDS,
        stream: TextIO | None = None,
        clock: Callable[[], float] = time.monotonic,
        curriculum: Any = None,
    ) -> None:
        super().__init__(verbose=0)
        self.total_steps = int(total_steps)
        self.every_seconds = check_every(every_seconds)
        self.stream = stream
        self.clock = clock
        self.curriculum = curriculum
        self._bar: Any = None

    # ----------------------------------------------------------------- figures
    def figures(self, now: float) -> dict[str, str]:
        """The figures shown at ``now`` [s, on ``clock``], each as its text: ``rate``, ``success``, ``return``
        (once an episode finished) and ``stage`` (with a curriculum)."""
        elapsed = max(now - self._start, 1e-9)
        out = {"rate": f"{(self.num_timesteps - self._start_steps) / elapsed:,.0f} env-steps/s"}
        successes = list(self.model.ep_success_buffer or ())  # the buffers exist once learn() has set up
        out["success"] = (
            f"success {np.mean(successes):.2f} (last {len(successes)} episodes)"
            if successes
            else "success - (no episode finished yet)"
        )
        returns = [info["r"] for info in self.model.ep_info_buffer or ()]
        if returns:
            out["return"] = f"return {np.mean(returns):.1f}"
        schedule = getattr(self.curriculum, "schedule", None)
        if schedule is not None:
            tol = schedule.tolerance
            rate = schedule.success_rate
            within = "" if rate is None else f": success {rate:.2f} over its last {schedule.window_episodes} episodes"
            region = getattr(schedule, "region", None)
            starts = "" if region is None else f", starts {region.distance[0]:g}-{region.distance[1]:g} m"
            out["stage"] = (f"curriculum stage {schedule.stage}/{len(schedule.tolerances) - 1} "
                            f"({tol.position:g} m, {math.degrees(tol.heading):g} deg{starts}){within}")  # fmt: skip
        return out

    def line(self, now: float) -> str:
        """One plain progress line at ``now`` (what a non-terminal stream gets)."""
        done = self.num_timesteps
        percent = 100.0 * done / self.total_steps if self.total_steps else 100.0
        parts = [f"{done:,}/{self.total_steps:,} steps ({percent:.0f} %)", *self.figures(now).values()]
        parts.append(f"{now - self._start:.0f} s, {time.process_time() - self._cpu_start:.0f} CPU-s")
        return "train: " + " | ".join(parts)

    # ---------------------------------------------------------------- callback
    def _on_training_start(self) -> None:
        self._out = self.stream if self.stream is not None else sys.stderr
        self._start = self._last = self.clock()
        self._cpu_start = time.process_time()
        self._start_steps = self.num_timesteps
        self._closed = False
        if is_terminal(self._out):
            from tqdm import tqdm

            self._bar = tqdm(total=self.total_steps, initial=self.num_timesteps, unit="step", file=self._out,
                             dynamic_ncols=True, unit_scale=True)  # fmt: skip

    def _on_step(self) -> bool:
        now = self.clock()
        if self._bar is not None:
            self._bar.update(self.num_timesteps - self._bar.n)
            if now - self._last >= min(self.every_seconds, BAR_POSTFIX_SECONDS):
                self._bar.set_postfix_str(" | ".join(self.figures(now).values()), refresh=False)
                self._last = now
        elif now - self._last >= self.every_seconds:
            print(self.line(now), file=self._out, flush=True)
            self._last = now
        return True

    def _on_training_end(self) -> None:
        self.close("done")

    def close(self, word: str = "stopped") -> None:
        """The last figures: the bar's, then the bar closed, or a last line ending in ``word``.

        SB3 calls it with "done" when training ends; :func:`~cfr_gym.agents.train.train` with
        "interrupted" after Ctrl-C (SB3 then skips its end). Once only.
        """
        if getattr(self, "_closed", True):
            return
        self._closed = True
        now = self.clock()
        if self._bar is not None:
            self._bar.update(self.num_timesteps - self._bar.n)
            self._bar.set_postfix_str(" | ".join(self.figures(now).values()))
            self._bar.close()
            self._bar = None
        else:
            print(f"{self.line(now)} | {word}", file=self._out, flush=True)


class EvaluationClock(BaseCallback):
    """SB3 callback for ``EvalCallback(callback_after_eval=...)``: the CPU time of each evaluation.

    ``cpu_seconds[k]`` [s] is ``time.process_time()`` (this process, every thread) since training
    began, at the end of evaluation ``k`` (the order of ``evaluations.npz``).

    A resumed run passes the earlier evaluations' figures (``previous``) and the CPU time spent
    before the interruption (``offset`` [s]), so the figures go on counting the whole of training.
    """

    def __init__(self, previous: list[float] | None = None, offset: float = 0.0) -> None:
        super().__init__(verbose=0)
        self.cpu_seconds: list[float] = [float(c) for c in previous or []]
        self._offset = float(offset)
        self._cpu_start = time.process_time()

    def _on_training_start(self) -> None:
        self._cpu_start = time.process_time()

    def _on_step(self) -> bool:
        self.cpu_seconds.append(round(self._offset + time.process_time() - self._cpu_start, 3))
        return True
