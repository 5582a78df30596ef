"""The benchmark's report: the results folder, ``results.json``, ``summary.md``, the tables and the plots.

:class:`ResultsFolder` checks the ``--out`` folder before anything runs, locks it, and appends each
finished episode to ``episodes.jsonl`` (with its digest, :func:`episode_digest`), which ``--resume``
reads back; :func:`write_outputs` writes ``results.json`` (schema :data:`RESULTS_SCHEMA`, described
in :mod:`cfr_gym.evaluation.benchmark`), ``summary.md`` and the plots, and returns the table the
benchmark prints. The tables loop over the task registry (:data:`cfr_gym.tasks.TASKS`): each task's
columns, its motion-class column where its spec asks for one, the normalised score's heading from
the spec of the task whose episodes carry a score.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import platform
from pathlib import Path
from typing import Any

import numpy as np

from cfr_gym.envs.robot_batch import PHYSICS_VERSION  # the envs publish the physics they run
from cfr_gym.evaluation.benchmark_jobs import Job, dumps, strict_json
from cfr_gym.evaluation.metrics import aggregate
from cfr_gym.evaluation.scenarios import SUITE_VERSION, Scenario
from cfr_gym.tasks import TASKS

RESULTS_SCHEMA = "cfr-gym-benchmark/2"
EPISODES_FILE = "episodes.jsonl"
#: what a benchmark writes into its folder (``--force`` removes these before a new run)
OUTPUT_FILES = ("results.json", "summary.md", EPISODES_FILE)
OUTPUT_PATTERNS = ("metrics_*.png", "trajectories/*.png", "bounds/*.png", "pareto_*.png", "profiles_*.png")
#: what the run ran (labels, scenarios, model files): ``--resume`` refuses a run that differs
RUN_FILE = "run.json"
RUN_SCHEMA = "cfr-gym-run/1"
#: held (``flock``) while a benchmark writes into its folder
LOCK_FILE = ".cfr-gym.lock"
#: open() flag refusing to follow a symbolic link (0 where the system has none)
NO_FOLLOW = getattr(os, "O_NOFOLLOW", 0)
#: the score section's heading when no task with a score gives its own (``TaskSpec.score_title``)
SCORE_TITLE = "Normalised score"


def versions() -> dict[str, str]:
    """Versions of what produced the numbers."""
    import gymnasium
    import numba
    import scipy

    import cfr_gym

    out = {
        "cfr_gym": cfr_gym.__version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "numba": numba.__version__,
        "gymnasium": gymnasium.__version__,
    }
    try:
        import stable_baselines3

        out["stable_baselines3"] = stable_baselines3.__version__
    except ImportError:
        pass
    return out


def summarise(episodes: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Aggregates per task and policy: ``{task: {policy: {metric: {mean, std, n, ci_low, ci_high}}}}``."""
    out: dict[str, dict[str, Any]] = {}
    for task in TASKS:
        rows = [e for e in episodes if e["task"] == task]
        labels = list(dict.fromkeys(e["policy"] for e in rows))
        if labels:
            out[task] = {label: aggregate([e["metrics"] for e in rows if e["policy"] == label]) for label in labels}
    return out


def summary_markdown(
    summary: dict[str, dict[str, Any]], title: str, classes: dict[str, str] | None = None, compact: bool = False
) -> str:
    """The aggregates as markdown tables: mean (95 % CI) per metric; ``classes``: policy -> motion class
    (a column of the tasks whose spec has ``class_column``).

    ``compact``: only each task's :attr:`~cfr_gym.tasks.TaskSpec.compact_columns`, in that order (the
    table the benchmark prints), without the episode counts; otherwise every column (``summary.md``).
    """
    classes = classes or {}
    lines = [f"# {title}", ""]
    for task, spec in TASKS.items():
        if task not in summary:
            continue
        by_key = {c[0]: c for c in spec.columns}
        columns = [by_key[key] for key in spec.compact_columns] if compact else list(spec.columns)
        lines += [f"## {spec.title}", ""]
        with_class = spec.class_column and bool(classes)
        fixed = ["policy", *(["class"] if with_class else []), *([] if compact else ["episodes"])]
        lines.append("| " + " | ".join([*fixed, *(c[1] for c in columns)]) + " |")
        lines.append("|---|" + ("---|" if with_class else "") + ("" if compact else "---:|") + "---:|" * len(columns))
        for label, metrics in summary[task].items():
            cells = [label, *([classes.get(label, "-")] if with_class else [])]
            if not compact:
                cells.append(str(max((m["n"] for m in metrics.values()), default=0)))
            cells += [_summary_cell(metrics.get(key), scale, fmt) for key, _, scale, fmt in columns]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines.append(
        "Means over episodes, 95 % bootstrap confidence interval in brackets; errors measured on the true pose."
        + (" Every metric, with the episode counts: `summary.md` in the results folder." if compact else "")
    )
    return "\n".join(lines)


