"""Training success against environment steps, for runs of different algorithms in one plot.

    python -m cfr_gym.agents.curves "TQC + HER=runs/CFRParkingGoal-v1_tqc_1" \\
        "PPO fine-tune=runs/CFRParking-v1_ppo_1" --out docs/img/learning_curves.png

Reads SB3's TensorBoard scalar ``rollout/success_rate`` (the success rate of the last 100 finished
training episodes, logged by every SB3 algorithm when the env reports ``is_success``) from each
run's ``tb/`` folder, from the step where every env has lived one whole time limit (before it only
episodes that ended early have finished, which biases the rate); the steps are environment steps
summed over the run's envs. Also prints, per
run, the first step from which that rate stays at or above 90 % (or that it never did, with its best).

:func:`plot_run` draws one run's evaluation curve (``cfr-gym train`` writes it as
``learning_curve.png`` in the run folder).
"""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence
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


#: what ``cfr-gym train`` writes into the run folder
RUN_CURVE_FILE = "learning_curve.png"


def evaluation_curve(run: str | Path) -> dict[str, np.ndarray]:
    """The EvalCallback's log of ``run`` (``evaluations.npz``): ``steps`` [environment steps], ``success``
    (the success rate of each evaluation; NaN where the env reported none) and ``return`` / ``return_std``
    (mean and standard deviation of the episodes' returns). ValueError if the run has no evaluation."""
    file = Path(run, "evaluations.npz")
    if not file.is_file():
        raise ValueError(f"run {run} has no evaluations.npz: no evaluation ran (eval_every longer than the run?)")
    with np.load(file) as log:
        steps, returns = np.asarray(log["timesteps"]), np.asarray(log["results"], dtype=float)
        success = np.asarray(log["successes"], dtype=float).mean(axis=1) if "successes" in log else None
    if steps.size == 0:
        raise ValueError(f"run {run}: evaluations.npz holds no evaluation")
    return {
        "steps": steps,
        "success": success if success is not None else np.full(steps.shape, np.nan),
        "return": returns.mean(axis=1),
        "return_std": returns.std(axis=1),
    }


def _extrapolating(xs: np.ndarray, ys: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    """Piecewise-linear ``x -> y`` through the points (``xs`` increasing), continued past the last along
    its last piece (``np.interp`` would hold it flat, piling the ticks up at the axis' end)."""
    slope = (ys[-1] - ys[-2]) / (xs[-1] - xs[-2])

    def mapped(x: np.ndarray) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        return np.where(x > xs[-1], ys[-1] + slope * (x - xs[-1]), np.interp(x, xs, ys))

    return mapped


def plot_run(
    curve: dict[str, np.ndarray],
    file: Path,
    title: str,
    cpu_seconds: Sequence[float] | None = None,
    marks: Sequence[int] = (),
) -> None:
    """One run's evaluations against environment steps: success rate (top) and mean return (bottom, +-1 std).

    ``cpu_seconds`` [s] (``time.process_time()`` since training began, one per evaluation): a top axis
    of CPU-seconds and the total in the title. ``marks`` [environment steps]: dotted vertical lines
    (a curriculum's stage changes).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    steps = curve["steps"].astype(float)
    fig, (top, bottom) = plt.subplots(2, 1, sharex=True, figsize=(6.5, 5.0))
    top.plot(steps, curve["success"], marker="o", ms=3)
    top.set_ylim(-0.02, 1.02)
    top.set_ylabel("evaluation success rate")
    bottom.plot(steps, curve["return"], marker="o", ms=3, color="C1")
    bottom.fill_between(steps, curve["return"] - curve["return_std"], curve["return"] + curve["return_std"],
                        color="C1", alpha=0.2, lw=0)  # fmt: skip
    bottom.set_ylabel("evaluation mean return")
    bottom.set_xlabel("environment steps")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
        for step in marks:
            ax.axvline(step, color="grey", lw=0.8, ls=":")
    if cpu_seconds is not None and len(cpu_seconds) == steps.size:
        cpu = np.asarray(cpu_seconds, dtype=float)
        total = f"{cpu[-1]:,.0f}" if cpu[-1] >= 100 else f"{cpu[-1]:.1f}"
        title = f"{title}\n{total} CPU-seconds to the last evaluation"
        # training began at step 0 and CPU-second 0: the anchor makes the map cover the axis from its start
        xs, cs = np.concatenate([[0.0], steps]), np.concatenate([[0.0], cpu])
        if np.all(np.diff(xs) > 0) and np.all(np.diff(cs) > 0):
            axis = top.secondary_xaxis("top", functions=(_extrapolating(xs, cs), _extrapolating(cs, xs)))
            axis.set_xlabel("CPU-seconds (time.process_time)")
    top.set_title(title, fontsize=10)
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
