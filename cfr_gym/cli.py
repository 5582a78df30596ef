"""The ``cfr-gym`` command line: its arguments only; what each command does is :mod:`cfr_gym.commands`.

The choices that depend on the tasks (``robustness --task``) and the suites named in the help are
read from the task registry (:data:`cfr_gym.tasks.TASKS`) when the parser is built, so a task
registered before :func:`main` runs is offered like a built-in one.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable, Sequence

from cfr_gym import __version__, commands
from cfr_gym.commands import UsageError, output_file, require

__all__ = ["UsageError", "build_parser", "main", "output_file", "require"]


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


class _Parser(argparse.ArgumentParser):
    """argparse, with its errors as one line (exit code 2) instead of the usage block."""

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see {self.prog} --help)\n")
        sys.exit(2)


def _allow_pickle_flag(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--allow-pickle",
        action="store_true",
        help="unpickle SB3 model files and vecnormalize.pkl in full: they can run any code (trusted files only)",
    )


NO_PROGRESS_HELP = "no progress: neither the bar (on a terminal) nor a line every ~10 s (redirected)"


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``cfr-gym`` (the task and suite names read from the registry now)."""
    from cfr_gym.evaluation.scenarios import suite_names
    from cfr_gym.tasks import TASKS

    suites = ", ".join(suite_names())
    parser = _Parser(prog="cfr-gym", description="Compliant-framed robot environments and tools.")
    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    speed = sub.add_parser("speed", help="measure simulator and environment throughput")
    speed.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    speed.add_argument("--quick", action="store_true", help="fewer repeats (a rough figure in seconds)")
    speed.set_defaults(func=commands.speed_command)

    manoeuvre = sub.add_parser("manoeuvre", help="simulate an open-loop arc at the thesis speed and tabulate it")
    manoeuvre.add_argument("--speed", type=float, default=0.3, help="u [m/s] (default 0.3)")
    manoeuvre.add_argument("--curvature", type=float, default=1.0, help="c [1/m] (default 1.0)")
    manoeuvre.add_argument("--duration", type=_at_least(1.0, float), default=10.0, help="[s], >= 1 (default 10)")
    manoeuvre.set_defaults(func=commands.manoeuvre_command)

    bench = sub.add_parser("benchmark", help="learned vs Lyapunov controllers on a scenario suite")
    source = bench.add_mutually_exclusive_group()
    source.add_argument("--suite", default="thesis", help=f"a scenario suite: {suites} (default thesis)")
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
    bench.set_defaults(func=commands.benchmark_command)

    render = sub.add_parser("render", help="render one episode of a policy to a GIF")
    render.add_argument("--env", default="CFRParking-v1", help="env id (default CFRParking-v1)")
    render.add_argument("--policy", default=None, help="policy name (default: the thesis controller for the env)")
    render.add_argument("--out", default="episode.gif", help="output GIF (default episode.gif)")
    render.add_argument("--seed", type=_at_least(0), default=0)
    render.add_argument("--max-seconds", type=_at_least(0.0, float, strict=True), default=60.0, help="[s] (default 60)")
    render.add_argument("--every", type=_at_least(1), default=4, help="keep one frame in N steps (default 4)")
    render.set_defaults(func=commands.render_command)

    robust = sub.add_parser("robustness", help="the policies across friction, encoder resolution and plant mismatch")
    robust.add_argument("--policies", required=True, help="comma-separated names, as for benchmark")
    robust.add_argument("--task", required=True, choices=list(TASKS))
    _allow_pickle_flag(robust)
    robust.add_argument("--starts", type=_at_least(1), default=10, help="standard-suite scenarios per condition")
    robust.add_argument("--conditions", default=None, help="comma-separated (default: every one)")
    robust.add_argument("--workers", type=_at_least(1), default=2)
    robust.add_argument("--out", default=None, help="also write the table to this Markdown file")
    robust.add_argument("--no-progress", action="store_true", help=NO_PROGRESS_HELP)
    robust.set_defaults(func=commands.robustness_command)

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
    train.add_argument("--residual-fade", type=_at_least(0.0, float, strict=True), default=None, metavar="M",
                       help="with --residual, parking: the correction fades out within M metres of the goal "
                            "(as (e/M)^2), leaving the law its own final approach (default: no fade)")  # fmt: skip
    train.add_argument("--cost-budget", type=_at_least(0.0, float), default=None, metavar="STEPS",
                       help="PPO under the constraint mean episode cost <= STEPS (summed info['cost']: steps above "
                            "mu N; 20 is 1 s at 20 Hz; with --cost-per step a fraction of the steps), by a Lagrange "
                            "multiplier")  # fmt: skip
    train.add_argument("--cost-learning-rate", type=_at_least(0.0, float, strict=True), default=None, metavar="RATE",
                       help="with --cost-budget: the multiplier's dual step per rollout (default 0.05)")  # fmt: skip
    train.add_argument("--cost-per", choices=("episode", "step"), default=None,
                       help="with --cost-budget: a budget per episode (steps above mu N, the default) or per step "
                            "(the fraction of the time above mu N, in [0, 1])")  # fmt: skip
    train.add_argument("--jax", action="store_true",
                       help="sac, td3, tqc: train with SBX (SB3's API on JAX; pip install \"cfr-gym[jax]\") "
                            "instead of SB3's torch (docs/training.md)")  # fmt: skip
    train.add_argument("--curriculum", action="store_true",
                       help="parking: train against a loose success test that tightens to the env's own "
                            "(the config's curriculum: settings, else 0.20 m/30 deg, 0.10/20, 0.05/15, then "
                            "0.02/10; docs/training.md)")  # fmt: skip
    train.set_defaults(func=commands.train_command)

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
    sweep.set_defaults(func=commands.sweep_command)

    evaluate = sub.add_parser("evaluate", help="the benchmark metrics of one policy on one env")
    evaluate.add_argument("--policy", required=True, help="a name (baseline or shipped) or label=path/to/model.zip")
    evaluate.add_argument("--env", default="CFRParking-v1")
    _allow_pickle_flag(evaluate)
    evaluate.add_argument("--suite", default="standard", help=f"a scenario suite: {suites} (default standard)")
    evaluate.add_argument("--workers", type=_at_least(1), default=2)
    evaluate.add_argument("--engine", choices=["fast", "mujoco"], default="fast",
                          help="physics: the compiled kernel (default) or MuJoCo (the mujoco extra)")  # fmt: skip
    evaluate.set_defaults(func=commands.evaluate_command)

    gap = sub.add_parser(
        "engine-gap", help="the same benchmark on two engines, episode by episode (the sim-to-sim gap)"
    )
    gap.add_argument("--fast", required=True, metavar="DIR", help="results folder of the run on the fast engine")
    gap.add_argument("--mujoco", required=True, metavar="DIR", help="results folder of the run with --engine mujoco")
    gap.set_defaults(func=commands.engine_gap_command)

    agents = sub.add_parser("agents", help="the shipped agents and hyperparameter files, with where they are installed")
    agents.add_argument("--path", default=None, metavar="NAME",
                        help="print one's path: an agent (ppo_parking, ppo_parking@1) or a file (ppo.yml)")  # fmt: skip
    agents.set_defaults(func=commands.agents_command)

    soak = sub.add_parser("soak", help="long random and baseline runs watching for NaN, out-of-space or exceptions")
    soak.add_argument("--steps", type=_at_least(1), default=1_000_000, help="env-steps per run (default 1,000,000)")
    soak.add_argument("--seed", type=_at_least(0), default=0)
    soak.add_argument("--json", action="store_true")
    soak.set_defaults(func=commands.soak_command)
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