def _summary_cell(metric: dict[str, float] | None, scale: float, fmt: str) -> str:
    """``mean (ci_low-ci_high)`` scaled and formatted; ``-`` for a metric no episode has."""
    if metric is None or not math.isfinite(metric["mean"]):
        return "-"
    cell = fmt.format(metric["mean"] * scale)
    if metric["n"] > 1 and math.isfinite(metric["ci_low"]):
        cell += f" ({fmt.format(metric['ci_low'] * scale)}-{fmt.format(metric['ci_high'] * scale)})"
    return cell


class ResultsFolder:
    """The benchmark's output folder: checked before the run, episodes appended as they finish.

    Args:
        folder: the ``--out`` folder (created if missing).
        force: remove an earlier benchmark's outputs there (results, summary, episodes, plots), once
            the run's arguments have been checked (:meth:`start`).
        resume: continue the earlier benchmark there: its finished episodes are kept and not rerun.

    Without either, a folder that already holds a benchmark raises ``ValueError``; so do a folder
    that cannot be written (checked by writing a probe file) and a folder holding a symbolic link
    where the benchmark writes or deletes (nothing is written or deleted through a link).

    :meth:`start` (``run_benchmark(on_plan=...)``), called once the jobs are planned, takes the
    folder's lock (a second benchmark into the same folder is refused while this one runs), removes
    the earlier outputs (``force``), or checks the earlier run against this one (``resume``): the
    same policy labels, the same scenarios and the same policy files (:data:`RUN_FILE`), and every
    episode line whole and unedited (its ``digest``); a line cut short by an interruption is cut
    off the file, and that episode runs again. Only then does :attr:`finished` hold the earlier
    episodes. :meth:`close` releases the lock.
    """

    def __init__(self, folder: Path, force: bool = False, resume: bool = False) -> None:
        if force and resume:
            raise ValueError("--force and --resume exclude each other: --force starts afresh, --resume continues")
        self.folder = Path(folder)
        self.force, self.resume = force, resume
        self.episodes_file = self.folder / EPISODES_FILE
        self._lock: int | None = None
        if self.folder.exists() and not self.folder.is_dir():
            raise ValueError(f"--out {str(self.folder)!r} is a file, not a folder")
        if self.folder.is_dir():
            refuse_links(self.folder)
        earlier = [name for name in OUTPUT_FILES if (self.folder / name).exists()]
        if resume and not self.episodes_file.is_file():
            raise ValueError(f"--resume: {str(self.folder)!r} holds no {EPISODES_FILE} of an earlier run")
        if earlier and not (force or resume):
            raise ValueError(
                f"--out {str(self.folder)!r} already holds a benchmark ({', '.join(earlier)}); "
                "pass --force to overwrite it or --resume to continue it"
            )
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            probe = self.folder / ".cfr-gym-write-test"
            write_no_follow(probe, "")
            probe.unlink()
        except OSError as exc:
            raise ValueError(f"--out {str(self.folder)!r} cannot be written: {exc}") from None
        #: the earlier run's episodes by job key (``--resume``), filled by :meth:`start` once checked
        self.finished: dict[str, dict[str, Any]] = {}
        self._fingerprints: dict[str, str] = {}

    def start(self, jobs: list[Job]) -> None:
        """Lock the folder, then clear it (``force``) or check the earlier run against ``jobs`` (``resume``)."""
        self._take_lock()
        refuse_links(self.folder)  # again: nothing is deleted or written through a link made since
        fingerprints = {}
        for job in jobs:
            key = (job.policy.label, job.policy.target)
            if key not in fingerprints:
                fingerprints[key] = job.policy.fingerprint()
        self._fingerprints = {dumps(job.key(), sort_keys=True): fingerprints[job.policy.label, job.policy.target]
                              for job in jobs}  # fmt: skip
        run = run_description(jobs, fingerprints)
        if self.force:
            for name in (*OUTPUT_FILES, RUN_FILE):
                (self.folder / name).unlink(missing_ok=True)
            for pattern in OUTPUT_PATTERNS:
                for old in self.folder.glob(pattern):
                    if old.is_file() and not old.is_symlink():
                        old.unlink()
        if self.resume:
            self._check_run(run)
            self.finished.update(self._read_finished())
        else:
            write_no_follow(self.folder / RUN_FILE, dumps(run, indent=1, sort_keys=True) + "\n")

    def close(self) -> None:
        """Release the folder's lock (the process's end releases it too)."""
        if self._lock is not None:
            os.close(self._lock)
            self._lock = None

    def __enter__(self) -> ResultsFolder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _take_lock(self) -> None:
        if self._lock is not None:
            return
        lock = os.open(self.folder / LOCK_FILE, os.O_RDWR | os.O_CREAT | NO_FOLLOW, 0o644)
        try:
            import fcntl
        except ImportError:  # Windows: no advisory locks here
            self._lock = lock
            return
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(lock)
            raise ValueError(
                f"--out {str(self.folder)!r}: another benchmark is writing into this folder; "
                "wait for it to finish or choose another --out"
            ) from None
        self._lock = lock

    def _check_run(self, run: dict[str, Any]) -> None:
        file = self.folder / RUN_FILE
        if not file.is_file():
            raise ValueError(
                f"--resume: {str(self.folder)!r} holds no {RUN_FILE} (what the earlier run ran): it cannot be "
                "checked against this one; start afresh with --force"
            )
        try:
            earlier = json.loads(file.read_text())
        except (OSError, ValueError) as exc:
            raise ValueError(f"--resume: {file} cannot be read ({exc})") from None
        if not isinstance(earlier, dict) or earlier.get("schema") != RUN_SCHEMA:
            raise ValueError(f"--resume: {file} is not a {RUN_SCHEMA} file")
        if earlier.get("labels") != run["labels"]:
            raise ValueError(
                f"--resume: the earlier run in {str(self.folder)!r} ran policies {earlier.get('labels')}, this one "
                f"{run['labels']}: resume with the same --policies, or start afresh with --force"
            )
        if earlier.get("scenarios") != run["scenarios"]:
            names = sorted(str(s.get("name")) for s in earlier.get("scenarios") or [] if isinstance(s, dict))
            raise ValueError(
                f"--resume: the earlier run in {str(self.folder)!r} ran other scenarios ({len(names)}: "
                f"{names[:5]}{' ...' if len(names) > 5 else ''}) than this one ({len(run['scenarios'])}): resume "
                "with the same --suite or --scenarios, or start afresh with --force"
            )
        changed = sorted(label for label, fp in run["policies"].items() if earlier.get("policies", {}).get(label) != fp)
        if changed:
            raise ValueError(
                f"--resume: the model file(s) of {changed} differ from those of the earlier run in "
                f"{str(self.folder)!r}: their episodes would be pooled with another model's; start afresh with --force"
            )

    def _read_finished(self) -> dict[str, dict[str, Any]]:
        finished = {}
        text = self.episodes_file.read_bytes()
        whole = text[: text.rfind(b"\n") + 1]  # a last line without its newline was cut short: it runs again
        lines = whole.decode("utf-8", errors="replace").splitlines()
        for number, line in enumerate(lines, 1):
            if not line.strip():
                continue
            try:
                episode = json.loads(line)
                stored = episode.pop("digest")
                key = dumps(episode["job"], sort_keys=True)
            except (json.JSONDecodeError, KeyError, AttributeError, TypeError):
                if number == len(lines):
                    whole = whole[: whole.rstrip(b"\n").rfind(b"\n") + 1]  # a garbled last line: cut, rerun
                    break
                raise ValueError(f"--resume: line {number} of {self.episodes_file} is not an episode") from None
            if stored != episode_digest(episode):
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} was edited or corrupted (its digest does not "
                    "match its content); start afresh with --force"
                )
            if key not in self._fingerprints:
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} is an episode this run does not plan "
                    f"({episode['job'].get('policy', {}).get('label')!r} on "
                    f"{episode['job'].get('scenario', {}).get('name')!r})"
                )
            if episode.get("policy_sha256") != self._fingerprints[key]:
                raise ValueError(
                    f"--resume: line {number} of {self.episodes_file} came from another model file than "
                    f"{episode['job'].get('policy', {}).get('label')!r} has now; start afresh with --force"
                )
            episode.pop("job")
            episode.pop("policy_sha256")
            episode["metrics"] = {k: math.nan if v is None else v for k, v in episode["metrics"].items()}
            finished[key] = episode
        if len(whole) != len(text):
            with open(self.episodes_file, "r+b") as file:
                file.truncate(len(whole))
        return finished

    def append(self, job: Job, episode: dict[str, Any]) -> None:
        """Add one finished episode to ``episodes.jsonl`` with its digest (flushed: it survives an interruption)."""
        key = dumps(job.key(), sort_keys=True)
        fingerprint = self._fingerprints.get(key) or job.policy.fingerprint()
        line = json.loads(dumps({**episode, "job": job.key(), "policy_sha256": fingerprint}))
        line["digest"] = episode_digest(line)
        descriptor = os.open(self.episodes_file, os.O_WRONLY | os.O_APPEND | os.O_CREAT | NO_FOLLOW, 0o644)
        with os.fdopen(descriptor, "a") as file:
            file.write(dumps(line) + "\n")
            file.flush()


