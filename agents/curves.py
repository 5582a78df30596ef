"""Training success against environment steps, for runs of different algorithms in one plot.

    python -m cfr_gym.agents.curves "TQC + HER=runs/CFRParkingGoal-v1_tqc_1" \\
        "PPO fine-tune=runs/CFRParking-v1_ppo_1" --out docs/img/learning_curves.png

Reads SB3's TensorBoard scalar ``rollout/success_rate`` (the success rate of the last 100 finished
training episodes, logged by every SB3 algorithm when the env reports ``is_success``) from each
run's ``tb/`` folder, from the step where every env has lived one whole time limit (before it only
episodes that ended early have finished, which biases the rate); the steps are environment steps
summed over the run's envs. Also prints, per
run, the first step from which that rate stays at or above 90 % (or that it never did, with its best).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SCALAR = "rollout/success_rate"


def unbiased_from(run: str | Path) -> int:
    """The step from which every env of ``run`` has lived one whole time limit (0 without its ``config.yml``).

    Before it, only episodes that ended early, by succeeding or failing, have finished, and the
    logged success rate says nothing of the episodes still running.
    """
    import yaml

    from cfr_gym.tasks import task_of

    file = Path(run, "config.yml")
    if not file.is_file():
        return 0
    config = yaml.safe_load(file.read_text())
    limit = (config.get("env_kwargs") or {}).get("max_episode_steps") or task_of(config["env_id"]).max_episode_steps
    return int(config["n_envs"]) * int(limit)


def success_curve(run: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(environment steps, training success rate) of ``run``'s TensorBoard log, from :func:`unbiased_from` on.

    ValueError if the log has no success rate, or none from that step on.
    """
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    steps, values = [], []
    for events in sorted(Path(run, "tb").glob("*")):
        log = EventAccumulator(str(events), size_guidance={"scalars": 0})
        log.Reload()
        if SCALAR in log.Tags()["scalars"]:
            for event in log.Scalars(SCALAR):
                steps.append(event.step)
                values.append(event.value)
    if not steps:
        raise ValueError(f"run {run} has no {SCALAR} in {Path(run, 'tb')}")
    order = np.argsort(steps, kind="stable")
    steps_sorted, values_sorted = np.asarray(steps)[order], np.asarray(values)[order]
    start = unbiased_from(run)
    keep = steps_sorted >= start
    if not keep.any():
        raise ValueError(
            f"run {run} logged {SCALAR} only before step {start:,}, when not every env had lived one time limit "
            f"(the rate is biased there): train it longer"
        )
    return steps_sorted[keep], values_sorted[keep]


def steps_to(steps: np.ndarray, success: np.ndarray, level: float = 0.9) -> int | None:
    """The first logged step from which the training success rate stays at or above ``level``; None if none.

    "Stays": the rate of the first rollouts is biased upwards (only episodes that end early, by
    succeeding, have finished), so a first crossing is not a sample-efficiency figure.
    """
    below = np.flatnonzero(success < level)
    start = 0 if below.size == 0 else below[-1] + 1
    return int(steps[start]) if start < steps.size else None


def plot(curves: dict[str, tuple[np.ndarray, np.ndarray]], file: Path, title: str) -> None:
    """One line per labelled run, steps on a log axis (the algorithms differ by orders of magnitude)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 3.8))
    for label, (steps, success) in curves.items():
        ax.plot(np.maximum(steps, 1), success, label=label)
    ax.set_xscale("log")
    ax.set_ylim(-0.02, 1.02)
    ax.axhline(0.9, color="grey", lw=0.8, ls="--")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("training success rate (last 100 episodes)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    file.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(file, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+", help="LABEL=RUN_FOLDER")
    parser.add_argument("--out", required=True, type=Path, help="the PNG to write")
    parser.add_argument("--title", default="Parking: training success against environment steps")
    args = parser.parse_args(argv)
    curves = {}
    for item in args.runs:
        label, sep, folder = item.partition("=")
        if not sep or not folder:
            parser.error(f"a run is LABEL=RUN_FOLDER, got {item!r}")
        try:
            curves[label] = success_curve(folder)
        except ValueError as exc:
            parser.error(str(exc))
    plot(curves, args.out, args.title)
    for label, (steps, success) in curves.items():
        reached = steps_to(steps, success)
        when = f"90 % from {reached:,} steps on" if reached is not None else f"not at 90 % (best {success.max():.2f})"
        print(f"{label}: {steps[-1]:,} steps logged, final {success[-1]:.2f}, {when}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
