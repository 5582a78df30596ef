"""What each ``cfr-gym`` command does: one function per command, ``<command>_command(args) -> exit code``.

:mod:`cfr_gym.cli` parses the command line and calls these with the parsed arguments; this module
holds the work. A user's mistake raises :class:`UsageError` (a ``ValueError``), printed by
:func:`cfr_gym.cli.main` as one line with exit code 2. Each body imports what it needs when it runs
(training, plotting and Ray stay unloaded until a command needs them).
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
from collections.abc import Sequence
from typing import Any


class UsageError(ValueError):
    """A user's mistake on the command line: printed as one line, exit code 2 (no traceback)."""


def require(command: str, modules: dict[str, str], hint: str = "") -> None:
    """Refuse ``command`` before it starts if a module it needs is absent; ``modules``: module -> extra."""
    missing = {name: extra for name, extra in modules.items() if importlib.util.find_spec(name) is None}
    if missing:
        extras = ",".join(sorted(set(missing.values())))
        verb = "is" if len(missing) == 1 else "are"
        raise UsageError(
            f"{command} needs {', '.join(sorted(missing))}, which {verb} not installed: "
            f'pip install "cfr-gym[{extras}]"' + (f" {hint}" if hint else "")
        )


def output_file(path: str, option: str) -> None:
    """Refuse an output file that cannot be written (no folder, a folder in its place), before any work."""
    from pathlib import Path

    file = Path(path)
    if file.is_dir():
        raise UsageError(f"{option} {path!r} is a folder; give a file name")
    if not file.parent.is_dir():
        raise UsageError(f"{option} {path!r}: the folder {str(file.parent)!r} does not exist")
    if not os.access(file.parent, os.W_OK) or (file.exists() and not os.access(file, os.W_OK)):
        raise UsageError(f"{option} {path!r} cannot be written")


def speed_command(args: argparse.Namespace) -> int:
    from cfr_gym.speed import format_speed_table, run_speed_suite

    report = run_speed_suite(quick=args.quick)
    if args.json:
        print(json.dumps(report))
    else:
        print(format_speed_table(report))
    return 0


def manoeuvre_command(args: argparse.Namespace) -> int:
    from cfr_gym.manoeuvre import arc_manoeuvre, format_rows

    rows = arc_manoeuvre(speed=args.speed, curvature=args.curvature, duration=args.duration)
    print(f"Open-loop arc: u = {args.speed} m/s, c = {args.curvature} 1/m, from rest at the origin (PCTR, 1 kHz)\n")
    print(format_rows(rows))
    return 0


def benchmark_command(args: argparse.Namespace) -> int:
    from pathlib import Path

    from cfr_gym.evaluation.benchmark import ResultsFolder

    if not args.no_plots:
        require("cfr-gym benchmark", {"matplotlib": "render"}, "or run with --no-plots")
    if args.backend == "ray":
        require("cfr-gym benchmark --backend ray", {"ray": "ray"})
        if args.address is not None:
            from cfr_gym.evaluation.ray_backend import check_answers

            check_answers(args.address)  # before anything runs
    elif args.address is not None:
        raise UsageError(f"--address {args.address!r} joins a Ray cluster: it needs --backend ray")
    if args.engine == "mujoco":
        require("cfr-gym benchmark --engine mujoco", {"mujoco": "mujoco"})
    from cfr_gym.evaluation.policies import default_policy_names, parse_policies
    from cfr_gym.evaluation.scenarios import load_scenarios, suite

    # the arguments first, then the output folder: the one-line error names the user's own mistake, whatever
    # an earlier run left in --out
    if args.scenarios:
        scenarios, name = load_scenarios(args.scenarios), Path(args.scenarios).name
    else:
        scenarios, name = suite(args.suite), args.suite
    policies = parse_policies(args.policies, default_policy_names(), allow_pickle=args.allow_pickle)
    with ResultsFolder(Path(args.out), force=args.force, resume=args.resume) as folder:  # checked before anything runs
        return _run_benchmark(args, folder, scenarios, name, policies)


