"""The ``cfr-gym`` command line."""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
from collections.abc import Callable, Sequence
from typing import Any

from cfr_gym import __version__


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


def _at_least(minimum: float, kind: Callable[[str], float] = int, strict: bool = False) -> Callable[[str], float]:
    """An argparse type: a number >= ``minimum`` (> with ``strict``), else a one-line error naming the range."""

    def parse(text: str) -> float:
        try:
            value = kind(text)
        except ValueError:
            what = "an integer" if kind is int else "a number"
            raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}") from None
        if value < minimum or (strict and value == minimum) or value != value:
            bound = f"> {minimum}" if strict else f">= {minimum}"
            raise argparse.ArgumentTypeError(f"must be {bound}, got {text}")
        return value

    return parse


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


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as one line (exit code 2) instead of the usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)


def _speed(args: argparse.Namespace) -> int:
    from cfr_gym.speed import format_speed_table, run_speed_suite

    report = run_speed_suite(quick=args.quick)
    if args.json:
        print(json.dumps(report))
    else:
        print(format_speed_table(report))
    return 0


def _manoeuvre(args: argparse.Namespace) -> int:
    from cfr_gym.manoeuvre import arc_manoeuvre, format_rows

    rows = arc_manoeuvre(speed=args.speed, curvature=args.curvature, duration=args.duration)
    print(f"Open-loop arc: u = {args.speed} m/s, c = {args.curvature} 1/m, from rest at the origin (PCTR, 1 kHz)\n")
    print(format_rows(rows))
    return 0


def _benchmark(args: argparse.Namespace) -> int:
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


def _robustness(args: argparse.Namespace) -> int:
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


def _render(args: argparse.Namespace) -> int:
    require("cfr-gym render", {"PIL": "render", "pygame": "render"})
    output_file(args.out, "--out")
    from cfr_gym.evaluation.render import render_episode

    frames = render_episode(args.env, args.policy, args.out, seed=args.seed, max_seconds=args.max_seconds,
                            every=args.every)  # fmt: skip
    print(f"wrote {args.out} ({frames} frames)")
    return 0


def _train(args: argparse.Namespace) -> int:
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
        print(f"\ninterrupted after {stop.done} of {stop.planned} steps: the model so far is saved in {stop.run} "
              f"(config.yml says interrupted: true; cfr-gym train --resume {stop.run} goes on)",
              file=sys.stderr)  # fmt: skip
        return 130
    print(f"run folder: {run}")
    return 0


#: the options that set what a run trains: --resume takes them from the run it continues
RUN_SETTINGS = ("env", "algo", "her", "timesteps", "seeds", "config", "init_from", "curriculum", "eval_every",
                "eval_episodes", "residual", "residual_scale", "cost_budget", "cost_learning_rate")  # fmt: skip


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
TRAIN_OPTIONS = ("progress_every", "eval_every", "eval_episodes", "residual", "residual_scale", "cost_budget",
                 "cost_learning_rate")  # fmt: skip
#: options that only modify another: (option, the one it needs, what it does to it)
DEPENDENT_OPTIONS = (
    ("residual_scale", "residual", "scales the correction of --residual BASE"),
    ("cost_learning_rate", "cost_budget", "is the dual step of --cost-budget"),
)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _train_options(args: argparse.Namespace) -> dict[str, Any]:
    """``train``'s optional arguments the command line set (only those: a plain run's call stays the same)."""
    for option, needed, what in DEPENDENT_OPTIONS:
        if getattr(args, option) is not None and getattr(args, needed) is None:
            raise UsageError(f"{_flag(option)} {what}: give {_flag(needed)} too")
    options: dict[str, Any] = {"curriculum": True} if args.curriculum else {}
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


def _sweep(args: argparse.Namespace) -> int:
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


def _evaluate(args: argparse.Namespace) -> int:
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


def _soak(args: argparse.Namespace) -> int:
    from cfr_gym.soak import SOAK_HEADER, run_soak, soak_anomalies, soak_report, soak_row

    if args.json:
        results = run_soak(args.steps, seed=args.seed)
        print(json.dumps(soak_report(results)))
    else:  # the table grows row by row: a long soak shows what it has done so far
        print(SOAK_HEADER, flush=True)
        results = run_soak(args.steps, seed=args.seed, on_result=lambda r: print(soak_row(r), flush=True))
        print("\n".join(soak_anomalies(results)))
    return 1 if any(r.anomalies for r in results) else 0


