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

The benchmark is four modules, each importing only those below it (no circle:
``tests/evaluation/test_benchmark_modules.py``): :mod:`~cfr_gym.evaluation.benchmark_jobs` (the jobs, planning,
one episode: :func:`run_job`), :mod:`~cfr_gym.evaluation.benchmark_backends` (this process or a
process pool, Ctrl-C, :class:`Progress`) and :mod:`~cfr_gym.evaluation.ray_backend` (Ray tasks),
:mod:`~cfr_gym.evaluation.benchmark_report` (the results folder, ``results.json``, the tables and
plots), and this one: :func:`run_benchmark`, and their public names re-exported. None names a
task: what a task adds to its episodes is its spec's episode hook (:mod:`cfr_gym.evaluation.episode_hook`).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from cfr_gym.evaluation.benchmark_backends import (
    BACKENDS,
    BenchmarkInterrupted,
    Progress,
    format_elapsed,
    run_in_process,
    run_on_pool,
)
from cfr_gym.evaluation.benchmark_jobs import (
    ENGINES,
    TRAJECTORY_POINTS,
    Job,
    dumps,
    plan_jobs,
    run_job,
    solve_time_of,
    strict_json,
    time_limit_steps,
    with_engine,
)
from cfr_gym.evaluation.benchmark_report import (
    EPISODES_FILE,
    LOCK_FILE,
    OUTPUT_FILES,
    OUTPUT_PATTERNS,
    RESULTS_SCHEMA,
    RUN_FILE,
    RUN_SCHEMA,
    ResultsFolder,
    episode_digest,
    refuse_links,
    review_plots,
    run_description,
    score_section,
    summarise,
    summary_markdown,
    versions,
    write_no_follow,
    write_outputs,
)
from cfr_gym.evaluation.policies import PolicySpec
from cfr_gym.evaluation.scenarios import Scenario

__all__ = [
    "BACKENDS",
    "ENGINES",
    "EPISODES_FILE",
    "LOCK_FILE",
    "OUTPUT_FILES",
    "OUTPUT_PATTERNS",
    "RESULTS_SCHEMA",
    "RUN_FILE",
    "RUN_SCHEMA",
    "TRAJECTORY_POINTS",
    "BenchmarkInterrupted",
    "Job",
    "PolicySpec",
    "Progress",
    "ResultsFolder",
    "Scenario",
    "dumps",
    "episode_digest",
    "format_elapsed",
    "plan_jobs",
    "refuse_links",
    "review_plots",
    "run_benchmark",
    "run_description",
    "run_job",
    "score_section",
    "solve_time_of",
    "strict_json",
    "summarise",
    "summary_markdown",
    "time_limit_steps",
    "versions",
    "with_engine",
    "write_no_follow",
    "write_outputs",
]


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

    run = run_job  # read here, when the run starts: whoever replaces this module's run_job (a test) is obeyed
    try:
        if backend == "ray" and todo:
            from cfr_gym.evaluation.ray_backend import run_jobs_on_ray

            run_jobs_on_ray([jobs[i] for i in todo], lambda k, episode: done(todo[k], episode), address, workers)
        elif workers <= 1 or len(todo) <= 1:
            run_in_process(jobs, todo, run, done)
        else:
            run_on_pool(jobs, todo, run, done, workers)
    except KeyboardInterrupt:
        raise BenchmarkInterrupted(kept(), len(jobs)) from None
    return kept()
