"""The benchmark: every policy on every scenario of a suite, in parallel, with tables and plots.

    cfr-gym benchmark --suite thesis --out benchmark_out

Everything is checked before the first episode runs: the output folder (writable, and not
holding an earlier benchmark unless ``--force`` or ``--resume``), every scenario's env and its
``env_kwargs`` and start, and every policy against every env it will meet. Each finished episode
is appended to ``episodes.jsonl`` as it completes, so an interrupted run (Ctrl-C, a crash) keeps
what finished and ``--resume`` runs only what is missing. At the end come ``results.json``,
``summary.md`` and PNG plots (trajectories per scenario, metric bars), and the summary table.

``results.json`` is strict JSON (no ``NaN`` or ``Infinity``: a metric without a value, e.g. the
time to success of an episode that never succeeded, is ``null``), schema ``cfr-gym-benchmark/2``:

* ``schema``, ``suite``, ``suite_version``, ``seed``: what was run;
* ``engine``: the physics every episode ran on, ``"fast"`` (the compiled kernel) or ``"mujoco"``
  (``SimConfig(engine="mujoco")``, ``--engine mujoco``: see docs/benchmark.md);
* ``physics_version``: the fast engine's physics (``cfr_gym.sim.PHYSICS_VERSION``; results of
  different versions are not comparable);
* ``complete``: true when every planned episode ran, false for an interrupted run;
* ``episodes_planned``, ``episodes_done``: how many of the fitting (scenario, policy) pairs;
* ``versions``: the versions of what produced the numbers (cfr_gym, python, numpy, ..., mujoco on that engine);
* ``scenarios``: the scenarios as their files write them (name, env, env_kwargs, start_pose,
  max_seconds, seed);
* ``episodes``: one object per episode: ``scenario``, ``task``, ``policy`` (the table label),
  ``metrics`` ({name: number or null}), ``steps``, ``wall_seconds``;
* ``aggregates``: ``{task: {policy: {metric: {mean, std, n, ci_low, ci_high}}}}`` (null where no
  episode had a value).

``episodes.jsonl`` holds one JSON object per line: an episode as in ``results.json`` plus its
``trajectory`` (up to 400 true (x, y) points), ``path_xy`` / ``goal_pose``, ``job`` (the
scenario and policy it ran, which ``--resume`` matches), ``policy_sha256`` (the policy's files:
:meth:`PolicySpec.fingerprint`) and ``digest`` (:func:`episode_digest`). ``run.json`` records
what the run runs (:func:`run_description`); ``--resume`` refuses another run (:class:`ResultsFolder`).
"""

from __future__ import annotations

import hashlib
import json
import math
import multiprocessing
import os
import platform
import signal
import sys
import time
from collections.abc import Callable
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from cfr_gym.envs.robot_batch import PHYSICS_VERSION  # the envs publish the physics they run
from cfr_gym.evaluation.fair import (
    UNLIMITED_STEPS,
    bound_metrics,
    friction_metrics,
    motion_class_of,
    parking_bound_of,
    start_in_success_region,
)
from cfr_gym.evaluation.metrics import aggregate
from cfr_gym.evaluation.policies import PolicySpec
from cfr_gym.evaluation.runner import run_episode
from cfr_gym.evaluation.scenarios import SUITE_VERSION, Scenario
from cfr_gym.tasks import TASKS, task_named

RESULTS_SCHEMA = "cfr-gym-benchmark/2"
TRAJECTORY_POINTS = 400
EPISODES_FILE = "episodes.jsonl"
#: what a benchmark writes into its folder (``--force`` removes these before a new run)
OUTPUT_FILES = ("results.json", "summary.md", EPISODES_FILE)
#: where the episodes run: this machine's process pool, or Ray tasks (cfr_gym.evaluation.ray_backend)
BACKENDS = ("local", "ray")
#: the physics engines a benchmark can run on (``SimConfig.engine``)
ENGINES = ("fast", "mujoco")
OUTPUT_PATTERNS = ("metrics_*.png", "trajectories/*.png", "bounds/*.png", "pareto_*.png", "profiles_*.png")
#: what the run ran (labels, scenarios, model files): ``--resume`` refuses a run that differs
RUN_FILE = "run.json"
RUN_SCHEMA = "cfr-gym-run/1"
#: held (``flock``) while a benchmark writes into its folder
LOCK_FILE = ".cfr-gym.lock"
#: prctl option: the signal a worker gets when the process that started it dies (Linux)
PR_SET_PDEATHSIG = 1
#: open() flag refusing to follow a symbolic link (0 where the system has none)
NO_FOLLOW = getattr(os, "O_NOFOLLOW", 0)


