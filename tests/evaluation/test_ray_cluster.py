"""The benchmark on a two-node Ray cluster simulated on this machine (``ray.cluster_utils.Cluster``, one CPU a
node): the episodes spread over both nodes, and a node lost mid-run loses no episode (its tasks run again)."""

from __future__ import annotations

import inspect
import json
import os
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import pytest

import cfr_gym.evaluation.benchmark as bench
from cfr_gym.evaluation.policies import PolicySpec, parse_policies
from cfr_gym.evaluation.ray_backend import run_jobs_on_ray
from cfr_gym.evaluation.scenarios import scenario_from_dict

ray = pytest.importorskip("ray", reason='the Ray backend needs ray (pip install "cfr-gym[ray]")')
cluster_utils = pytest.importorskip("ray.cluster_utils")

TESTS = Path(__file__).resolve().parent


def parking_start(name: str, seed: int) -> bench.Scenario:
    """A 2 s parking scenario from (-1 m, 0.5 m)."""
    return scenario_from_dict({"name": name, "env": "CFRParking-v1", "env_kwargs": {}, "start_pose": [-1.0, 0.5, 0.0],
                               "max_seconds": 2, "seed": seed})  # fmt: skip


def canonical(episodes: list[dict]) -> list[str]:
    """Episodes as JSON text without their timing (NaN equals NaN; equal text is equal floats bit for bit)."""
    return [json.dumps({k: v for k, v in e.items() if k != "wall_seconds"}, sort_keys=True) for e in episodes]


@dataclass(frozen=True)
class SaysWhereItRuns(PolicySpec):
    """The zero policy, which leaves a file ``<folder>/<pid>-<ns>@<node id>`` as each attempt starts and then waits
    ``pause`` [s]: a task is then seen running on a node, long enough to lose that node under it."""

    folder: str = ""
    pause: float = 0.0

    def build(self, env):
        node = ray.get_runtime_context().get_node_id()
        Path(self.folder, f"{os.getpid()}-{time.monotonic_ns()}@{node}").touch()
        time.sleep(self.pause)
        return super().build(env)


@pytest.fixture
def two_nodes():
    """A head and a worker node, one CPU each; this process is the driver (connected to the head)."""
    options = (
        {"enable_token_auth": False}
        if "enable_token_auth" in inspect.signature(cluster_utils.Cluster).parameters
        else {}
    )
    cluster = cluster_utils.Cluster(initialize_head=True, head_node_args={"num_cpus": 1}, **options)
    worker = cluster.add_node(num_cpus=1)
    cluster.wait_for_nodes()
    python_path = os.pathsep.join(p for p in (str(TESTS), os.environ.get("PYTHONPATH")) if p)  # keep the caller's
    ray.init(address=cluster.address, log_to_driver=False, runtime_env={"env_vars": {"PYTHONPATH": python_path}})
    yield cluster, worker
    ray.shutdown()
    cluster.shutdown()


def test_episodes_spread_over_both_nodes_and_a_node_lost_mid_run_loses_none(two_nodes, tmp_path):
    cluster, worker = two_nodes
    head_id, worker_id = cluster.head_node.node_id, worker.node_id
    runs = [parking_start(f"p{i}", seed=i) for i in range(8)]
    spec = SaysWhereItRuns("zero", "baseline", "zero", ("parking",), folder=str(tmp_path), pause=0.5)
    jobs = bench.plan_jobs(runs, [spec])
    finished: dict[int, dict] = {}
    node_of: dict[int, str] = {}
    removed_with_a_task_on_it = threading.Event()

    def worker_has_returned_one_and_holds_another() -> bool:
        returned = list(node_of.values()).count(worker_id)  # episodes the driver has received from the worker
        started = len(list(tmp_path.glob(f"*@{worker_id}")))
        return 1 <= returned < started

    def remove_the_worker_node_once_it_has_a_second_task():
        # once the driver holds an episode of the worker and the worker holds an attempt whose episode the
        # driver has not received: the episodes have spread, and removing the node loses that attempt (on a
        # loaded machine the driver can take longer to fetch a result than the worker takes to start the next)
        deadline = time.monotonic() + 120
        while not worker_has_returned_one_and_holds_another() and time.monotonic() < deadline:
            time.sleep(0.02)
        cluster.remove_node(worker, allow_graceful=False)  # as a machine that goes away: no goodbye
        removed_with_a_task_on_it.set()

    remover = threading.Thread(target=remove_the_worker_node_once_it_has_a_second_task)
    remover.start()
    run_jobs_on_ray(jobs, lambda i, episode: finished.__setitem__(i, episode), node_of=node_of)
    remover.join()
    assert removed_with_a_task_on_it.is_set()

    assert set(node_of.values()) == {head_id, worker_id}  # both nodes returned episodes
    started_on_worker = len(list(tmp_path.glob(f"*@{worker_id}")))
    attempts = len(list(tmp_path.iterdir()))
    assert started_on_worker >= 2 and attempts > len(jobs)  # the task lost with the node ran a second time
    assert sorted(finished) == list(range(len(jobs)))  # no episode lost
    local = bench.run_benchmark(runs, parse_policies("zero", []), progress=False)
    assert canonical([finished[i] for i in range(len(jobs))]) == canonical(local)
