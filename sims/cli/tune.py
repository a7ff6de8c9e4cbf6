"""`python -m sims tune`: Pareto-optimal gains for each controller, and the comparison on
equal terms.

    python -m sims tune --controller all --case sat --trials 300 --out tuned/

Writes into --out: `study.log` (the optuna journal the studies resume from), `front.csv`
(the fronts: gains, objectives, a config JSON per point under `configs/`),
`reference.csv` (the paper's gains on the same objectives), `tuned_<case>.png/.svg`
and `verdict.md`. Every option is checked before anything runs; a bad one exits with
code 2 and one line naming it. Ctrl-C keeps the finished generations and exits with 130.
The work is done by `sims.study.tune` and `sims.paper.tuned_report`, imported only when the command
runs (optuna and Dask are not needed by the other commands).
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from sims.cli.base_flags import add_base_flags, base_config, parse_assignments
from sims.config import ALL_CONTROLLERS
from sims.parameters import ConfigError

EXIT_INTERRUPTED = 130
RESERVED = {"controller": "is chosen with --controller"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m sims tune`."""
    add = parser.add_argument
    add(
        "--controller",
        default="antsmc",
        choices=(*ALL_CONTROLLERS, "all"),
        help="the controller to tune, or all (each with the same budget)",
    )
    add_base_flags(parser, "of the base")
    add(
        "--space",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:log]",
        help="search NAME over [LOW, HIGH] (log-uniform with :log) instead of its default "
        "range; a gain of another controller applies to that controller only",
    )
    add(
        "--fix",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="hold a gain at VALUE (removed from the space)",
    )
    add(
        "--objectives",
        default="max_abs_error,chattering,peak_torque_initial",
        help="comma-separated, minimised together (default: all three)",
    )
    add(
        "--robust",
        type=int,
        default=0,
        metavar="N",
        help="score each candidate on the same N Monte Carlo plants (default 0: nominal)",
    )
    add("--robust-stat", default="worst", help="worst (default), p95 or mean over the plants")
    add(
        "--max-torque",
        default="rating",
        metavar="rating|none|N_M",
        help="constraint on peak |tau| over the run, every plant: rating (default) keeps each "
        "joint within the robot's rated torque (the PUMA560's 97.6 / 186.4 / 89.4 N m, "
        "another robot's <limit effort>), a number bounds every joint, none lifts it",
    )
    add("--trials", type=int, default=300, help="trials per controller (the study's total)")
    add("--population", type=int, default=50, help="NSGA-II population: candidates per batch")
    add("--seed", type=int, default=0, help="seed of the sampler and of the plants")
    add(
        "--kernel",
        choices=("batch", "scalar"),
        help="what the search runs on: batch (the default, any robot; the front is then "
        "rerun on the scalar kernel, whose numbers are reported) or scalar (the default for "
        "a user law on another robot than the PUMA560: the n-joint batch kernel runs the "
        "built-in laws only, and leaves a user law's runs to the scalar kernel)",
    )
    add(
        "--scheduler",
        metavar="ADDRESS|FILE",
        help="run on a Dask cluster (default: a local cluster on every core)",
    )
    add("--out", type=Path, required=True, help="output directory")
    add("--resume", action="store_true", help="continue the studies saved in --out")
    add(
        "--report",
        action="store_true",
        help="run no trials: write the fronts, figures and verdict of the saved studies",
    )
    add("--quiet", action="store_true", help="no progress bar")  # fmt: skip


def build_specs(args: argparse.Namespace) -> list:
    """One TuneSpec per controller asked for (all: every controller of the table, on the
    same budget); every error is raised here, before any run."""
    from sims.study.tune import (
        TuneSpec,
        build_space,
        parse_dimension,
        parse_max_torque,
        tunable_parameter,
    )

    fixed = parse_assignments(args.fix, "--fix", RESERVED)
    for name in fixed:
        tunable_parameter(name)
    overrides = [parse_dimension(text) for text in args.space]
    base = base_config(args, fixed, RESERVED)
    controllers = ALL_CONTROLLERS if args.controller == "all" else (args.controller,)
    tuned_groups = set(controllers)
    for dimension in overrides:
        group = dimension.name.split(".")[0]
        if group in ALL_CONTROLLERS and group not in tuned_groups:
            raise ConfigError(
                dimension.name,
                f"is a gain of {group}, which is not tuned here (--controller {args.controller})",
            )
    objectives = tuple(name.strip() for name in args.objectives.split(",") if name.strip())
    max_torque = parse_max_torque(args.max_torque)
    return [
        TuneSpec(base.with_values({"controller": controller}),
                 build_space(controller, overrides, tuple(fixed)),
                 objectives=objectives, robust=args.robust, robust_stat=args.robust_stat,
                 max_torque=max_torque, plant_seed=args.seed,
                 population=args.population)
        for controller in controllers
    ]  # fmt: skip


