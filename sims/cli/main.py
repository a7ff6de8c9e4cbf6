"""`python -m sims`: the simulations of Vo & Kang (2018) on a PUMA560, from the shell.

    python -m sims compare --case sign            # the paper's three controllers side by side
    python -m sims compare --controllers antsmc,sta,ctpd   # any of them, the rivals included
    python -m sims run --controller antsmc --set antsmc.g0=20 --json run.json
    python -m sims COMMAND --help                 # a command's flags

Invalid input exits with code 2 and one line on stderr naming the parameter; a diverged
run exits with code 3 (its JSON is still written). `-` as an output PATH (`--json -`,
`run --npz -`) writes that output to stdout and the command's other text to stderr. A
reader that closes the pipe early (`| head`) ends the command quietly with code 141.
The manual: docs/cli.md. The dashboard is `python -m app`, a replay page to hand out
`python -m app.replay`. `--law FILE` adds a user control law to run, compare, sweep and
tune (docs/laws.md): `python -m sims run --law examples/ismc.py --controller ismc`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Sequence

from sims import controllers, parameters, robots
from sims.benchmarks import kernel as bench
from sims.cli import figures as figures_cli
from sims.cli import sweep as sweep_cli
from sims.cli import tune as tune_cli
from sims.cli.base_flags import add_base_flags, base_config, robot_name
from sims.cli.command import EXIT_BROKEN_PIPE as EXIT_BROKEN_PIPE  # the tests' name for it
from sims.cli.command import (
    EXIT_DIVERGED,
    EXIT_INVALID,
    CommandParser,
    manual_parser,
    run_command,
)
from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.controllers import controller
from sims.laws import law_files, load_laws
from sims.metric_table import comparison_rows
from sims.parameters import ConfigError
from sims.result import DIVERGED, SimulationResult
from sims.simulation import simulate, simulate_all
from sims.warm_up import IN_PROCESS, load_here


def _write_json(path: str, data: object) -> None:
    with open(path, "w") as handle:
        json.dump(data, handle, indent=2)
        handle.write("\n")


def _load_kernel(config: SimulationConfig) -> str | None:
    """Load the simulation kernel of the config's robot before the runs, so that their
    times are their own; on the first run after an install or with a new set of laws numba
    compiles it, and the line that says so and how long it took (else None)."""
    started = time.perf_counter()
    if load_here(config.robot) != IN_PROCESS:
        return None
    name = "simulation kernel" if config.robot == robots.DEFAULT else "arm kernel (every robot)"
    return (
        f"compiled the {name} first: {time.perf_counter() - started:.1f} s "
        "(once: numba caches it on disk; not in the times above)"
    )


def robot_line(config: SimulationConfig) -> str:
    """ "robot: Two-link planar arm (planar2, 2 joints)" for another robot than the
    PUMA560, "" for it (every output of the paper's arm stays as it was)."""
    if config.robot == robots.DEFAULT:
        return ""
    model = config.robot_model
    return f"robot: {model.title} ({model.name}, {model.dof} joints)\n"


def _run(args: argparse.Namespace) -> int:
    config = base_config(args, {"controller": args.controller})
    compiled = _load_kernel(config)
    result = simulate(config)
    # The files first: a closed stdout must not cost them.
    if args.json:
        _write_json(args.json, result.summary_dict())
    if args.npz:
        result.save_npz(args.npz)
    print(robot_line(config) + result.summary())
    if compiled:
        print(compiled)
    return EXIT_DIVERGED if result.status == DIVERGED else 0


def comparison_table(results: dict[str, SimulationResult]) -> str:
    """The metrics of several runs side by side, one column per controller."""
    names = list(results)
    rows = comparison_rows(results)
    header = ("", [CONTROLLER_NAMES[results[n].controller] for n in names])
    width = max(len(label) for label, _ in [header, *rows])
    column = max(14, *(len(cell) for _, cells in [header, *rows] for cell in cells))
    lines = [
        label.ljust(width) + "".join(c.rjust(column + 2) for c in cells)
        for label, cells in [header, *rows]
    ]
    lines.insert(1, "-" * len(lines[0]))
    return "\n".join(lines)


def _compare(args: argparse.Namespace) -> int:
    from sims.study.sweep import parse_names  # the sweep's parser, loaded when needed

    names = parse_names(args.controllers, controllers.ALL_CONTROLLERS, "--controllers")
    config = base_config(args)
    compiled = _load_kernel(config)
    results = simulate_all(config, names)
    if args.json:
        _write_json(args.json, {name: r.summary_dict() for name, r in results.items()})
    window = f"window [{config.window_start:g}, {config.duration:g}] s"
    unswitched = [CONTROLLER_NAMES[n] for n in names if not controller(n).switching]
    no_switching = f" ({', '.join(unswitched)}: no switching)" if unswitched else ""
    print(f"{robot_line(config)}case {config.case}{no_switching}, dt = {config.dt:g} s, {window}")
    print(comparison_table(results))
    if compiled:
        print(compiled)
    return EXIT_DIVERGED if any(r.status == DIVERGED for r in results.values()) else 0


def _params(args: argparse.Namespace) -> int:
    defaults = SimulationConfig.for_robot(robot_name(args.robot) if args.robot else robots.DEFAULT)
    for p in parameters.PARAMETERS:
        symbol = f" ({p.symbol})" if p.symbol else ""
        unit = f" [{p.unit}]" if p.unit else ""
        print(f"{p.name} = {defaults.get(p.name)!r}: {p.label}{symbol}{unit}, {p.range_text()}")
    return 0


def _add_command(
    commands: argparse._SubParsersAction, name: str, summary: str, manual: str = "docs/cli.md"
) -> argparse.ArgumentParser:
    """A subcommand whose one-line summary is listed by `python -m sims --help` and heads
    its own `--help`, with the manual page that tells the rest."""
    return commands.add_parser(
        name, help=summary, description=f"{summary[0].upper()}{summary[1:]}. The manual: {manual}."
    )


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m sims", __doc__)
    commands = parser.add_subparsers(
        dest="command",
        required=True,
        parser_class=CommandParser,
        title="commands",
        metavar="COMMAND",
    )
    run = _add_command(commands, "run", "one controller, a summary and optional exports")
    run.add_argument(
        "--controller",
        choices=controllers.ALL_CONTROLLERS,
        default="antsmc",
        help="the controller to run",
    )
    add_base_flags(run)
    run.add_argument(
        "--json", metavar="PATH", help="write the metrics summary as JSON (- for stdout)"
    )
    run.add_argument("--npz", metavar="PATH", help="write the time series as NPZ (- for stdout)")
    run.set_defaults(handler=_run, stdout_flags={"json": ".json", "npz": ".npz"})
    compare = _add_command(
        commands,
        "compare",
        "several controllers (the paper's three by default), metrics side by side",
    )
    add_base_flags(compare)
    compare.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        metavar="NAMES",
        help=f"comma-separated, of {', '.join(controllers.ALL_CONTROLLERS)}",
    )
    compare.add_argument(
        "--json", metavar="PATH", help="write the summaries as JSON (- for stdout)"
    )
    compare.set_defaults(handler=_compare, stdout_flags={"json": ".json"})
    bench_parser = _add_command(
        commands, "bench", "kernel speed against a NumPy baseline", "docs/performance.md"
    )
    bench.add_arguments(bench_parser)
    bench_parser.set_defaults(handler=bench.main, stdout_flags={"json": ".json"})
    figures_parser = _add_command(
        commands, "figures", "the paper's Figures 3-12 and a report", "docs/reproduction.md"
    )
    figures_cli.add_arguments(figures_parser)
    figures_parser.set_defaults(handler=figures_cli.main)
    sweep_parser = _add_command(
        commands,
        "sweep",
        "many runs: grids, random designs, Monte Carlo; a table of metrics",
        "docs/sweeps.md",
    )
    sweep_cli.add_arguments(sweep_parser)
    sweep_parser.set_defaults(handler=sweep_cli.main)
    tune_parser = _add_command(
        commands,
        "tune",
        "Pareto-optimal gains (NSGA-II), their fronts and the comparison on equal terms",
        "docs/tuning.md",
    )
    tune_cli.add_arguments(tune_parser)
    tune_parser.set_defaults(handler=tune_cli.main)
    params = _add_command(commands, "params", "list every parameter with its range")
    params.add_argument(
        "--law",
        action="append",
        default=[],
        metavar="FILE",
        help="load a user control law first (docs/laws.md)",
    )
    params.add_argument(
        "--robot", metavar="NAME|PATH", help="the defaults of this robot (docs/robots.md)"
    )
    params.set_defaults(handler=_params)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run a command line; its `--law` files load before the parser is built."""
    try:
        load_laws(law_files(argv))
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INVALID
    return run_command(make_parser(), argv)
