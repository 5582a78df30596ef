"""Print the costs docs/scaling.md quotes: Ray's own, and RLlib's sampling on the native env and its own.

    python tools/measure_scaling.py ray      # ray.init/shutdown, no-op tasks, the quick suite on a warm Ray
    python tools/measure_scaling.py rllib    # env steps/s of RLlib's env runner, native vs SYNC; PPO iterations

Each figure is the median of three (the machine may be shared: run it under ``nice`` beside other
work and say so). Two CPUs, as the docs' figures; the benchmark's own wall times come from the
command line (``/usr/bin/time cfr-gym benchmark ... --backend local|ray``).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from typing import Any

import ray

CPUS = 2


def _noop() -> None:
    return None


def ray_costs() -> dict[str, Any]:
    """[s] starting and stopping Ray here, a no-op task (batched and one at a time), the quick suite warm."""
    import cfr_gym.evaluation.benchmark as bench
    from cfr_gym.evaluation.policies import default_policy_names, parse_policies
    from cfr_gym.evaluation.scenarios import suite

    starts, stops = [], []
    for _ in range(3):
        started = time.perf_counter()
        ray.init(num_cpus=CPUS, include_dashboard=False, log_to_driver=False)
        starts.append(time.perf_counter() - started)
        started = time.perf_counter()
        ray.shutdown()
        stops.append(time.perf_counter() - started)
    ray.init(num_cpus=CPUS, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(_noop)
    ray.get([task.remote() for _ in range(20)])  # the workers started
    batched, one_by_one, warm = [], [], []
    for _ in range(3):
        started = time.perf_counter()
        ray.get([task.remote() for _ in range(500)])
        batched.append((time.perf_counter() - started) / 500)
        started = time.perf_counter()
        for _ in range(50):
            ray.get(task.remote())
        one_by_one.append((time.perf_counter() - started) / 50)
    policies = parse_policies(None, default_policy_names())
    for _ in range(3):  # the first also imports cfr-gym in the workers and compiles the simulator there
        started = time.perf_counter()
        episodes = bench.run_benchmark(suite("quick"), policies, progress=False, backend="ray")
        warm.append(time.perf_counter() - started)
    ray.shutdown()
    return {
        "ray_init_s": statistics.median(starts),
        "ray_shutdown_s": statistics.median(stops),
        "noop_task_batched_s": statistics.median(batched),
        "noop_task_one_at_a_time_s": statistics.median(one_by_one),
        "quick_suite_on_a_running_ray_s": statistics.median(warm),
        "quick_suite_runs_s": warm,
        "quick_suite_episode_seconds": sum(e["wall_seconds"] for e in episodes),
        "episodes": len(episodes),
    }


def rllib_costs() -> dict[str, Any]:
    """[env steps/s] of the driver's env runner and [s] per PPO iteration, native batched env vs RLlib SYNC."""
    from cfr_gym.agents.rllib import ppo_config, sampling_rate

    ray.init(num_cpus=CPUS, include_dashboard=False, log_to_driver=False)
    out: dict[str, Any] = {}
    for num_envs in (8, 32):
        for native in (True, False):
            algo = ppo_config("CFRParking-v1", num_envs=num_envs, native=native).build_algo()
            rates = [sampling_rate(algo, 20_000) for _ in range(3)]
            iterations = []
            if num_envs == 32:
                for _ in range(3):
                    started = time.perf_counter()
                    algo.train()
                    iterations.append(time.perf_counter() - started)
            algo.stop()
            out[f"{'native' if native else 'sync'}_{num_envs}"] = {
                "sampling_steps_per_s": statistics.median(rates),
                "sampling_runs": rates,
                "ppo_iteration_s": statistics.median(iterations) if iterations else None,
                "ppo_iteration_runs": iterations,
            }
    ray.shutdown()
    return out


if __name__ == "__main__":
    what = sys.argv[1:] or ["ray"]
    measures = {"ray": ray_costs, "rllib": rllib_costs}
    unknown = [w for w in what if w not in measures]
    if unknown:
        sys.exit(f"measure_scaling.py: unknown {unknown[0]!r}; choose from {sorted(measures)}")
    print(json.dumps({w: measures[w]() for w in what}, indent=1))
