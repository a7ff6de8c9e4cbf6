"""`python -m sims`: run, compare, replay, bench, figures, params.

Invalid input exits with code 2 and one line on stderr naming the parameter; a diverged
run exits with code 3 (its JSON is still written). `-` as an output PATH (`--json -`,
`run --npz -`, `replay --out -`) writes that output to stdout and the command's other
text to stderr. A reader that closes the pipe early (`| head`) ends the command quietly
with code 141, as a Unix tool killed by SIGPIPE.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import shutil
import signal
import sys
import tempfile
from collections.abc import Sequence

from app import replay
from sims.benchmarks import kernel as bench
from sims.cli import figures as figures_cli
from sims.cli import sweep as sweep_cli
from sims.cli import tune as tune_cli
from sims.cli.base_flags import add_base_flags, base_config
from sims.config import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.metric_table import comparison_rows
from sims.parameters import PARAMETERS, ConfigError
from sims.result import DIVERGED, SimulationResult
from sims.simulation import simulate, simulate_all

EXIT_INVALID, EXIT_DIVERGED = 2, 3
EXIT_BROKEN_PIPE = 128 + signal.SIGPIPE  # what a shell reports for a tool SIGPIPE killed
STDOUT = "-"  # an output PATH that means stdout


class _Parser(argparse.ArgumentParser):
    """argparse that reports a bad flag in one line, with exit code 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        raise ConfigError("arguments", message)


def _write_json(path: str, data: object) -> None:
    with open(path, "w") as handle:
        json.dump(data, handle, indent=2)
        handle.write("\n")


def _run(args: argparse.Namespace) -> int:
    result = simulate(base_config(args, {"controller": args.controller}))
    # The files first: a closed stdout must not cost them.
    if args.json:
        _write_json(args.json, result.summary_dict())
    if args.npz:
        result.save_npz(args.npz)
    print(result.summary())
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
    config = base_config(args)
    results = simulate_all(config)
    if args.json:
        _write_json(args.json, {name: r.summary_dict() for name, r in results.items()})
    window = f"window [{config.window_start:g}, {config.duration:g}] s"
    print(f"case {config.case}, dt = {config.dt:g} s, {window}")
    print(comparison_table(results))
    return EXIT_DIVERGED if any(r.status == DIVERGED for r in results.values()) else 0


def _replay(args: argparse.Namespace) -> int:
    results = replay.write_replay(base_config(args), args.out)
    size = os.path.getsize(args.out)
    where = "stdout" if args.to_stdout == "out" else args.out
    print(f"wrote {where} ({size / 1e6:.2f} MB): open it in a browser, no server needed")
    return EXIT_DIVERGED if any(r.status == DIVERGED for r in results.values()) else 0


def _params(args: argparse.Namespace) -> int:
    defaults = SimulationConfig()
    for p in PARAMETERS:
        symbol = f" ({p.symbol})" if p.symbol else ""
        unit = f" [{p.unit}]" if p.unit else ""
        print(f"{p.name} = {defaults.get(p.name)!r}: {p.label}{symbol}{unit}, {p.range_text()}")
    return 0


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="python -m sims", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    run = commands.add_parser("run", help="one controller, a summary and optional exports")
    run.add_argument("--controller", choices=CONTROLLERS, default="antsmc")
    add_base_flags(run)
    run.add_argument("--json", metavar="PATH", help="write the metrics summary as JSON "
                     "(- for stdout)")
    run.add_argument("--npz", metavar="PATH", help="write the time series as NPZ (- for stdout)")
    run.set_defaults(handler=_run, stdout_flags={"json": ".json", "npz": ".npz"})
    compare = commands.add_parser("compare", help="all three controllers, metrics side by side")
    add_base_flags(compare)
    compare.add_argument("--json", metavar="PATH", help="write the summaries as JSON "
                         "(- for stdout)")
    compare.set_defaults(handler=_compare, stdout_flags={"json": ".json"})
    replay_parser = commands.add_parser("replay", help="all three controllers as one HTML "
                                        "file: the arm, the plots, metrics and config")
    add_base_flags(replay_parser)
    replay_parser.add_argument("--out", metavar="PATH", default="replay.html",
                               help="the HTML file to write (default replay.html; - for "
                               "stdout)")
    replay_parser.set_defaults(handler=_replay, stdout_flags={"out": ".html"})
    bench_parser = commands.add_parser("bench", help="kernel speed against a NumPy baseline")
    bench.add_arguments(bench_parser)
    bench_parser.set_defaults(handler=bench.main, stdout_flags={"json": ".json"})
    figures_parser = commands.add_parser("figures", help="the paper's Figures 3-12 and a report")
    figures_cli.add_arguments(figures_parser)
    figures_parser.set_defaults(handler=figures_cli.main)
    sweep_parser = commands.add_parser("sweep", help="many runs: grids, random designs, "
                                       "Monte Carlo; a table of metrics")
    sweep_cli.add_arguments(sweep_parser)
    sweep_parser.set_defaults(handler=sweep_cli.main)
    tune_parser = commands.add_parser("tune", help="Pareto-optimal gains (NSGA-II), their "
                                      "fronts and the comparison on equal terms")
    tune_cli.add_arguments(tune_parser)
    tune_parser.set_defaults(handler=tune_cli.main)
    params = commands.add_parser("params", help="list every parameter with its range")
    params.set_defaults(handler=_params)
    return parser


def _stdout_flag(args: argparse.Namespace) -> str | None:
    """The output flag given as `-`, if any (at most one: stdout carries one output)."""
    flags = getattr(args, "stdout_flags", {})
    chosen = [name for name in flags if getattr(args, name) == STDOUT]
    if len(chosen) > 1:
        options = ", ".join(f"--{name}" for name in chosen)
        raise ConfigError(f"--{chosen[1]}", f"only one output can be - (stdout); got {options}")
    return chosen[0] if chosen else None


def _handle(args: argparse.Namespace) -> int:
    """Run the command; an output given as `-` is written to a temporary file the command
    sees as its PATH, then copied to stdout, and the command's own text goes to stderr."""
    args.to_stdout = _stdout_flag(args)
    if args.to_stdout is None:
        return args.handler(args)
    with tempfile.TemporaryDirectory(prefix="sims-stdout-") as folder:
        path = os.path.join(folder, "stdout" + args.stdout_flags[args.to_stdout])
        setattr(args, args.to_stdout, path)
        with contextlib.redirect_stdout(sys.stderr):
            code = args.handler(args)
        sys.stdout.flush()
        with open(path, "rb") as output:
            shutil.copyfileobj(output, sys.stdout.buffer)
    return code


def main(argv: Sequence[str] | None = None) -> int:
    try:
        try:
            return _handle(make_parser().parse_args(argv))
        finally:  # also after --help: flushed here, not at exit, so a closed pipe is caught
            sys.stdout.flush()
    except BrokenPipeError:
        # The reader stopped (`| head`): quiet, and nothing left to flush at exit.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
        return EXIT_BROKEN_PIPE
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INVALID
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        print(f"error: {where}{error.strerror or error}", file=sys.stderr)
        return EXIT_INVALID