def _columns(rows: list[tuple[str, ...]]) -> str:
    """``rows`` (the first the header) as left-aligned columns."""
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip() for row in rows)


def _engine_gap(args: argparse.Namespace) -> int:
    from cfr_gym.evaluation.engine_gap import engine_gap, format_gap, read_results

    a, b = read_results(args.fast), read_results(args.mujoco)
    names = (str(a.get("engine", "fast")), str(b.get("engine", "mujoco")))
    if names[0] == names[1]:
        raise ValueError(f"both folders ran the {names[0]!r} engine: compare a run with another engine's")
    print(format_gap(engine_gap(a, b), *names))
    return 0


def _agents(args: argparse.Namespace) -> int:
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


def _allow_pickle_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-pickle",
        action="store_true",
        help="unpickle SB3 model files and vecnormalize.pkl in full: they can run any code (trusted files only)",
    )


NO_PROGRESS_HELP = "no progress: neither the bar (on a terminal) nor a line every ~10 s (redirected)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cfr-gym``."""
    parser = _Parser(prog="cfr-gym", description="Compliant-framed robot environments and tools.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    speed = sub.add_parser("speed", help="measure simulator and environment throughput")
    speed.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    speed.add_argument("--quick", action="store_true", help="fewer repeats (a rough figure in seconds)")
    speed.set_defaults(func=_speed)

    manoeuvre = sub.add_parser("manoeuvre", help="simulate an open-loop arc at the thesis speed and tabulate it")
    manoeuvre.add_argument("--speed", type=float, default=0.3, help="u [m/s] (default 0.3)")
    manoeuvre.add_argument("--curvature", type=float, default=1.0, help="c [1/m] (default 1.0)")
    manoeuvre.add_argument("--duration", type=_at_least(1.0, float), default=10.0, help="[s], >= 1 (default 10)")
    manoeuvre.set_defaults(func=_manoeuvre)

    bench = sub.add_parser("benchmark", help="learned vs Lyapunov controllers on a scenario suite")
    source = bench.add_mutually_exclusive_group()
    source.add_argument("--suite", default="thesis", help="thesis (default), standard or quick")
    source.add_argument("--scenarios", help="a JSON or YAML file of scenarios")
    bench.add_argument("--policies", help="comma-separated names, or label=path/to/sb3_model.zip")
    _allow_pickle_flag(bench)
    bench.add_argument("--out", default="benchmark_out", help="output folder (default benchmark_out)")
    bench.add_argument("--workers", type=_at_least(1), default=2, help="processes (default 2)")
    bench.add_argument(
        "--backend",
        choices=["local", "ray"],
        default="local",
        help="local process pool (default) or ray: a Ray task per episode (see docs/scaling.md)",
    )
    bench.add_argument("--address", default=None, help="Ray cluster to join (auto, HOST:6379); default: Ray here")
    bench.add_argument("--engine", choices=["fast", "mujoco"], default="fast",
                       help="physics: the compiled kernel (default) or MuJoCo (the mujoco extra)")  # fmt: skip
    bench.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    bench.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    rerun = bench.add_mutually_exclusive_group()
    rerun.add_argument("--force", action="store_true", help="overwrite an earlier benchmark in --out")
    rerun.add_argument("--resume", action="store_true", help="continue an interrupted benchmark in --out")
    bench.set_defaults(func=_benchmark)

    render = sub.add_parser("render", help="render one episode of a policy to a GIF")
    render.add_argument("--env", default="CFRParking-v1", help="env id (default CFRParking-v1)")
    render.add_argument("--policy", default=None, help="policy name (default: the thesis controller for the env)")
    render.add_argument("--out", default="episode.gif", help="output GIF (default episode.gif)")
    render.add_argument("--seed", type=_at_least(0), default=0)
    render.add_argument("--max-seconds", type=_at_least(0.0, float, strict=True), default=60.0, help="[s] (default 60)")
    render.add_argument("--every", type=_at_least(1), default=4, help="keep one frame in N steps (default 4)")
    render.set_defaults(func=_render)

    robust = sub.add_parser("robustness", help="the policies across friction, encoder resolution and plant mismatch")
    robust.add_argument("--policies", required=True, help="comma-separated names, as for benchmark")
    robust.add_argument("--task", required=True, choices=["parking", "path"])
    _allow_pickle_flag(robust)
    robust.add_argument("--starts", type=_at_least(1), default=10, help="standard-suite scenarios per condition")
    robust.add_argument("--conditions", default=None, help="comma-separated (default: every one)")
    robust.add_argument("--workers", type=_at_least(1), default=2)
    robust.add_argument("--out", default=None, help="also write the table to this Markdown file")
    robust.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    robust.set_defaults(func=_robustness)

    train = sub.add_parser("train", help="train a Stable-Baselines3 agent on the batched simulator")
    train.add_argument("--env", default=None, help="CFRParking-v1 (default) or CFRPathFollow-v1")
    train.add_argument("--algo", default=None, choices=["ppo", "sac", "td3", "tqc"], help="default ppo")
    train.add_argument("--resume", default=None, metavar="RUN",
                       help="continue the run folder RUN, stopped with Ctrl-C, with its own settings")  # fmt: skip
    train.add_argument("--her", action="store_true", help="hindsight experience replay (goal-conditioned parking)")
    train.add_argument("--timesteps", type=_at_least(1), default=None,
                       help="override the config's n_timesteps; rounded up to whole collections (PPO: n_steps x "
                            "n_envs, SAC/TD3/TQC: train_freq x n_envs), said once when it changes; summary.json "
                            "records timesteps_requested and timesteps (run)")  # fmt: skip
    seeding = train.add_mutually_exclusive_group()
    seeding.add_argument("--seed", type=_at_least(0), default=0)
    seeding.add_argument("--seeds", default=None, help="one run per seed: a range 0-4 or a list 0,2,5")
    train.add_argument("--backend", choices=["local", "ray"], default="local",
                       help="with --seeds: one run after another (default) or each a Ray task")  # fmt: skip
    train.add_argument("--address", default=None, help="with --backend ray: the cluster to join (default: Ray here)")
    train.add_argument("--config", default=None,
                       help="rl-zoo-style YAML: a file or a packaged one's name (default ALGO.yml)")  # fmt: skip
    train.add_argument("--out", default="runs", help="parent of the run folder (default runs)")
    train.add_argument("--no-progress", action="store_true", help="no progress bar and no progress lines")
    train.add_argument("--progress-every", type=_at_least(0, float), default=None, metavar="SECONDS",
                       help="where stderr is not a terminal: a progress line (success rate, env-steps/s) every "
                            "SECONDS (default 30; on a terminal a bar shows them)")  # fmt: skip
    train.add_argument("--init-from", default=None,
                       help="a PPO policy to start from: a shipped agent (ppo_parking) or a folder")  # fmt: skip
    train.add_argument("--eval-every", type=_at_least(1), default=None, metavar="STEPS",
                       help="evaluate (deterministic, held-back starts, the env's own test) every STEPS env-steps "
                            "(default 100,000)")  # fmt: skip
    train.add_argument("--eval-episodes", type=_at_least(1), default=None, metavar="N",
                       help="episodes per evaluation (default 16)")  # fmt: skip
    train.add_argument("--residual", default=None, metavar="BASE",
                       help="learn a bounded correction to the reference law BASE (indiveri, ...) instead of a "
                            "policy from scratch; RUN/policy/ is then the whole controller")  # fmt: skip
    train.add_argument("--residual-scale", type=_at_least(0.0, float, strict=True), default=None, metavar="S",
                       help="with --residual: the correction's scale in (0, 2] (default 0.3)")  # fmt: skip
    train.add_argument("--cost-budget", type=_at_least(0.0, float), default=None, metavar="STEPS",
                       help="PPO under the constraint mean episode cost <= STEPS (summed info['cost']: steps above "
                            "mu N; 20 is 1 s at 20 Hz), by a Lagrange multiplier")  # fmt: skip
    train.add_argument("--cost-learning-rate", type=_at_least(0.0, float, strict=True), default=None, metavar="RATE",
                       help="with --cost-budget: the multiplier's dual step per rollout (default 0.05)")  # fmt: skip
    train.add_argument("--curriculum", action="store_true",
                       help="parking: train against a loose success test that tightens to the env's own "
                            "(the config's curriculum: settings, else 0.20 m/30 deg, 0.10/20, 0.05/15, then "
                            "0.02/10; docs/training.md)")  # fmt: skip
    train.set_defaults(func=_train)

    sweep = sub.add_parser("sweep", help="an Optuna hyperparameter sweep in a database (rl-zoo3's search space)")
    sweep.add_argument("--env", required=True, help="CFRParking-v1 or CFRPathFollow-v1")
    sweep.add_argument("--algo", required=True, choices=["ppo", "sac"])
    sweep.add_argument("--trials", type=_at_least(1), required=True, help="finished trials the study should hold")
    sweep.add_argument("--timesteps", type=_at_least(1), required=True, help="environment steps per trial")
    sweep.add_argument("--study", default=None, help="study name (default ENV_ALGO)")
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--storage", default=None, help="database URL (default sqlite:///OUT/STUDY.db)")
    where.add_argument("--journal", default=None, help="an Optuna journal file (a file system the machines share)")
    sweep.add_argument("--config", default=None,
                       help="base hyperparameters: a file, or a packaged one by name (default ALGO.yml)")  # fmt: skip
    sweep.add_argument("--seed", type=_at_least(0), default=0, help="training seed of every trial and the sampler's")
    sweep.add_argument("--fix", action="append", default=[], metavar="NAME=VALUE",
                       help="hold a parameter of rl-zoo3's search space, e.g. net_arch=small (repeatable)")  # fmt: skip
    sweep.add_argument("--out", default="sweeps", help="trial configs, run folders, the SQLite file (default sweeps)")
    sweep.set_defaults(func=_sweep)

    evaluate = sub.add_parser("evaluate", help="the benchmark metrics of one policy on one env")
    evaluate.add_argument("--policy", required=True, help="a name (baseline or shipped) or label=path/to/model.zip")
    evaluate.add_argument("--env", default="CFRParking-v1")
    _allow_pickle_flag(evaluate)
    evaluate.add_argument("--suite", default="standard", help="standard (default), thesis or quick")
    evaluate.add_argument("--workers", type=_at_least(1), default=2)
    evaluate.add_argument("--engine", choices=["fast", "mujoco"], default="fast",
                          help="physics: the compiled kernel (default) or MuJoCo (the mujoco extra)")  # fmt: skip
    evaluate.set_defaults(func=_evaluate)

    gap = sub.add_parser(
        "engine-gap", help="the same benchmark on two engines, episode by episode (the sim-to-sim gap)"
    )
    gap.add_argument("--fast", required=True, metavar="DIR", help="results folder of the run on the fast engine")
    gap.add_argument("--mujoco", required=True, metavar="DIR", help="results folder of the run with --engine mujoco")
    gap.set_defaults(func=_engine_gap)

    agents = sub.add_parser("agents", help="the shipped agents and hyperparameter files, with where they are installed")
    agents.add_argument("--path", default=None, metavar="NAME",
                        help="print one's path: an agent (ppo_parking, ppo_parking@1) or a file (ppo.yml)")  # fmt: skip
    agents.set_defaults(func=_agents)

    soak = sub.add_parser("soak", help="long random and baseline runs watching for NaN, out-of-space or exceptions")
    soak.add_argument("--steps", type=_at_least(1), default=1_000_000, help="env-steps per run (default 1,000,000)")
    soak.add_argument("--seed", type=_at_least(0), default=0)
    soak.add_argument("--json", action="store_true")
    soak.set_defaults(func=_soak)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``cfr-gym``."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.func(args))
    except ValueError as exc:
        # Bad input raises ValueError naming the input and what is allowed (the project's rule): the user
        # gets that one line. Anything else is a bug and keeps its traceback; CFR_GYM_TRACEBACK=1 shows both.
        if os.environ.get("CFR_GYM_TRACEBACK"):
            raise
        message = " ".join(str(exc).split())
        print(f"cfr-gym {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
