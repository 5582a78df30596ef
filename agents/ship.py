"""Ship a trained run: copy its safe policy into ``agents/shipped/<name>/`` and write its model card.

    python -m cfr_gym.agents.ship runs/CFRParking-v0_ppo_1 ppo_parking --baseline indiveri

The card quotes the training command, seed, steps and wall time, and the standard-suite figures
of the policy beside the thesis controller, measured here by the benchmark.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import yaml

from cfr_gym.evaluation.array_policy import shipped_dir
from cfr_gym.evaluation.benchmark import run_benchmark, summarise, summary_markdown
from cfr_gym.evaluation.policies import PolicySpec, parse_policies
from cfr_gym.evaluation.scenarios import suite
from cfr_gym.tasks import task_named, task_of


def ship(run: Path, name: str, baseline: str, workers: int = 2) -> Path:
    """Copy ``run/policy`` to the shipped folder ``name`` and write its MODEL_CARD.md; returns the folder."""
    target = shipped_dir() / name
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(run / "policy", target)
    config = yaml.safe_load((run / "config.yml").read_text())
    manifest = json.loads((target / "manifest.json").read_text())
    task = task_of(manifest["env"]).name
    scenarios = [s for s in suite("standard") if s.task == task]
    policies = [PolicySpec(name, "shipped", name, (task,)), *parse_policies(baseline, [])]
    summary = summarise(run_benchmark(scenarios, policies, workers=workers, progress=False))
    columns = task_named(task).columns
    table = summary_markdown(summary, "Standard suite").split("\n", 2)[2]
    command = (
        f"cfr-gym train --env {config['env_id']} --algo {config['algo']} --timesteps {config['n_timesteps']} "
        f"--seed {config['seed']}"
    )
    normalisation = "VecNormalize statistics, in the arrays" if manifest["normalize_observations"] else "none"
    card = f"""# {name}

A {config["algo"].upper()} policy for `{manifest["env"]}` trained with Stable-Baselines3 on the native batched
simulator, shipped as arrays (`policy.npz`, read without unpickling) and a manifest.

| | |
|---|---|
| command | `{command}` |
| hyperparameters | `agents/hyperparams/{config["algo"]}.yml`, section `{config["env_id"]}` |
| env kwargs | `{json.dumps(config.get("env_kwargs", {}))}` |
| seed | {config["seed"]} |
| environment steps | {config["n_timesteps"]:,} ({config["n_envs"]} envs) |
| wall time | {config["wall_seconds"] / 60:.1f} min on a 2-core CPU (no GPU) |
| observation normalisation | {normalisation} |

## Benchmark: the standard suite, beside `{baseline}`

Measured by `cfr-gym benchmark --suite standard --policies {name},{baseline}` ({task} scenarios):

{table}

Columns: {", ".join(c[1] for c in columns)}.

## Use

```python
import gymnasium as gym
from cfr_gym.evaluation.array_policy import load_policy

env = gym.make("{manifest["env"]}")
policy = load_policy("agents/shipped/{name}", env)
obs, info = env.reset(seed=0)
action, _ = policy.predict(obs, deterministic=True)
```
"""
    from cfr_gym.agents.publish import MODEL_CARD_SECTION, publish

    publish(target)
    (target / "MODEL_CARD.md").write_text(card + "\n" + MODEL_CARD_SECTION.replace("{env}", manifest["env"]))
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run", type=Path)
    parser.add_argument("name")
    parser.add_argument("--baseline", required=True)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    print(ship(args.run, args.name, args.baseline, args.workers))


if __name__ == "__main__":
    main()