def main(args: argparse.Namespace) -> int:
    """Tune, then write the report. Returns 0, 2 on bad options, 130 on Ctrl-C."""
    from sims.paper import tuned_report
    from sims.study import sweep, tune

    if args.trials < 1:
        raise ConfigError("--trials", f"must be at least 1, got {args.trials}")
    specs = [] if args.report else build_specs(args)
    out: Path = args.out
    storage = out / tune.STUDY_FILE
    # Each search runs on --kernel (by default the fastest that runs its law on the robot,
    # `sims.study.sweep.default_kernel`); every reported number (front, reference, rerun
    # check) is the scalar kernel's.
    reported = tune.default_evaluate(scheduler=args.scheduler, kernel="scalar")
    batch = tune.default_evaluate(scheduler=args.scheduler, kernel="batch")
    if specs:
        out.mkdir(parents=True, exist_ok=True)
    try:
        for spec in specs:
            bar = None if args.quiet else _Bar(spec.study_name)
            on_batch = (args.kernel or sweep.default_kernel(spec.base)) == "batch"
            tune.tune(spec, trials=args.trials, seed=args.seed, storage=storage,
                      resume=args.resume, evaluate=batch if on_batch else reported,
                      rerun=reported if on_batch else None,
                      on_progress=None if bar is None else bar.update,
                      command=command_line(args))  # fmt: skip
            if bar is not None:
                bar.close()
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: the finished generations are saved in {storage}; rerun with --resume",
            file=sys.stderr,
        )
        return EXIT_INTERRUPTED
    results = tune.load_results(storage)
    report = tuned_report.write_report(results, out, evaluate=reported)
    for result in results:
        print(
            f"{result.spec.study_name}: {len(result.trials)} trials, front of {len(result.front)}"
        )
    print(f"wrote {', '.join(str(p) for p in report.paths if p.suffix != '.svg')}")
    agree = sum(check.agrees for check in report.checks)
    print(f"rerun check: {agree} of {len(report.checks)} chosen points agree exactly")
    return 0


def command_line(args: argparse.Namespace) -> str:
    """The command that reproduces `args`, for the report."""
    parts = ["python", "-m", "sims", "tune", "--controller", args.controller]
    for name in ("case", "preset", "robot", "dt", "duration", "max_torque", "kernel", "scheduler"):
        if getattr(args, name) is not None:
            parts += [f"--{name.replace('_', '-')}", str(getattr(args, name))]
    for option, items in (("--set", args.set), ("--space", args.space), ("--fix", args.fix)):
        for item in items:
            parts += [option, item]
    parts += ["--objectives", args.objectives]
    if args.robust:
        parts += ["--robust", str(args.robust), "--robust-stat", args.robust_stat]
    parts += [
        "--trials",
        str(args.trials),
        "--population",
        str(args.population),
        "--seed",
        str(args.seed),
        "--out",
        str(args.out),
    ]
    return shlex.join(parts)


class _Bar:
    """`tune antsmc-sat [######....] 150/300  front 23  best max |e| 5.1e-07 ...` on stderr,
    redrawn on a terminal, a line per generation otherwise."""

    def __init__(self, study: str, width: int = 20):
        self._study, self._width = study, width
        self._interactive = sys.stderr.isatty()

    def update(self, progress) -> None:
        from sims.study.tune import OBJECTIVE_LABELS

        filled = round(self._width * progress.done / progress.total)
        best = ", ".join(f"{OBJECTIVE_LABELS[name][0]} {value:.3g}"
                         for name, value in progress.best.items())  # fmt: skip
        best = f"best {best}" if best else "no candidate within the bounds yet"
        text = (
            f"tune {self._study} [{'#' * filled}{'.' * (self._width - filled)}] "
            f"{progress.done}/{progress.total}  front {progress.front_size}  {best}"
        )
        sys.stderr.write(("\r" + text + "   ") if self._interactive else text + "\n")
        sys.stderr.flush()

    def close(self) -> None:
        if self._interactive:
            sys.stderr.write("\n")
            sys.stderr.flush()