def _run_benchmark(args: argparse.Namespace, folder: Any, scenarios: list[Any], name: str, policies: list[Any]) -> int:
    from cfr_gym.evaluation.benchmark import BenchmarkInterrupted, run_benchmark, write_outputs

    try:
        episodes = run_benchmark(scenarios, policies, workers=args.workers, progress=not args.no_progress,
                                 on_episode=folder.append, finished=folder.finished, backend=args.backend,
                                 address=args.address, engine=args.engine, on_plan=folder.start)  # fmt: skip
    except BenchmarkInterrupted as stop:
        try:
            write_outputs(folder.folder, name, 0, stop.episodes, scenarios, plots=False, complete=False,
                          planned=stop.planned, overwrite=True, engine=args.engine)  # fmt: skip
            written = "results.json says complete: false"
        except OSError as exc:
            written = f"results.json could not be written either: {exc}"
        why = "interrupted" if stop.cause is None else f"stopped: cannot write {folder.episodes_file} ({stop.cause})"
        print(f"\n{why}: {len(stop.episodes)} of {stop.planned} episodes kept in {args.out}/ ({written}); "
              "run again with --resume to finish", file=sys.stderr)  # fmt: skip
        return 130 if stop.cause is None else 1
    markdown = write_outputs(folder.folder, name, 0, episodes, scenarios, plots=not args.no_plots, overwrite=True,
                             engine=args.engine)  # fmt: skip
    print(markdown)
    plots = "" if args.no_plots else " and plots"
    print(f"\nresults.json, summary.md, {folder.episodes_file.name}{plots} in {args.out}/")
    return 0


def robustness_command(args: argparse.Namespace) -> int:
    from pathlib import Path

    if args.out:
        output_file(args.out, "--out")

    from cfr_gym.evaluation.benchmark import run_benchmark
    from cfr_gym.evaluation.policies import parse_policies
    from cfr_gym.evaluation.robustness import CONDITIONS, robustness_scenarios, robustness_table

    conditions = list(CONDITIONS) if not args.conditions else [c.strip() for c in args.conditions.split(",")]
    scenarios = robustness_scenarios(args.task, args.starts, conditions)
    policies = parse_policies(args.policies, [], allow_pickle=args.allow_pickle)
    episodes = run_benchmark(scenarios, policies, workers=args.workers, progress=not args.no_progress)
    table = robustness_table(episodes, args.task, conditions)
    print(table)
    if args.out:
        Path(args.out).write_text(table + "\n")
    return 0


def render_command(args: argparse.Namespace) -> int:
    require("cfr-gym render", {"PIL": "render", "pygame": "render"})
    output_file(args.out, "--out")
    from cfr_gym.evaluation.render import render_episode

    frames = render_episode(args.env, args.policy, args.out, seed=args.seed, max_seconds=args.max_seconds,
                            every=args.every)  # fmt: skip
    print(f"wrote {args.out} ({frames} frames)")
    return 0


def train_command(args: argparse.Namespace) -> int:
    require("cfr-gym train", {"stable_baselines3": "train", "torch": "train", "yaml": "train"})
    from cfr_gym.agents.train import train

    if args.resume is not None:
        return _train_resume(args)
    args.env = "CFRParking-v1" if args.env is None else args.env
    args.algo = "ppo" if args.algo is None else args.algo
    if args.seeds is not None:
        return _train_seeds(args)
    if args.backend != "local" or args.address is not None:
        raise UsageError("--backend and --address run several seeds: give them with --seeds (e.g. --seeds 0-4)")
    from cfr_gym.agents.train import TrainingInterrupted

    try:
        run = train(args.env, args.algo, timesteps=args.timesteps, seed=args.seed, config_file=args.config,
                    her=args.her, out_dir=args.out, progress_bar=not args.no_progress,
                    init_from=args.init_from, **_train_options(args))  # fmt: skip
    except TrainingInterrupted as stop:
        goes_on = f"cfr-gym train --resume {stop.run} goes on" if stop.resumable else "a --jax run cannot be resumed"
        print(f"\ninterrupted after {stop.done} of {stop.planned} steps: the model so far is saved in {stop.run} "
              f"(config.yml says interrupted: true; {goes_on})", file=sys.stderr)  # fmt: skip
        return 130
    print(f"run folder: {run}")
    return 0


#: the options that set what a run trains: --resume takes them from the run it continues
RUN_SETTINGS = ("env", "algo", "her", "jax", "timesteps", "seeds", "config", "init_from", "curriculum", "eval_every",
                "eval_episodes", "residual", "residual_scale", "residual_fade", "cost_budget",
                "cost_learning_rate", "cost_per")  # fmt: skip


