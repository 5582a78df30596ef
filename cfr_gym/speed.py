"""Throughput benchmarks: ``cfr-gym speed`` prints them, ``cfr-gym speed --json`` as one JSON object.

Every figure is the median over several timed repeats after a warm-up (these machines are shared
and noisy), in robot-substeps per second: robots x 1 kHz ticks simulated per wall-clock second.
"""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from cfr_gym.envs.robot_batch import PHYSICS_HZ
from cfr_gym.sim import CFRSimulator, SimConfig
from cfr_gym.tasks import TASKS

CONTACTS = ("rolling", "friction")
"""v1 (``SimConfig(contact="rolling")``) and v2 (the default), measured side by side."""


@dataclass(frozen=True)
class SpeedResult:
    """One throughput figure.

    Attributes:
        name: what was measured.
        rate: median rate [units per second].
        unit: what ``rate`` counts.
        repeats: timed repeats behind the median.
        spread: (max - min) / median over the repeats.
    """

    name: str
    rate: float
    unit: str
    repeats: int
    spread: float


def _median_rate(work: Callable[[], int], repeats: int, name: str, unit: str) -> SpeedResult:
    work()  # warm-up: compilation, caches
    rates = []
    for _ in range(repeats):
        start = time.perf_counter()
        amount = work()
        rates.append(amount / (time.perf_counter() - start))
    median = statistics.median(rates)
    return SpeedResult(name, median, unit, repeats, (max(rates) - min(rates)) / median)


def _label(contact: str) -> str:
    """Name suffix: none for the default (v2) contact, so its figures keep their names."""
    return " (v1 rolling contact)" if contact == "rolling" else ""


def simulator_rate(
    num_robots: int, substeps: int = 50, calls: int = 200, repeats: int = 5, contact: str = "friction"
) -> SpeedResult:
    """Robot-substeps/s of :class:`CFRSimulator` advancing ``num_robots`` robots ``substeps`` ticks a call."""
    sim = CFRSimulator(num_robots, config=SimConfig(contact=contact))
    sim.reset()
    rng = np.random.default_rng(0)
    u = rng.uniform(0.05, 0.3, num_robots)
    c = rng.uniform(-2.0, 2.0, num_robots)
    sim.command_motion(u, c)

    def work() -> int:
        for _ in range(calls):
            sim.advance(substeps)
        return num_robots * substeps * calls

    name = f"simulator{_label(contact)}, N={num_robots}, {substeps} substeps/call"
    return _median_rate(work, repeats, name, "robot-substeps/s")


def env_rate(env_id: str, steps: int = 5000, repeats: int = 5, contact: str = "friction", **kwargs: Any) -> SpeedResult:
    """Steps/s of one env made by ``gym.make`` (with its wrappers, and ``kwargs``), under random actions."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    env = gym.make(env_id, sim_config=SimConfig(contact=contact), **kwargs)
    env.reset(seed=0)
    shape = env.action_space.shape
    assert shape is not None  # a Box
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *shape)).astype(np.float32)

    def work() -> int:
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return steps

    return _median_rate(work, repeats, f"{env_id}{_label(contact)}, single env (gym.make)", "env-steps/s")


def _threads_label(threads: int) -> str:
    """Name suffix: none for the default (one thread), else how many."""
    return "" if threads == 1 else (", all threads" if threads == 0 else f", {threads} threads")


def vector_env_rate(
    env_id: str,
    num_envs: int = 1024,
    steps: int = 50,
    repeats: int = 5,
    contact: str = "friction",
    threads: int = 1,
    **kwargs: Any,
) -> SpeedResult:
    """Env-steps/s of the native vector env (``gym.make_vec(..., "vector_entry_point")``, with ``kwargs``)."""
    import gymnasium as gym

    import cfr_gym  # noqa: F401

    config = SimConfig(contact=contact, threads=threads)
    envs = gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", sim_config=config, **kwargs)
    envs.reset(seed=0)
    shape = envs.action_space.shape
    assert shape is not None  # a Box
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, *shape)).astype(np.float32)

    def work() -> int:
        for action in actions:
            envs.step(action)
        return steps * num_envs

    name = f"{env_id}{_label(contact)}, vector env N={num_envs}{_threads_label(threads)}"
    return _median_rate(work, repeats, name, "env-steps/s")


def sb3_ppo_rate(
    n_envs: int = 64, threads: int = 1, rollouts: int = 2, repeats: int = 3, n_steps: int = 128
) -> SpeedResult | None:
    """Env-steps/s of SB3 PPO learning on ``make_sb3_vec_env("CFRParking-v1", n_envs)``, when SB3 is installed.

    The learner (64-64 MLP, ``n_steps`` a rollout, 4 epochs, minibatch 2,048, on the CPU) runs beside
    the env in one process, as in a training script: this is where the kernel's threads and the
    learner's compete for the cores.
    """
    try:
        from stable_baselines3 import PPO
    except ImportError:
        return None
    from cfr_gym.envs.sb3 import make_sb3_vec_env

    venv = make_sb3_vec_env("CFRParking-v1", n_envs, seed=0, sim_config=SimConfig(threads=threads))
    model = PPO(
        "MlpPolicy", venv, n_steps=n_steps, batch_size=min(2048, n_steps * n_envs), n_epochs=4, seed=0,
        device="cpu", verbose=0, policy_kwargs={"net_arch": [64, 64]},
    )  # fmt: skip

    def work() -> int:
        steps = rollouts * n_steps * n_envs
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        return steps

    name = f"SB3 PPO learning on make_sb3_vec_env(n_envs={n_envs}){_threads_label(threads)}"
    return _median_rate(work, repeats, name, "env-steps/s")


def highway_parking_rate(steps: int = 300, repeats: int = 3) -> SpeedResult | None:
    """Steps/s of highway-env's parking-v0, for scale, when highway-env is installed."""
    try:
        import gymnasium as gym
        import highway_env  # noqa: F401
    except ImportError:
        return None
    env = gym.make("parking-v0")
    env.reset(seed=0)

    def work() -> int:
        for _ in range(steps):
            _, _, terminated, truncated, _ = env.step(env.action_space.sample())
            if terminated or truncated:
                env.reset()
        return steps

    return _median_rate(work, repeats, "highway-env parking-v0, single env (for scale)", "env-steps/s")


