"""The benchmark on Ray: each episode (policy, scenario, seed) one Ray task, on one machine or a cluster.

    cfr-gym benchmark --suite standard --backend ray                  # Ray started here, --workers CPUs
    cfr-gym benchmark --suite standard --backend ray --address auto   # joins a running cluster

A task runs :func:`cfr_gym.evaluation.benchmark_jobs.run_job`, the very function the local process
pool runs, on the same :class:`~cfr_gym.evaluation.benchmark_jobs.Job`: the scenario's seed fixes the
episode, so the episodes are those of the local backend, bit for bit (their ``wall_seconds``
aside). Episodes come back as they finish and are handed on at once (``episodes.jsonl`` grows as
on the local backend, so ``--resume`` works the same). A task whose worker process or node is lost
runs again elsewhere (Ray's ``max_retries``); an exception inside an episode is a bug or a bad
input and is raised, never retried. Ctrl-C cancels every outstanding task (``ray.cancel``).

Every machine of a cluster needs the same cfr-gym (and the same Python packages) installed:
the tasks import it there; nothing is shipped with them but the job itself.

This module imports only :mod:`cfr_gym.evaluation.benchmark_jobs` of the benchmark (in the task),
never :mod:`cfr_gym.evaluation.benchmark`, which calls it.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

#: how often a task lost with its worker or node runs again before the benchmark gives up
MAX_RETRIES = 3


def ray_module() -> Any:
    """``ray``, or a ``ValueError`` naming the extra that installs it."""
    try:
        import ray
    except ImportError:
        raise ValueError('--backend ray needs ray, which is not installed: pip install "cfr-gym[ray]"') from None
    return ray


def connect(address: str | None, num_cpus: int | None) -> bool:
    """Connect this process to Ray unless it already is; True if this call connected it.

    Args:
        address: a cluster's address (``auto``, ``HOST:6379``, ``ray://HOST:10001``); None starts
            Ray on this machine.
        num_cpus: the CPUs a Ray started here may use (the ``--workers``); ignored with an address
            (the cluster's nodes declared theirs at ``ray start``).
    """
    ray = ray_module()
    if ray.is_initialized():
        return False
    options: dict[str, Any] = {"log_to_driver": False, "include_dashboard": False}
    if address is None:
        ray.init(num_cpus=num_cpus, **options)
    else:
        check_answers(address)
        ray.init(address=address, **options)
    return True


#: how long a cluster's address has to accept a connection [s]
CONNECT_SECONDS = 10.0


def check_answers(address: str, timeout: float = CONNECT_SECONDS) -> None:
    """Refuse, in one line, a ``HOST:PORT`` (or ``ray://HOST:PORT``) address that does not accept a TCP
    connection within ``timeout`` [s]; Ray itself would wait much longer. ``auto`` and ``local`` are left to Ray."""
    import socket

    target = address.removeprefix("ray://")
    host, colon, port = target.rpartition(":")
    if not colon or not port.isdigit():
        if address not in ("auto", "local"):
            raise ValueError(f"--address {address!r}: give auto, HOST:PORT or ray://HOST:PORT")
        return
    try:
        socket.create_connection((host.strip("[]"), int(port)), timeout=timeout).close()
    except OSError as exc:
        raise ValueError(
            f"--address {address!r} does not answer ({exc or 'no connection'} within {timeout:g} s): "
            "is the cluster's head running there?"
        ) from None


@contextmanager
def ray_session(address: str | None, num_cpus: int | None) -> Iterator[Any]:
    """``ray``, connected for the block (see :func:`connect`); shut down after it only if this call connected it."""
    ray = ray_module()
    connected_here = connect(address, num_cpus)
    try:
        yield ray
    finally:
        if connected_here:
            ray.shutdown()


@contextmanager
def cancelling(ray: Any, refs: list[Any]) -> Iterator[None]:
    """On any exception in the block (Ctrl-C, a failed task), cancel the tasks of ``refs`` still running, then re-raise.

    ``refs`` is read when the exception arrives, so a caller may shrink it to the outstanding ones.
    """
    try:
        yield
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise


def _run_job_on_node(job: Any, tasks: tuple[Any, ...] = ()) -> tuple[dict[str, Any] | None, str]:
    """One episode (:func:`run_job`) and the id of the Ray node that ran it; ``tasks``: the driver's tasks
    beyond the built-in ones, registered on the worker first (:func:`~cfr_gym.evaluation.benchmark_jobs.user_tasks`)."""
    import ray

    from cfr_gym.evaluation.benchmark_jobs import register_tasks, run_job

    register_tasks(tasks)
    return run_job(job), ray.get_runtime_context().get_node_id()


def _episode_task(max_retries: int) -> Any:
    """The episode as a Ray remote function: one CPU each, retried when its worker dies."""
    ray = ray_module()
    return ray.remote(num_cpus=1, max_retries=max_retries, retry_exceptions=False)(_run_job_on_node)


def run_jobs_on_ray(
    jobs: list[Any],
    done: Callable[[int, dict[str, Any] | None], None],
    address: str | None = None,
    num_cpus: int | None = None,
    max_retries: int = MAX_RETRIES,
    node_of: dict[int, str] | None = None,
) -> None:
    """Run each job as a Ray task and call ``done(index, episode)`` as each one finishes.

    Args:
        jobs: the benchmark's jobs to run (``index`` is the position in this list).
        done: called in completion order, in this process, with the job's index and its episode
            (None where the policy does not fit the env, as :func:`run_job` returns).
        address, num_cpus: see :func:`connect`; when Ray is already connected (a test's
            ``ray.init``), that connection is used and left open.
        max_retries: runs of a task lost with its worker or node (``>= 0``).
        node_of: if given, filled with the Ray node id each job's episode ran on, by index.

    Raises:
        KeyboardInterrupt: after cancelling every outstanding task (the finished ones were handed to ``done``).
        Whatever an episode raised (the other tasks are cancelled first).
    """
    if max_retries < 0:
        raise ValueError(f"max_retries must be >= 0, got {max_retries}")
    with ray_session(address, num_cpus) as ray:
        task = _episode_task(max_retries)
        from cfr_gym.evaluation.benchmark_jobs import user_tasks

        tasks = user_tasks()  # a task registered here runs on the workers too
        index_of = {task.remote(job, tasks): i for i, job in enumerate(jobs)}
        pending = list(index_of)
        with cancelling(ray, pending):  # Ctrl-C, a failed episode, a failing done(): nothing outstanding keeps running
            while pending:
                ready, pending[:] = ray.wait(pending, num_returns=1)
                for ref in ready:
                    episode, node = ray.get(ref)
                    if node_of is not None:
                        node_of[index_of[ref]] = node
                    done(index_of[ref], episode)