def _train_resume(args: argparse.Namespace) -> int:
    from cfr_gym.agents.train import TrainingInterrupted, resume_training

    given = [name for name in RUN_SETTINGS if getattr(args, name) not in (None, False)]
    if given or args.seed != 0 or args.out != "runs":
        named = given + (["seed"] if args.seed != 0 else []) + (["out"] if args.out != "runs" else [])
        raise UsageError(f"--resume continues a run with its own settings: drop --{named[0].replace('_', '-')}")
    try:
        every = {} if args.progress_every is None else {"progress_every": args.progress_every}
        run = resume_training(args.resume, progress_bar=not args.no_progress, **every)
    except TrainingInterrupted as stop:
        print(f"\ninterrupted again after {stop.done} of {stop.planned} steps: saved in {stop.run} "
              f"(cfr-gym train --resume {stop.run} goes on)", file=sys.stderr)  # fmt: skip
        return 130
    print(f"run folder: {run}")
    return 0


#: ``train``'s optional arguments the command line passes on when given
TRAIN_OPTIONS = ("progress_every", "eval_every", "eval_episodes", "residual", "residual_scale", "residual_fade",
                 "cost_budget", "cost_learning_rate", "cost_per")  # fmt: skip
#: options that only modify another: (option, the one it needs, what it does to it)
DEPENDENT_OPTIONS = (
    ("residual_scale", "residual", "scales the correction of --residual BASE"),
    ("residual_fade", "residual", "fades the correction of --residual BASE near the goal"),
    ("cost_learning_rate", "cost_budget", "is the dual step of --cost-budget"),
    ("cost_per", "cost_budget", "says what the budget of --cost-budget is per"),
)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _train_options(args: argparse.Namespace) -> dict[str, Any]:
    """``train``'s optional arguments the command line set (only those: a plain run's call stays the same)."""
    for option, needed, what in DEPENDENT_OPTIONS:
        if getattr(args, option) is not None and getattr(args, needed) is None:
            raise UsageError(f"{_flag(option)} {what}: give {_flag(needed)} too")
    options: dict[str, Any] = {"curriculum": True} if args.curriculum else {}
    if args.jax:
        options["jax"] = True
    options.update({name: getattr(args, name) for name in TRAIN_OPTIONS if getattr(args, name) is not None})
    return options


def _train_seeds(args: argparse.Namespace) -> int:
    from cfr_gym.agents.multi_seed import parse_seeds, train_seeds

    seeds = parse_seeds(args.seeds)
    if args.backend == "ray":
        require("cfr-gym train --backend ray", {"ray": "ray"})
    elif args.address is not None:
        raise UsageError(f"--address {args.address!r} joins a Ray cluster: it needs --backend ray")
    runs = train_seeds(args.env, args.algo, seeds, backend=args.backend, address=args.address,
                       timesteps=args.timesteps, config_file=args.config, her=args.her, out_dir=args.out,
                       progress_bar=not args.no_progress, init_from=args.init_from,
                       **_train_options(args))  # fmt: skip
    for seed, run in runs.items():
        print(f"seed {seed}: run folder {run}")
    return 0


def _fixed_parameters(pairs: list[str]) -> dict[str, Any]:
    """``--fix NAME=VALUE`` (repeatable) as a dict; VALUE is read as YAML (``5`` an int, ``tiny`` a string)."""
    import yaml

    fixed: dict[str, Any] = {}
    for pair in pairs:
        name, equals, value = pair.partition("=")
        if not equals or not name.strip():
            raise UsageError(f"--fix {pair!r}: write NAME=VALUE, e.g. --fix n_steps_pow=8")
        fixed[name.strip()] = yaml.safe_load(value)
    return fixed


def sweep_command(args: argparse.Namespace) -> int:
    require("cfr-gym sweep", {"stable_baselines3": "sweep", "torch": "sweep", "yaml": "sweep", "optuna": "sweep",
                              "rl_zoo3": "sweep"})  # fmt: skip
    from cfr_gym.agents.sweep import finished_trials, run_sweep

    study = run_sweep(args.env, args.algo, args.trials, args.timesteps, out_dir=args.out, study_name=args.study,
                      storage=args.storage, journal=args.journal, config_file=args.config, seed=args.seed,
                      fixed=_fixed_parameters(args.fix))  # fmt: skip
    best = study.best_trial
    print(f"study {study.study_name!r}: {finished_trials(study)} finished trials; best: trial {best.number}, "
          f"value {best.value:.4g}, config {best.user_attrs.get('config_file')}")  # fmt: skip
    return 0