@dataclass(frozen=True)
class Job:
    scenario: Scenario
    policy: PolicySpec

    def key(self) -> dict[str, Any]:
        """What identifies the job in ``episodes.jsonl`` (``--resume`` matches it)."""
        return {
            "scenario": self.scenario.to_dict(),
            "policy": {"label": self.policy.label, "kind": self.policy.kind, "target": self.policy.target},
        }


class BenchmarkInterrupted(Exception):
    """Ctrl-C during a benchmark, or an episode that could not be kept (``cause``: the ``OSError``, e.g. a
    full disk): ``episodes`` holds the finished and kept ones (in job order), of ``planned``."""

    def __init__(self, episodes: list[dict[str, Any]], planned: int, cause: OSError | None = None) -> None:
        super().__init__(f"interrupted after {len(episodes)} of {planned} episodes")
        self.episodes = episodes
        self.planned = planned
        self.cause = cause


def strict_json(value: Any) -> Any:
    """``value`` with every non-finite float replaced by None, so it serialises as strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if isinstance(value, np.floating | np.integer):
        return strict_json(value.item())
    return value


def dumps(value: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``value`` (NaN and infinities as null)."""
    return json.dumps(strict_json(value), allow_nan=False, **kwargs)


def with_engine(scenarios: list[Scenario], engine: str) -> list[Scenario]:
    """``scenarios`` as they run on ``engine``: for ``"mujoco"`` each env gets ``sim_config`` with
    ``engine="mujoco"`` (added to a ``sim_config`` dict the scenario gives); ``"fast"`` leaves them as they are."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {ENGINES}, got {engine!r}")
    if engine == "fast":
        return list(scenarios)
    out = []
    for scenario in scenarios:
        given = scenario.env_kwargs.get("sim_config") or {}
        if not isinstance(given, dict):
            raise ValueError(
                f"scenario {scenario.name!r}: env_kwargs['sim_config'] must be a dict to run on engine {engine!r}, "
                f"got {type(given).__name__}"
            )
        kwargs = {**scenario.env_kwargs, "sim_config": {**given, "engine": engine}}
        out.append(Scenario(scenario.name, scenario.env, kwargs, scenario.start_pose, scenario.max_seconds,
                            scenario.seed))  # fmt: skip
    return out


def _make_env(scenario: Scenario, goal_conditioned: bool = False) -> Any:
    """The scenario's env (its goal-conditioned form for a goal-conditioned policy; None if the task has
    none), without a time limit of its own: :func:`time_limit_steps` sets the episode's."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    env_id = task_named(scenario.task).goal_env_id if goal_conditioned else scenario.env
    if env_id is None:
        return None
    return gym.make(env_id, max_episode_steps=UNLIMITED_STEPS, **scenario.env_kwargs)


def time_limit_steps(scenario: Scenario, step_seconds: float, bound: Any = None) -> int:
    """The episode's step limit: the scenario's ``max_seconds`` when it gives one (it wins over everything),
    else the fair limit of the policy's class (:mod:`cfr_gym.evaluation.fair`, parking), else the task's
    registered limit."""
    if scenario.max_seconds is not None:
        return math.ceil(scenario.max_seconds / step_seconds)
    if bound is not None:
        return math.ceil(bound.time_limit / step_seconds)
    return task_named(scenario.task).max_episode_steps


def _reset_options(scenario: Scenario) -> dict[str, Any] | None:
    return {"start_pose": list(scenario.start_pose)} if scenario.start_pose is not None else None


def _same_layout(space: Any, env_space: Any) -> bool:
    """Whether a policy's observation space has the env's layout (Box: shape; Dict: keys and shapes)."""
    spaces, env_spaces = getattr(space, "spaces", None), getattr(env_space, "spaces", None)
    if spaces is None or env_spaces is None:
        return spaces is None and env_spaces is None and tuple(space.shape) == tuple(env_space.shape)
    return set(spaces) == set(env_spaces) and all(spaces[k].shape == env_spaces[k].shape for k in spaces)


def _fits(policy: Any, env: Any) -> bool:
    space = getattr(policy, "observation_space", None)
    return space is None or _same_layout(space, env.observation_space)