def episode_digest(line: dict[str, Any]) -> str:
    """The SHA-256 of an ``episodes.jsonl`` line's canonical JSON (its ``digest`` left out).

    The line holds the episode, its job (the scenario, the policy's label) and ``policy_sha256``
    (:meth:`PolicySpec.fingerprint`), so the digest ties the numbers to the scenario and model file
    they came from. It detects an edited, corrupted or misplaced line; it is not a signature: whoever
    edits a line can compute its digest again (docs/security.md).
    """
    body = {k: v for k, v in line.items() if k != "digest"}
    return hashlib.sha256(dumps(body, sort_keys=True, separators=(",", ":")).encode()).hexdigest()


def run_description(jobs: list[Job], fingerprints: dict[tuple[str, str], str]) -> dict[str, Any]:
    """What ``--resume`` checks (:data:`RUN_FILE`): the labels, the scenarios, each label's model files."""
    scenarios = {job.scenario.name: job.scenario.to_dict() for job in jobs}
    policies: dict[str, str] = {}
    for (label, target), fingerprint in fingerprints.items():
        policies[label] = " | ".join(sorted({*policies.get(label, "").split(" | "), f"{target}: {fingerprint}"} - {""}))
    return {
        "schema": RUN_SCHEMA,
        "labels": sorted({job.policy.label for job in jobs}),
        "scenarios": [strict_json(scenarios[name]) for name in sorted(scenarios)],
        "policies": dict(sorted(policies.items())),
    }


