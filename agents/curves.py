"""Training success against environment steps, for runs of different algorithms in one plot.

    python -m cfr_gym.agents.curves "TQC + HER=runs/CFRParkingGoal-v0_tqc_1" \\
        "PPO fine-tune=runs/CFRParking-v0_ppo_1" --out docs/img/learning_curves.png

Reads SB3's TensorBoard scalar ``rollout/success_rate`` (the success rate of the last 100 finished
training episodes, logged by every SB3 algorithm when the env reports ``is_success``) from each
run's ``tb/`` folder; the steps are environment steps summed over the run's envs. Also prints, per
run, the first step at which that rate reached 90 % (or that it never did, with its best).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

SCALAR = "rollout/success_rate"


def success_curve(run: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """(environment steps, training success rate) of ``run``'s TensorBoard log; ValueError if it has none."""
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
    return np.asarray(steps)[order], np.asarray(values)[order]


def steps_to(steps: np.ndarray, success: np.ndarray, level: float = 0.9) -> int | None:
    """The first logged step at which the training success rate reached ``level``; None if it never did."""
    reached = np.flatnonzero(success >= level)
    return int(steps[reached[0]]) if reached.size else None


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
        curves[label] = success_curve(folder)
    plot(curves, args.out, args.title)
    for label, (steps, success) in curves.items():
        reached = steps_to(steps, success)
        when = f"90 % at {reached:,} steps" if reached is not None else f"never 90 % (best {success.max():.2f})"
        print(f"{label}: {steps[-1]:,} steps logged, final {success[-1]:.2f}, {when}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