def _ratio(name: str, numerator: SpeedResult, denominator: SpeedResult) -> SpeedResult:
    repeats = min(numerator.repeats, denominator.repeats)
    return SpeedResult(name, numerator.rate / denominator.rate, "ratio", repeats, 0.0)


def _physics_ceiling(label: str, batch_physics: SpeedResult, single: SpeedResult, control_hz: int) -> SpeedResult:
    """The most the vector env at N = 1,024 can gain over the single env: its physics alone, in env-steps/s.

    Every robot of the batch still runs its 1 kHz ticks, one after another on the default single
    thread, so the vector env cannot step faster than the simulator at N = 1,024 (robot-substeps/s
    over the ticks of one ``control_hz`` step); the ratio of that to the single env bounds the
    vector env's.
    """
    ticks = PHYSICS_HZ // control_hz
    physics = SpeedResult(batch_physics.name, batch_physics.rate / ticks, "env-steps/s", batch_physics.repeats, 0.0)
    return _ratio(f"{label}: ceiling of that ratio, the physics alone at N=1024 / single env", physics, single)


def run_speed_suite(quick: bool = False) -> dict[str, object]:
    """All throughput figures, v1 and v2 side by side, with the machine they were measured on.

    Besides the rates: each registered task's single env against highway-env's parking-v0 (when
    installed), and its vector env (N = 1,024) against its single env, as ratios of env-steps/s,
    with the ceiling the physics alone puts on the latter (:func:`_physics_ceiling`).
    """
    results = []
    batch_physics = {}
    for contact in CONTACTS:
        results.append(simulator_rate(1, calls=200 if quick else 2000, contact=contact))
        batch_physics[contact] = simulator_rate(1024, calls=2 if quick else 20, contact=contact)
        results.append(batch_physics[contact])
    highway = highway_parking_rate(steps=30 if quick else 300)
    ratios = []
    for task in TASKS.values():
        env_id, kwargs = task.env_id, dict(task.speed_kwargs)
        for contact in CONTACTS:
            repeats = 2 if quick else 5
            single = env_rate(env_id, steps=300 if quick else 5000, repeats=repeats, contact=contact, **kwargs)
            vector = vector_env_rate(env_id, steps=3 if quick else 50, repeats=repeats, contact=contact, **kwargs)
            results += [single, vector]
            label = f"{env_id}{_label(contact)}"
            if highway is not None:
                ratios.append(_ratio(f"{label}: single env / highway-env parking-v0", single, highway))
            ratios.append(_ratio(f"{label}: vector env N=1024 / single env", vector, single))
            control_hz = int(kwargs.get("control_hz", 20))  # the envs' default policy rate
            ratios.append(_physics_ceiling(label, batch_physics[contact], single, control_hz))
    if highway is not None:
        results.append(highway)
    # the kernel's threading: the default (one thread) against all of numba's, alone and beside a learner
    for num_envs in (64, 1024):
        steps = 3 if quick else 50
        for threads in (1, 0):
            results.append(
                vector_env_rate("CFRParking-v1", num_envs, steps=steps, repeats=2 if quick else 5, threads=threads)
            )
    default, all_threads = (
        sb3_ppo_rate(threads=t, rollouts=1 if quick else 2, repeats=1 if quick else 3, n_steps=8 if quick else 128)
        for t in (1, 0)
    )
    if default is not None and all_threads is not None:
        learner = [default, all_threads]
        results += learner
        best = max(learner, key=lambda r: r.rate)
        ratios.append(_ratio("SB3 PPO, 64 envs: the default threading / the best setting", default, best))
    results += ratios
    return {
        "machine": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "platform": platform.platform(),
        },
        "results": [asdict(r) for r in results],
    }


def format_speed_table(report: dict[str, object]) -> str:
    """The speed report as a markdown table."""
    rows = ["| measurement | median rate | unit | repeats | spread |", "|---|---:|---|---:|---:|"]
    for r in report["results"]:  # type: ignore[attr-defined]
        rate = f"{r['rate']:.1f}x" if r["unit"] == "ratio" else f"{r['rate']:,.0f}"
        rows.append(f"| {r['name']} | {rate} | {r['unit']} | {r['repeats']} | {r['spread']:.0%} |")
    return "\n".join(rows)