def refuse_links(folder: Path) -> None:
    """Refuse ``folder`` if it, one level down, or in a sub-folder the benchmark writes, holds a symbolic link."""
    entries = list(os.scandir(folder))
    for sub in {pattern.split("/", 1)[0] for pattern in OUTPUT_PATTERNS if "/" in pattern}:
        if (folder / sub).is_dir() and not (folder / sub).is_symlink():
            entries += list(os.scandir(folder / sub))
    for entry in entries:
        if entry.is_symlink():
            raise ValueError(
                f"--out {str(folder)!r} holds a symbolic link, {entry.path}: a benchmark never writes or deletes "
                "through one; remove it or choose another --out"
            )


def write_no_follow(path: Path, text: str) -> None:
    """Write ``text`` to ``path``, refusing (``OSError``) to follow a symbolic link there."""
    descriptor = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | NO_FOLLOW, 0o644)
    with os.fdopen(descriptor, "w") as file:
        file.write(text)


def write_outputs(
    out_dir: Path,
    suite_name: str,
    seed: int,
    episodes: list[dict[str, Any]],
    scenarios: list[Scenario],
    plots: bool = True,
    complete: bool = True,
    planned: int | None = None,
    overwrite: bool = False,
    engine: str = "fast",
) -> str:
    """results.json, summary.md and plots in ``out_dir``; returns the compact summary the benchmark prints.

    ``summary.md`` has every metric of every task (:attr:`~cfr_gym.tasks.TaskSpec.columns`); the markdown
    returned, the columns compared first (:attr:`~cfr_gym.tasks.TaskSpec.compact_columns`); both end
    with the normalised score.

    ``complete`` is False for an interrupted run (of ``planned`` episodes). An existing
    ``results.json`` raises ``ValueError`` unless ``overwrite`` (the CLI checks its folder first:
    :class:`ResultsFolder`).
    """
    if (out_dir / "results.json").exists() and not overwrite:
        raise ValueError(f"{str(out_dir / 'results.json')!r} exists; pass overwrite=True (--force) to replace it")
    out_dir.mkdir(parents=True, exist_ok=True)
    summary = summarise(episodes)
    found = versions()
    if engine == "mujoco":  # its version, without importing it
        from importlib.metadata import version

        found["mujoco"] = version("mujoco")
    results = {
        "schema": RESULTS_SCHEMA,
        "suite": suite_name,
        "suite_version": SUITE_VERSION,
        "seed": seed,
        "engine": engine,
        "physics_version": PHYSICS_VERSION,
        "complete": bool(complete),
        "episodes_planned": len(episodes) if planned is None else int(planned),
        "episodes_done": len(episodes),
        "versions": found,
        "scenarios": [s.to_dict() for s in scenarios],
        "episodes": [
            {k: v for k, v in e.items() if k not in ("trajectory", "path_xy", "goal_pose", "bound_xy")}
            for e in episodes
        ],
        "aggregates": summary,
    }
    write_no_follow(out_dir / "results.json", dumps(results, indent=1))
    title = f"cfr-gym benchmark: suite {suite_name!r}" + ("" if engine == "fast" else f" on the {engine} engine")
    if not complete:
        title += f" (interrupted: {len(episodes)} of {results['episodes_planned']} episodes)"
    classes = {e["policy"]: e["motion_class"] for e in episodes if "motion_class" in e}
    score = score_section(episodes)
    write_no_follow(out_dir / "summary.md", summary_markdown(summary, title, classes) + score + "\n")
    if plots:
        from cfr_gym.evaluation.benchmark_plots import plot_metric_bars, plot_trajectories

        plot_trajectories(episodes, out_dir / "trajectories")
        plot_metric_bars(summary, out_dir)
        review_plots(episodes, out_dir)
    return summary_markdown(summary, title, classes, compact=True) + score


