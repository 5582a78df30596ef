"""Ship trained runs as one agent: every training seed's safe policy, a default seed, a model card.

    python -m cfr_gym.agents.ship ppo_parking runs/CFRParking-v1_ppo_1 runs/CFRParking-v1_ppo_2 \\
        runs/CFRParking-v1_ppo_3 --default-seed 0 --baseline indiveri --notes notes.md

writes ``agents/shipped/<name>/``: ``seed_<n>/`` per run (the run's policy chosen by evaluation,
``best_policy/``, else its final ``policy/``, published in the ecosystem's formats too),
``family.json`` (the seeds and the default one), ``learning_curve.png`` and ``MODEL_CARD.md``.
The card quotes each run's command, seed, steps and wall time, and the standard-suite figures of
the agent over all its seeds and per seed, beside the thesis controller, measured here by the
benchmark; ``--notes`` adds a section of findings written by hand, ``--robustness`` a table made by
``cfr-gym robustness``.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from cfr_gym.evaluation.array_policy import FAMILY_FILE, FAMILY_FORMAT, SEED_SEPARATOR, shipped_dir
from cfr_gym.evaluation.benchmark import run_benchmark, score_section, summarise, summary_markdown
from cfr_gym.evaluation.policies import parse_policies
from cfr_gym.evaluation.scenarios import suite
from cfr_gym.tasks import ID_VERSIONS, task_of
from cfr_gym.tasks.spec import split_version

#: the policy of a run that is shipped: the one EvalCallback rated best on held-out starts, else the last
POLICY_CHOICES = ("best_policy", "policy")
#: what the card says of the choice
CHOICE_TEXT = {
    "best": "The shipped policy of a run is `best_policy` (the one the training's evaluation on {episodes} held-out\n"
    "episodes rated best, exported with the normalisation it was evaluated with) when the run has one.",
    "final": "The shipped policy of a run is its final one (`policy/`, after the last step), not the one its\n"
    "evaluation on {episodes} held-out episodes rated best: see the notes.",
}


def evaluation_episodes(runs: list[Path]) -> str:
    """How many episodes each evaluation of the runs held (their ``evaluations.npz``), as text."""
    counts = set()
    for run in runs:
        log = run / "evaluations.npz"
        if log.is_file():
            with np.load(log) as data:
                counts.add(
                    int(data["successes"].shape[-1]) if "successes" in data.files else int(data["results"].shape[-1])
                )
    return " or ".join(str(c) for c in sorted(counts)) or "its"


def physics_of(env_id: str) -> str:
    """The physics an id runs, as the card says it (``cfr_gym.tasks.ID_VERSIONS``)."""
    version = split_version(env_id)[1]
    return ID_VERSIONS.get(version if version is not None else 0, "an unknown physics")


def chosen_policy(run: Path, choice: str = "best") -> Path:
    """The policy folder of ``run`` that is shipped: ``best`` (:data:`POLICY_CHOICES`) or ``final`` (``policy/``)."""
    if choice not in ("best", "final"):
        raise ValueError(f"choice must be 'best' or 'final', got {choice!r}")
    for name in POLICY_CHOICES if choice == "best" else ("policy",):
        if (run / name / "manifest.json").is_file():
            return run / name
    raise ValueError(f"run {run} holds no exported policy ({' or '.join(POLICY_CHOICES)}/manifest.json)")


def run_config(run: Path) -> dict[str, Any]:
    """The resolved training config a run wrote (``config.yml``)."""
    file = run / "config.yml"
    if not file.is_file():
        raise ValueError(f"run {run} has no config.yml: it did not finish")
    return dict(yaml.safe_load(file.read_text()))


def learning_curves(runs: dict[int, Path]) -> dict[int, dict[str, list[float]]]:
    """Per seed: the evaluation steps, mean return and success rate EvalCallback recorded."""
    curves = {}
    for seed, run in runs.items():
        file = run / "evaluations.npz"
        if not file.is_file():
            continue
        data = np.load(file)
        curve = {"timesteps": data["timesteps"].tolist(), "return": data["results"].mean(axis=1).tolist()}
        if "successes" in data and data["successes"].size:
            curve["success"] = data["successes"].mean(axis=1).tolist()
        curves[seed] = curve
    return curves


def plot_learning_curves(curves: dict[int, dict[str, list[float]]], title: str, file: Path) -> None:
    """Success rate (or mean return) on held-out starts against environment steps, one line per seed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    key = "success" if all("success" in c for c in curves.values()) else "return"
    fig, ax = plt.subplots(figsize=(6, 3.5))
    for seed, curve in curves.items():
        ax.plot(np.asarray(curve["timesteps"]) / 1e6, curve[key], label=f"seed {seed}")
    ax.set_xlabel("environment steps [millions]")
    ax.set_ylabel("success rate on held-out starts" if key == "success" else "mean return")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    fig.savefig(file, dpi=110)
    plt.close(fig)