def run_job(job: Job) -> dict[str, Any] | None:
    """One episode of one policy on one scenario; None if the policy does not fit the env."""
    scenario = job.scenario
    env = _make_env(scenario, job.policy.goal_conditioned)
    if env is None:
        return None
    policy = job.policy.build(env)
    if not _fits(policy, env):
        return None
    started = time.perf_counter()
    fair_extra: dict[str, Any] = {}
    bound = None
    if scenario.task == "parking":
        fair_extra["motion_class"] = motion_class_of(job.policy, policy, env)
        bound = parking_bound_of(scenario, env, fair_extra["motion_class"])
    steps = time_limit_steps(scenario, env.unwrapped.step_seconds, bound)
    record = run_episode(env, policy, seed=scenario.seed, options=_reset_options(scenario), max_steps=steps)
    metrics = task_named(scenario.task).metrics_function()(record)
    if scenario.task == "parking":
        metrics.update(friction_metrics(record))
        goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
        in_goal = start_in_success_region(env, scenario.start_pose, goal)
        metrics.update(bound_metrics(metrics, bound, in_goal))
        if bound is not None:
            fair_extra["bound_xy"] = bound_path_xy(scenario, bound)
    metrics.update(solve_time_of(policy))
    pose = record.info["true_pose"]
    keep = np.linspace(0, pose.shape[0] - 1, min(TRAJECTORY_POINTS, pose.shape[0])).astype(int)
    extra: dict[str, Any] = {}
    if record.path is not None:
        path = record.path
        extra["path_xy"] = np.column_stack([path.x, path.y])[:: max(1, path.x.size // 400)].tolist()
    if "goal_pose" in record.reset_info:
        extra["goal_pose"] = [float(v) for v in record.reset_info["goal_pose"]]
    if job.policy.seed_run is not None:
        extra["seed_run"] = job.policy.seed_run  # one training seed of a shipped agent pooled under its label
    return {
        "scenario": scenario.name,
        "task": scenario.task,
        "policy": job.policy.label,
        "metrics": metrics,
        "steps": record.steps,
        "wall_seconds": time.perf_counter() - started,
        "trajectory": pose[keep, :2].tolist(),
        **extra,
        **fair_extra,
    }


def plan_jobs(scenarios: list[Scenario], policies: list[PolicySpec]) -> list[Job]:
    """Every (scenario, policy) pair that fits, checked before any episode runs.

    Each scenario's env is built with its ``env_kwargs`` and reset with its seed and start, and
    every policy is built against every env it will meet; anything refused raises ``ValueError``
    naming the scenario or policy. An SB3 model whose observation space differs from a
    scenario's is left out of that scenario (as a parking policy is left out of a path scenario).
    An empty plan raises ``ValueError``.
    """
    if not scenarios:
        raise ValueError("no scenarios to run")
    if not policies:
        raise ValueError("no policies to run")
    jobs = []
    built: dict[tuple[str, str, str], bool] = {}
    for scenario in scenarios:
        wanted = [p for p in policies if scenario.task in p.tasks]
        if not wanted:
            continue
        try:
            env = _make_env(scenario)
            env.reset(seed=scenario.seed, options=_reset_options(scenario))
        except Exception as exc:  # any refusal of the env or its start names the scenario
            raise ValueError(
                f"scenario {scenario.name!r} ({scenario.env}, env_kwargs {scenario.env_kwargs}): {exc}"
            ) from exc
        env_key = dumps([scenario.env, scenario.env_kwargs], sort_keys=True)
        for spec in wanted:
            key = (spec.label, spec.target, env_key)
            if key not in built:
                try:
                    policy_env = _make_env(scenario, True) if spec.goal_conditioned else env
                    built[key] = policy_env is not None and _fits(spec.build(policy_env), policy_env)
                except Exception as exc:  # a policy that cannot serve this env
                    raise ValueError(f"policy {spec.label!r} on scenario {scenario.name!r}: {exc}") from exc
            if built[key]:
                jobs.append(Job(scenario, spec))
        env.close()
    if not jobs:
        names = sorted({p.label for p in policies})
        tasks = sorted({s.task for s in scenarios})
        raise ValueError(f"no episode to run: policies {names} fit none of the scenarios (tasks {tasks})")
    return jobs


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


def bound_path_xy(scenario: Scenario, bound: Any, points: int = 200) -> list[list[float]]:
    """The bound's shortest path (x, y) [m], for the trajectory plots."""
    from cfr_gym.paths.bounded_curvature import sample_path

    goal = scenario.env_kwargs.get("goal_pose", (0.0, 0.0, 0.0))
    path = sample_path(scenario.start_pose, goal, bound.radius, bound.motion_class, max(bound.length / points, 1e-3))
    return path.poses[:, :2].tolist()


def solve_time_of(policy: Any) -> dict[str, float]:
    """A policy's mean solve time per step [ms] when it records one (``solve_seconds``, the MPC)."""
    seconds = getattr(policy, "solve_seconds", None)
    if not seconds:
        return {}
    return {"solve_ms": 1000.0 * float(np.mean(seconds)), "solve_ms_max": 1000.0 * float(np.max(seconds))}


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


def run_benchmark(
    scenarios: list[Scenario],
    policies: list[PolicySpec],
    workers: int = 1,
    progress: bool = True,
    on_episode: Callable[[Job, dict[str, Any]], None] | None = None,
    finished: dict[str, dict[str, Any]] | None = None,
    backend: str = "local",
    address: str | None = None,
    engine: str = "fast",
    on_plan: Callable[[list[Job]], None] | None = None,
) -> list[dict[str, Any]]:
    """Every fitting (scenario, policy) pair; episodes in scenario-then-policy order.

    Args:
        scenarios, policies: what to run; checked first (:func:`plan_jobs`).
        workers: processes (1: in this process).
        progress: a progress bar on a terminal, plain progress lines elsewhere (:class:`Progress`).
        on_episode: called with each finished job and its episode as it completes (in completion
            order), e.g. to append it to ``episodes.jsonl``.
        finished: episodes already run, by ``dumps(job.key(), sort_keys=True)`` (``--resume``): not run again
            (a :class:`ResultsFolder`'s, checked by its ``start``).
        backend: ``"local"`` (this process or a process pool) or ``"ray"`` (each episode a Ray task:
            :mod:`cfr_gym.evaluation.ray_backend`; ``workers`` is then the CPUs of a Ray started here).
        address: the Ray cluster to join (``backend="ray"`` only; None starts Ray on this machine).
        engine: the physics of every env, ``"fast"`` or ``"mujoco"`` (:func:`with_engine`).
        on_plan: called with the planned jobs once every check passed, before any episode runs and
            before ``finished`` is read (:meth:`ResultsFolder.start` clears or checks its folder there).

    Raises:
        BenchmarkInterrupted: on Ctrl-C, or when ``on_episode`` raises ``OSError`` (a full disk), with
            the episodes finished and kept so far (queued jobs cancelled, running workers stopped).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if address is not None and backend != "ray":
        raise ValueError(f"--address {address!r} joins a Ray cluster: it needs --backend ray")
    jobs = plan_jobs(with_engine(scenarios, engine), policies)
    if on_plan is not None:
        on_plan(jobs)
    finished = finished or {}
    results: list[dict[str, Any] | None] = [None] * len(jobs)
    todo = []
    for i, job in enumerate(jobs):
        earlier = finished.get(dumps(job.key(), sort_keys=True))
        if earlier is not None:
            results[i] = earlier
        else:
            todo.append(i)
    bar = Progress(len(todo), progress)

    def done(i: int, episode: dict[str, Any] | None) -> None:
        results[i] = episode
        if episode is not None and on_episode is not None:
            try:
                on_episode(jobs[i], episode)
            except OSError as exc:  # e.g. a full disk: stop, keeping what was kept (not this one)
                results[i] = None
                raise BenchmarkInterrupted(kept(), len(jobs), exc) from exc
        bar.update(jobs[i].policy.label, jobs[i].scenario.name)

    def kept() -> list[dict[str, Any]]:
        return [r for r in results if r is not None]

    if backend == "ray" and todo:
        from cfr_gym.evaluation.ray_backend import run_jobs_on_ray

        try:
            run_jobs_on_ray([jobs[i] for i in todo], lambda k, episode: done(todo[k], episode), address, workers)
        except KeyboardInterrupt:
            raise BenchmarkInterrupted(kept(), len(jobs)) from None
    elif workers <= 1 or len(todo) <= 1:
        try:
            for i in todo:
                done(i, run_job(jobs[i]))
        except KeyboardInterrupt:
            raise BenchmarkInterrupted(kept(), len(jobs)) from None
    else:
        context = multiprocessing.get_context("spawn")
        pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_ignore_interrupt,
                                   initargs=(os.getpid(),))  # fmt: skip
        futures: dict[Future[Any], int] = {}
        try:
            futures = {pool.submit(run_job, jobs[i]): i for i in todo}
            for future in as_completed(futures):
                done(futures[future], future.result())
        except KeyboardInterrupt:
            _stop_pool(pool, futures)
            raise BenchmarkInterrupted(kept(), len(jobs)) from None
        except BaseException:
            _stop_pool(pool, futures)
            raise
        pool.shutdown()
    return kept()


def versions() -> dict[str, str]:
    """Versions of what produced the numbers."""
    import gymnasium
    import numba
    import scipy

    import cfr_gym

    out = {
        "cfr_gym": cfr_gym.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
    }
    try:
        import stable_baselines3

        out["stable_baselines3"] = stable_baselines3.__version__
    except ImportError:
        pass
    return out


def summarise(episodes: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Aggregates per task and policy: ``{task: {policy: {metric: {mean, std, n, ci_low, ci_high}}}}``."""
    out: dict[str, dict[str, Any]] = {}
    for task in TASKS:
        rows = [e for e in episodes if e["task"] == task]
        labels = list(dict.fromkeys(e["policy"] for e in rows))
        if labels:
            out[task] = {label: aggregate([e["metrics"] for e in rows if e["policy"] == label]) for label in labels}
    return out


def summary_markdown(
    summary: dict[str, dict[str, Any]], title: str, classes: dict[str, str] | None = None, compact: bool = False
) -> str:
    """The aggregates as markdown tables: mean (95 % CI) per metric; ``classes``: policy -> motion class.

    ``compact``: only each task's :attr:`~cfr_gym.tasks.TaskSpec.compact_columns`, in that order (the
    table the benchmark prints), without the episode counts; otherwise every column (``summary.md``).
    """
    classes = classes or {}
    lines = [f"# {title}", ""]
    for task, spec in TASKS.items():
        if task not in summary:
            continue
        by_key = {c[0]: c for c in spec.columns}
        columns = [by_key[key] for key in spec.compact_columns] if compact else list(spec.columns)
        lines += [f"## {spec.title}", ""]
        with_class = task == "parking" and bool(classes)
        fixed = ["policy", *(["class"] if with_class else []), *([] if compact else ["episodes"])]
        lines.append("| " + " | ".join([*fixed, *(c[1] for c in columns)]) + " |")
        lines.append("|---|" + ("---|" if with_class else "") + ("" if compact else "---:|") + "---:|" * len(columns))
        for label, metrics in summary[task].items():
            cells = [label, *([classes.get(label, "-")] if with_class else [])]
            if not compact:
                cells.append(str(max((m["n"] for m in metrics.values()), default=0)))
            cells += [_summary_cell(metrics.get(key), scale, fmt) for key, _, scale, fmt in columns]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines.append(
        "Means over episodes, 95 % bootstrap confidence interval in brackets; errors measured on the true pose."
        + (" Every metric, with the episode counts: `summary.md` in the results folder." if compact else "")
    )
    return "\n".join(lines)


def _summary_cell(metric: dict[str, float] | None, scale: float, fmt: str) -> str:
    """``mean (ci_low-ci_high)`` scaled and formatted; ``-`` for a metric no episode has."""
    if metric is None or not math.isfinite(metric["mean"]):
        return "-"
    cell = fmt.format(metric["mean"] * scale)
    if metric["n"] > 1 and math.isfinite(metric["ci_low"]):
        cell += f" ({fmt.format(metric['ci_low'] * scale)}-{fmt.format(metric['ci_high'] * scale)})"
    return cell


class ResultsFolder:
    """The benchmark's output folder: checked before the run, episodes appended as they finish.

    Args:
        folder: the ``--out`` folder (created if missing).
        force: remove an earlier benchmark's outputs there (results, summary, episodes, plots), once
            the run's arguments have been checked (:meth:`start`).
        resume: continue the earlier benchmark there: its finished episodes are kept and not rerun.

    Without either, a folder that already holds a benchmark raises ``ValueError``; so do a folder
    that cannot be written (checked by writing a probe file) and a folder holding a symbolic link
    where the benchmark writes or deletes (nothing is written or deleted through a link).

    :meth:`start` (``run_benchmark(on_plan=...)``), called once the jobs are planned, takes the
    folder's lock (a second benchmark into the same folder is refused while this one runs), removes
    the earlier outputs (``force``), or checks the earlier run against this one (``resume``): the
    same policy labels, the same scenarios and the same policy files (:data:`RUN_FILE`), and every
    episode line whole and unedited (its ``digest``); a line cut short by an interruption is cut
    off the file, and that episode runs again. Only then does :attr:`finished` hold the earlier
    episodes. :meth:`close` releases the lock.
    """

    def __init__(self, folder: Path, force: bool = False, resume: bool = False) -> None:
        if force and resume:
            raise ValueError("--force and --resume exclude each other: --force starts afresh, --resume continues")
        self.folder = Path(folder)
        self.force, self.resume = force, resume
        self.episodes_file = self.folder / EPISODES_FILE
        self._lock: int | None = None
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(f"--out {str(self.folder)!r} is a file, not a folder")
        if self.folder.is_dir():
            refuse_links(self.folder)
        earlier = [name for name in OUTPUT_FILES if (self.folder / name).exists()]
        if resume and not self.episodes_file.is_file():
            raise ValueError(f"--resume: {str(self.folder)!r} holds no {EPISODES_FILE} of an earlier run")
        if earlier and not (force or resume):
            raise ValueError(
                f"--out {str(self.folder)!r} already holds a benchmark ({', '.join(earlier)}); "
                "pass --force to overwrite it or --resume to continue it"
            )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            probe = self.folder / ".cfr-gym-write-test"
            write_no_follow(probe, "")
            probe.unlink()
        except OSError as exc:
            raise ValueError(f"--out {str(self.folder)!r} cannot be written: {exc}") from None
        #: the earlier run's episodes by job key (``--resume``), filled by :meth:`start` once checked
        self.finished: dict[str, dict[str, Any]] = {}
        self._fingerprints: dict[str, str] = {}

    def start(self, jobs: list[Job]) -> None:
        """Lock the folder, then clear it (``force``) or check the earlier run against ``jobs`` (``resume``)."""
        self._take_lock()
        refuse_links(self.folder)  # again: nothing is deleted or written through a link made since
        fingerprints = {}
        for job in jobs:
            key = (job.policy.label, job.policy.target)
            if key not in fingerprints:
                fingerprints[key] = job.policy.fingerprint()
        self._fingerprints = {dumps(job.key(), sort_keys=True): fingerprints[job.policy.label, job.policy.target]
                              for job in jobs}  # fmt: skip
        run = run_description(jobs, fingerprints)
        if self.force:
            for name in (*OUTPUT_FILES, RUN_FILE):
                (self.folder / name).unlink(missing_ok=True)
            for pattern in OUTPUT_PATTERNS:
                for old in self.folder.glob(pattern):
                    if old.is_file() and not old.is_symlink():
                        old.unlink()
        if self.resume:
            self._check_run(run)
            self.finished.update(self._read_finished())
        else:
            write_no_follow(self.folder / RUN_FILE, dumps(run, indent=1, sort_keys=True) + "\n")

    def close(self) -> None:
        """Release the folder's lock (the process's end releases it too)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _take_lock(self) -> None:
        if self._lock is not None:
            return
        lock = os.open(self.folder / LOCK_FILE, os.O_RDWR | os.O_CREAT | NO_FOLLOW, 0o644)
        try:
            import fcntl
        except ImportError:  # Windows: no advisory locks here
            self._lock = lock
            return
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(lock)
            raise ValueError(
                f"--out {str(self.folder)!r}: another benchmark is writing into this folder; "
                "wait for it to finish or choose another --out"
            ) from None
        self._lock = lock

    def _check_run(self, run: dict[str, Any]) -> None:
        file = self.folder / RUN_FILE
        if not file.is_file():
            raise ValueError(
                f"--resume: {str(self.folder)!r} holds no {RUN_FILE} (what the earlier run ran): it cannot be "
                "checked against this one; start afresh with --force"
            )
        try:
            earlier = json.loads(file.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"--resume: {file} cannot be read ({exc})") from None
        if not isinstance(earlier, dict) or earlier.get("schema") != RUN_SCHEMA:
            raise ValueError(f"--resume: {file} is not a {RUN_SCHEMA} file")
        if earlier.get("labels") != run["labels"]:
            raise ValueError(
                f"--resume: the earlier run in {str(self.folder)!r} ran policies {earlier.get('labels')}, this one "
                f"{run['labels']}: resume with the same --policies, or start afresh with --force"
            )
        if earlier.get("scenarios") != run["scenarios"]:
            names = sorted(s.get("name") for s in earlier.get("scenarios") or [] if isinstance(s, dict))
            raise ValueError(
                f"--resume: the earlier run in {str(self.folder)!r} ran other scenarios ({len(names)}: "
                f"{names[:5]}{' ...' if len(names) > 5 else ''}) than this one ({len(run['scenarios'])}): resume "
                "with the same --suite or --scenarios, or start afresh with --force"
            )
        changed = sorted(label for label, fp in run["policies"].items() if earlier.get("policies", {}).get(label) != fp)
        if changed:
            raise ValueError(
                f"--resume: the model file(s) of {changed} differ from those of the earlier run in "
                f"{str(self.folder)!r}: their episodes would be pooled with another model's; start afresh with --force"
            )

    def _read_finished(self) -> dict[str, dict[str, Any]]:
        finished = {}
        text = self.episodes_file.read_bytes()
        whole = text[: text.rfind(b"\n") + 1]  # a last line without its newline was cut short: it runs again
        lines = whole.decode("utf-8", errors="replace").splitlines()
        for number, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                episode = json.loads(line)
                stored = episode.pop("digest")
                key = dumps(episode["job"], sort_keys=True)
            except (json.JSONDecodeError, KeyError, AttributeError, TypeError):
                if number == len(lines):
                    whole = whole[: whole.rstrip(b"\n").rfind(b"\n") + 1]  # a garbled last line: cut, rerun
                    break
                raise ValueError(f"--resume: line {number} of {self.episodes_file} is not an episode") from None
            if stored != episode_digest(episode):
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} was edited or corrupted (its digest does not "
                    "match its content); start afresh with --force"
                )
            if key not in self._fingerprints:
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} is an episode this run does not plan "
                    f"({episode['job'].get('policy', {}).get('label')!r} on "
                    f"{episode['job'].get('scenario', {}).get('name')!r})"
                )
            if episode.get("policy_sha256") != self._fingerprints[key]:
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} came from another model file than "
                    f"{episode['job'].get('policy', {}).get('label')!r} has now; start afresh with --force"
                )
            episode.pop("job")
            episode.pop("policy_sha256")
            episode["metrics"] = {k: math.nan if v is None else v for k, v in episode["metrics"].items()}
            finished[key] = episode
        if len(whole) != len(text):
            with open(self.episodes_file, "r+b") as file:
                file.truncate(len(whole))
        return finished

    def append(self, job: Job, episode: dict[str, Any]) -> None:
        """Add one finished episode to ``episodes.jsonl`` with its digest (flushed: it survives an interruption)."""
        key = dumps(job.key(), sort_keys=True)
        fingerprint = self._fingerprints.get(key) or job.policy.fingerprint()
        line = json.loads(dumps({**episode, "job": job.key(), "policy_sha256": fingerprint}))
        line["digest"] = episode_digest(line)
        descriptor = os.open(self.episodes_file, os.O_WRONLY | os.O_APPEND | os.O_CREAT | NO_FOLLOW, 0o644)
        with os.fdopen(descriptor, "a") as file:
            file.write(dumps(line) + "\n")
            file.flush()


def episode_digest(line: dict[str, Any]) -> str:
    """The SHA-256 of an ``episodes.jsonl`` line's canonical JSON (its ``digest`` left out).

    The line holds the episode, its job (the scenario, the policy's label) and ``policy_sha256``
    (:meth:`PolicySpec.fingerprint`), so the digest ties the numbers to the scenario and model file
    they came from. It detects an edited, corrupted or misplaced line; it is not a signature: whoever
    edits a line can compute its digest again (docs/security.md).
    """
    body = {k: v for k, v in line.items() if k != "digest"}
    return hashlib.sha256(dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def run_description(jobs: list[Job], fingerprints: dict[tuple[str, str], str]) -> dict[str, Any]:
    """What ``--resume`` checks (:data:`RUN_FILE`): the labels, the scenarios, each label's model files."""
    scenarios = {job.scenario.name: job.scenario.to_dict() for job in jobs}
    policies: dict[str, str] = {}
    for (label, target), fingerprint in fingerprints.items():
        policies[label] = " | ".join(sorted({*policies.get(label, "").split(" | "), f"{target}: {fingerprint}"} - {""}))
    return {
        "schema": RUN_SCHEMA,
        "labels": sorted({job.policy.label for job in jobs}),
        "scenarios": [strict_json(scenarios[name]) for name in sorted(scenarios)],
        "policies": dict(sorted(policies.items())),
    }


def refuse_links(folder: Path) -> None:
    """Refuse ``folder`` if it, one level down, or in a sub-folder the benchmark writes, holds a symbolic link."""
    entries = list(os.scandir(folder))
    for sub in {pattern.split("/", 1)[0] for pattern in OUTPUT_PATTERNS if "/" in pattern}:
        if (folder / sub).is_dir() and not (folder / sub).is_symlink():
            entries += list(os.scandir(folder / sub))
    for entry in entries:
        if entry.is_symlink():
            raise ValueError(
                f"--out {str(folder)!r} holds a symbolic link, {entry.path}: a benchmark never writes or deletes "
                "through one; remove it or choose another --out"
            )


def write_no_follow(path: Path, text: str) -> None:
    """Write ``text`` to ``path``, refusing (``OSError``) to follow a symbolic link there."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | NO_FOLLOW, 0o644)
    with os.fdopen(descriptor, "w") as file:
        file.write(text)


def write_outputs(
    out_dir: Path,
    suite_name: str,
    seed: int,
    episodes: list[dict[str, Any]],
    scenarios: list[Scenario],
    plots: bool = True,
    complete: bool = True,
    planned: int | None = None,
    overwrite: bool = False,
    engine: str = "fast",
) -> str:
    """results.json, summary.md and plots in ``out_dir``; returns the compact summary the benchmark prints.

    ``summary.md`` has every metric of every task (:attr:`~cfr_gym.tasks.TaskSpec.columns`); the markdown
    returned, the columns compared first (:attr:`~cfr_gym.tasks.TaskSpec.compact_columns`); both end
    with the normalised score.

    ``complete`` is False for an interrupted run (of ``planned`` episodes). An existing
    ``results.json`` raises ``ValueError`` unless ``overwrite`` (the CLI checks its folder first:
    :class:`ResultsFolder`).
    """
    if (out_dir / "results.json").exists() and not overwrite:
        raise ValueError(f"{str(out_dir / 'results.json')!r} exists; pass overwrite=True (--force) to replace it")
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(episodes)
    results = {
        "schema": RESULTS_SCHEMA,
        "suite": suite_name,
        "suite_version": SUITE_VERSION,
        "seed": seed,
        "engine": engine,
        "physics_version": PHYSICS_VERSION,
        "complete": bool(complete),
        "episodes_planned": len(episodes) if planned is None else int(planned),
        "episodes_done": len(episodes),
        "versions": versions(),
        "scenarios": [s.to_dict() for s in scenarios],
        "episodes": [
            {k: v for k, v in e.items() if k not in ("trajectory", "path_xy", "goal_pose", "bound_xy")}
            for e in episodes
        ],
        "aggregates": summary,
    }
    if engine == "mujoco":  # its version, without importing it
        from importlib.metadata import version

        results["versions"]["mujoco"] = version("mujoco")
    write_no_follow(out_dir / "results.json", dumps(results, indent=1))
    title = f"cfr-gym benchmark: suite {suite_name!r}" + ("" if engine == "fast" else f" on the {engine} engine")
    if not complete:
        title += f" (interrupted: {len(episodes)} of {results['episodes_planned']} episodes)"
    classes = {e["policy"]: e["motion_class"] for e in episodes if "motion_class" in e}
    score = score_section(episodes)
    write_no_follow(out_dir / "summary.md", summary_markdown(summary, title, classes) + score + "\n")
    if plots:
        from cfr_gym.evaluation.benchmark_plots import plot_metric_bars, plot_trajectories

        plot_trajectories(episodes, out_dir / "trajectories")
        plot_metric_bars(summary, out_dir)
        review_plots(episodes, out_dir)
    return summary_markdown(summary, title, classes, compact=True) + score


def score_section(episodes: list[dict[str, Any]]) -> str:
    """Markdown: IQM of the normalised score with stratified-bootstrap 95 % CIs (rliable), per policy.

    Empty when no episode has a score. Without rliable, a line saying so (and how to install it);
    a policy without a score on every (run, scenario) cell is named below the table, not dropped silently.
    """
    if not any("score" in e.get("metrics", {}) for e in episodes):
        return ""
    heading = ["", "", "## Normalised parking score (bound time / time to goal, 0 on failure)", ""]
    try:
        from cfr_gym.evaluation.statistics import incomplete_scores, iqm_intervals, score_matrices

        matrices = score_matrices(episodes)
        intervals = iqm_intervals(matrices, reps=2000) if matrices else {}
    except ImportError:
        return "\n".join([*heading, 'Not computed: rliable is not installed (pip install "cfr-gym[plan]").'])
    classes = {e["policy"]: e.get("motion_class", "-") for e in episodes}
    lines = [*heading, "| policy | class | runs x scenarios | IQM (95 % CI) |", "|---|---|---:|---:|"]
    for name, est in intervals.items():
        shape = matrices[name].shape
        lines.append(
            f"| {name} | {classes[name]} | {shape[0]} x {shape[1]} | {est.value:.2f} ({est.low:.2f}-{est.high:.2f}) |"
        )
    left_out = incomplete_scores(episodes)
    if left_out:
        lines += ["", "Left out of the score (the aggregate needs every run on every scenario):"]
        lines += [f"- {name}: {why}" for name, why in left_out.items()]
    return "\n".join(lines)


def review_plots(episodes: list[dict[str, Any]], out_dir: Path) -> None:
    """The Pareto plots, performance profiles and bound overlays (skipped without rliable)."""
    from cfr_gym.evaluation.review_plots import plot_bound_overlays, plot_pareto, plot_performance_profiles

    plot_pareto(episodes, out_dir)
    plot_bound_overlays(episodes, out_dir / "bounds")
    try:
        plot_performance_profiles(episodes, out_dir)
    except ImportError:
        pass