def score_section(episodes: list[dict[str, Any]]) -> str:
    """Markdown: IQM of the normalised score with stratified-bootstrap 95 % CIs (rliable), per policy.

    Empty when no episode has a score. Without rliable, a line saying so (and how to install it);
    a policy without a score on every (run, scenario) cell is named below the table, not dropped silently.
    """
    if not any("score" in e.get("metrics", {}) for e in episodes):
        return ""
    heading = ["", "", f"## {score_title(episodes)}", ""]
    try:
        from cfr_gym.evaluation.statistics import incomplete_scores, iqm_intervals, score_matrices

        matrices = score_matrices(episodes)
        intervals = iqm_intervals(matrices, reps=2000) if matrices else {}
    except ImportError:
        return "\n".join([*heading, 'Not computed: rliable is not installed (pip install "cfr-gym[plan]").'])
    # the class of a policy's scored episodes (its episodes of other tasks have none, and must not erase it)
    classes = {e["policy"]: e["motion_class"] for e in episodes if "motion_class" in e}
    lines = [*heading, "| policy | class | runs x scenarios | IQM (95 % CI) |", "|---|---|---:|---:|"]
    for name, est in intervals.items():
        shape = matrices[name].shape
        lines.append(
            f"| {name} | {classes.get(name, '-')} | {shape[0]} x {shape[1]} "
            f"| {est.value:.2f} ({est.low:.2f}-{est.high:.2f}) |"
        )
    left_out = incomplete_scores(episodes)
    if left_out:
        lines += ["", "Left out of the score (the aggregate needs every run on every scenario):"]
        lines += [f"- {name}: {why}" for name, why in left_out.items()]
    return "\n".join(lines)


def score_title(episodes: list[dict[str, Any]]) -> str:
    """The score section's heading: the ``score_title`` of the first task (in table order) whose episodes
    carry a score, else :data:`SCORE_TITLE`."""
    scored = {e.get("task") for e in episodes if "score" in e.get("metrics", {})}
    titles = [spec.score_title for name, spec in TASKS.items() if name in scored and spec.score_title]
    return titles[0] if titles else SCORE_TITLE


def review_plots(episodes: list[dict[str, Any]], out_dir: Path) -> None:
    """The Pareto plots, performance profiles and bound overlays (skipped without rliable)."""
    from cfr_gym.evaluation.review_plots import plot_bound_overlays, plot_pareto, plot_performance_profiles

    plot_pareto(episodes, out_dir)
    plot_bound_overlays(episodes, out_dir / "bounds")
    try:
        plot_performance_profiles(episodes, out_dir)
    except ImportError:
        pass