def evaluate_command(args: argparse.Namespace) -> int:
    from cfr_gym.evaluation.benchmark import run_benchmark, summarise, summary_markdown
    from cfr_gym.evaluation.policies import parse_policies
    from cfr_gym.evaluation.scenarios import suite
    from cfr_gym.tasks import TASKS, task_of

    task = task_of(args.env)  # an id outside cfr-gym raises ValueError listing cfr-gym's
    if args.env not in task.env_ids:
        raise ValueError(f"--env {args.env}: not an id of task {task.name!r} ({list(task.env_ids)})")
    scenarios = [s for s in suite(args.suite) if s.task == task.name]
    policies = parse_policies(args.policy, [], allow_pickle=args.allow_pickle)
    misfits = [p.label for p in policies if task.name not in p.tasks]
    if misfits:
        raise ValueError(f"policy {misfits[0]!r} does not serve {args.env} (task {task.name!r})")
    goal_env = args.env == task.goal_env_id
    for policy in policies:  # a goal-conditioned policy runs on the goal form of each scenario, the others never
        if policy.goal_conditioned != goal_env:
            form = "goal-conditioned" if policy.goal_conditioned else "plain"
            goal_ids = [t.goal_env_id for t in TASKS.values() if t.goal_env_id is not None]
            allowed = (task.goal_env_id or " or ".join(goal_ids)) if policy.goal_conditioned else task.env_id
            raise UsageError(f"policy {policy.label!r} is {form}: evaluate it with --env {allowed}, not {args.env}")
    if args.engine == "mujoco":
        require("cfr-gym evaluate --engine mujoco", {"mujoco": "mujoco"})
    # run_benchmark refuses a plan with no episode (e.g. an SB3 model whose spaces fit none of them)
    episodes = run_benchmark(scenarios, policies, workers=args.workers, progress=False, engine=args.engine)
    engine = "" if args.engine == "fast" else f", {args.engine} engine"
    print(summary_markdown(summarise(episodes), f"{args.policy} on {args.env}, suite {args.suite!r}{engine}"))
    return 0


def soak_command(args: argparse.Namespace) -> int:
    from cfr_gym.soak import SOAK_HEADER, run_soak, soak_anomalies, soak_report, soak_row

    if args.json:
        results = run_soak(args.steps, seed=args.seed)
        print(json.dumps(soak_report(results)))
    else:  # the table grows row by row: a long soak shows what it has done so far
        print(SOAK_HEADER, flush=True)
        results = run_soak(args.steps, seed=args.seed, on_result=lambda r: print(soak_row(r), flush=True))
        print("\n".join(soak_anomalies(results)))
    return 1 if any(r.anomalies for r in results) else 0


def _columns(rows: Sequence[tuple[str, ...]]) -> str:
    """``rows`` (the first the header) as left-aligned columns."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows)


def engine_gap_command(args: argparse.Namespace) -> int:
    from cfr_gym.evaluation.engine_gap import engine_gap, format_gap, read_results

    a, b = read_results(args.fast), read_results(args.mujoco)
    names = (str(a.get("engine", "fast")), str(b.get("engine", "mujoco")))
    if names[0] == names[1]:
        raise ValueError(f"both folders ran the {names[0]!r} engine: compare a run with another engine's")
    print(format_gap(engine_gap(a, b), *names))
    return 0


def agents_command(args: argparse.Namespace) -> int:
    from cfr_gym.agents.locate import hyperparams_files, package_data_path
    from cfr_gym.evaluation.array_policy import shipped_families
    from cfr_gym.tasks import task_of

    if args.path is not None:
        print(package_data_path(args.path))
        return 0
    rows = [("agent", "task", "algo", "seeds (default)", "folder")]
    for name, family in shipped_families().items():
        manifest = json.loads((family.default_folder / "manifest.json").read_text())
        seeds = ",".join(str(seed) for seed in family.seeds) + f" ({family.default_seed})"
        task = task_of(manifest["env"], older_versions=True).name
        rows.append((name, task, manifest["algo"], seeds, str(family.folder)))
    print("Shipped agents (--policies NAME or NAME@SEED; train --init-from NAME):\n" + _columns(rows))
    files = [("file", "path"), *((name, str(path)) for name, path in hyperparams_files().items())]
    print("\nHyperparameter files (train --config NAME):\n" + _columns(files))
    return 0