def training_command(config: dict[str, Any], config_file: str | None) -> str:
    command = (
        f"cfr-gym train --env {config['env_id']} --algo {config['algo']} --timesteps {config['n_timesteps']} "
        f"--seed {config['seed']}"
    )
    command += f" --config {config_file}" if config_file else ""
    start = config.get("init_from")
    if start:  # the starting policy by name and hash: its folder was on the training machine
        command += f" --init-from <{Path(start['folder']).name}, sha256 {start['sha256'][:12]}>"
    return command


def _table(episodes: list[dict[str, Any]]) -> str:
    """The summary tables of ``episodes`` (with the motion class of parking policies), without a title."""
    classes = {e["policy"]: e["motion_class"] for e in episodes if "motion_class" in e}
    return summary_markdown(summarise(episodes), "Standard suite", classes).split("\n", 2)[2]


def ship(
    name: str,
    runs: list[Path],
    baseline: str,
    default_seed: int | None = None,
    config_file: str | None = None,
    notes: str = "",
    robustness: str = "",
    workers: int = 2,
    machine: str = "a 2-core CPU (no GPU)",
    choice: str = "best",
) -> Path:
    """Ship ``runs`` (one per training seed) as agent ``name``; returns its folder."""
    from cfr_gym.agents.publish import MODEL_CARD_SECTION, publish

    configs = {run: run_config(run) for run in runs}
    by_seed = {int(config["seed"]): run for run, config in configs.items()}
    if len(by_seed) != len(runs):
        raise ValueError(f"two runs share a training seed: {[c['seed'] for c in configs.values()]}")
    env_ids = {config["env_id"] for config in configs.values()}
    if len(env_ids) != 1:
        raise ValueError(f"the runs of one agent must share an env, got {sorted(env_ids)}")
    default = min(by_seed) if default_seed is None else default_seed
    if default not in by_seed:
        raise ValueError(f"default seed {default} is not among the runs' seeds {sorted(by_seed)}")
    target = shipped_dir() / name
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for seed, run in sorted(by_seed.items()):
        shutil.copytree(chosen_policy(run, choice), target / f"seed_{seed}")
        publish(target / f"seed_{seed}")
    family = {"format": FAMILY_FORMAT, "default_seed": default, "seeds": {str(s): f"seed_{s}" for s in sorted(by_seed)}}
    (target / FAMILY_FILE).write_text(json.dumps(family, indent=2) + "\n")
    (target / "MODEL_CARD.md").write_text(f"# {name}\n")  # the family is complete before it is benchmarked

    env_id = env_ids.pop()
    task = task_of(env_id).name
    curves = learning_curves(by_seed)
    if curves:
        plot_learning_curves(curves, f"{name}: learning curves ({len(curves)} seeds)", target / "learning_curve.png")
    scenarios = [s for s in suite("standard") if s.task == task]
    per_seed = [f"{name}{SEED_SEPARATOR}{s}" for s in sorted(by_seed)]
    episodes = run_benchmark(scenarios, parse_policies(",".join([name, *per_seed, baseline]), []), workers=workers,
                             progress=False)  # fmt: skip
    pooled = [e for e in episodes if SEED_SEPARATOR not in e["policy"]]
    single = [e for e in episodes if SEED_SEPARATOR in e["policy"] or e["policy"] == baseline]
    pooled_table, seed_table = _table(pooled), _table(single)
    scores = score_section(pooled) if task == "parking" else ""

    manifest = json.loads((target / f"seed_{default}" / "manifest.json").read_text())
    forward = bool(manifest.get("env_kwargs", {}).get("forward_only", False))
    motion = " It is forward-only (u in [0, u_max]: the thesis's class)." if forward else ""
    rows = []
    for seed, run in sorted(by_seed.items()):
        config = configs[run]
        rows.append(
            f"| {seed} | `{training_command(config, config_file)}` "
            f"| {config['n_timesteps']:,} ({config['n_envs']} envs) "
            f"| {config['wall_seconds'] / 60:.1f} | {chosen_policy(run, choice).name} |"
        )
    hyper = config_file or f"agents/hyperparams/{manifest['algo']}.yml"
    curve_text = "![learning curves](learning_curve.png)" if curves else "(no evaluation log in the runs)"
    card = f"""# {name}

A {manifest["algo"].upper()} agent for `{env_id}` trained with Stable-Baselines3 on the native batched simulator
({physics_of(env_id)}), {len(by_seed)} training seeds, each shipped as arrays
(`seed_<n>/policy.npz`, read without unpickling) with a manifest.{motion} The default seed, which
`load_policy(shipped_path("{name}"))` and `cfr-gym render` use, is {default}; the benchmark runs
`--policies {name}` over **every** seed and pools their episodes (`{name}@<seed>` runs one).

| | |
|---|---|
| hyperparameters | `{hyper}`, section `{env_id}` |
| env kwargs | `{json.dumps(manifest.get("env_kwargs", {}))}` |
| machine | {machine} |

| seed | command | environment steps | wall time [min] | shipped policy |
|---:|---|---:|---:|---|
{chr(10).join(rows)}

{CHOICE_TEXT[choice].format(episodes=evaluation_episodes(list(configs)))}

## Learning curves

{curve_text}

## Standard suite, all seeds pooled, beside `{baseline}`

Measured by `cfr-gym benchmark --suite standard --policies {name},{baseline}` ({task} scenarios):

{pooled_table}
{scores}

## Standard suite per seed

Measured by `cfr-gym benchmark --suite standard --policies {",".join(per_seed)},{baseline}`:

{seed_table}
"""
    if robustness:
        card += f"\n## Robustness\n\n{robustness.strip()}\n"
    if notes:
        card += f"\n## Notes\n\n{notes.strip()}\n"
    card += f"""
## Use

```python
import gymnasium as gym
from cfr_gym.agents import shipped_path
from cfr_gym.evaluation.array_policy import load_policy

env = gym.make("{env_id}")
# the default seed; shipped_path("{name}@<n>") for another
policy = load_policy(shipped_path("{name}"), env)
obs, info = env.reset(seed=0)
action, _ = policy.predict(obs, deterministic=True)
```

"""
    section = MODEL_CARD_SECTION.replace("{env}", env_id).replace("this folder", "each `seed_<n>/` folder")
    (target / "MODEL_CARD.md").write_text(card + section)
    return target


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("name")
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--baseline", required=True)
    parser.add_argument("--default-seed", type=int)
    parser.add_argument("--config", help="the hyperparameter file the runs were trained with, for the card")
    parser.add_argument("--notes", type=Path, help="a Markdown file of findings for the card")
    parser.add_argument("--robustness", type=Path, help="a Markdown robustness table for the card")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--choice", choices=["best", "final"], default="best", help="which policy of each run")
    args = parser.parse_args()
    notes = args.notes.read_text() if args.notes else ""
    robustness = args.robustness.read_text() if args.robustness else ""
    print(ship(args.name, args.runs, args.baseline, args.default_seed, args.config, notes, robustness, args.workers,
               choice=args.choice))  # fmt: skip


if __name__ == "__main__":
    main()
