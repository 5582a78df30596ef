"""`cfr-gym train`'s default PPO against the large-network settings, side by side, on this machine.

    python tools/training_throughput.py [--steps 196608] [--repeats 3]

Trains PPO on CFRParking-v1 through :func:`cfr_gym.agents.train.train` (the command's own code
path: the native vector env, one torch thread, VecNormalize) with the packaged ``ppo.yml`` (the
default: 64-64 networks, 128 envs, 10 epochs of minibatches of 2,048) and ``ppo_large.yml``
(256-256, 32 envs, 10 epochs of 4,096), alternating, ``--repeats`` times each, with no evaluation.
Prints each run's env-steps per second of wall time and per CPU-second (``time.process_time()``,
summed over threads), the medians and their ratio. Both settings update at full intensity (10
epochs over every sample); docs/training.md quotes the figures.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from pathlib import Path

from cfr_gym.agents.train import train

CONFIGS = {"default (ppo.yml)": "ppo.yml", "large (ppo_large.yml)": "ppo_large.yml"}


def one_run(config: str, steps: int, out: Path) -> tuple[float, float]:
    """(env-steps per wall second, per CPU-second) of one training run of ``steps`` steps."""
    run = train("CFRParking-v1", "ppo", timesteps=steps, config_file=config, out_dir=out, eval_every=10**12,
                progress_bar=False)  # fmt: skip
    summary = json.loads((run / "summary.json").read_text())
    return summary["timesteps"] / summary["wall_seconds"], summary["timesteps"] / summary["cpu_seconds"]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=196_608, help="env-steps per run (12 collections of 16,384)")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    rates: dict[str, list[tuple[float, float]]] = {name: [] for name in CONFIGS}
    with tempfile.TemporaryDirectory() as out:
        for config in CONFIGS.values():  # a short warm-up run each: the kernels' and torch's first calls
            one_run(config, 16_384, Path(out))
        for repeat in range(args.repeats):
            for name, config in CONFIGS.items():
                wall, cpu = one_run(config, args.steps, Path(out))
                rates[name].append((wall, cpu))
                print(f"repeat {repeat + 1}: {name:<22} {wall:>8,.0f} env-steps/s  {cpu:>8,.0f} per CPU-s", flush=True)
    medians = {name: (statistics.median(r[0] for r in rows), statistics.median(r[1] for r in rows))
               for name, rows in rates.items()}  # fmt: skip
    print(f"\n| settings | env-steps/s (median of {args.repeats}) | env-steps per CPU-s |")
    print("|---|---:|---:|")
    for name, (wall, cpu) in medians.items():
        print(f"| {name} | {wall:,.0f} | {cpu:,.0f} |")
    (default, large) = medians.values()
    print(f"| ratio default / large | {default[0] / large[0]:.2f} | {default[1] / large[1]:.2f} |")


if __name__ == "__main__":
    main()
