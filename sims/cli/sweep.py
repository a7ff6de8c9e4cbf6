"""`python -m sims sweep`: many runs from one base config, a table of their metrics.

    python -m sims sweep --preset paper_case_2 --controllers antsmc,smc,ntsmc \\
        --set mismatch.mass_error=0.2 --monte-carlo 200 --summary --out mc.parquet

Every option is checked and every config built before anything runs; a bad one exits
with code 2 and one line naming it. Ctrl-C writes the rows finished so far and exits
with 130; `--resume` then runs only the rest. The work is done by `sims.study.sweep` (imported
only when the command runs: Dask and pandas are not needed by the other commands).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sims.cli.base_flags import add_base_flags, base_config
from sims.config import ALL_CONTROLLERS
from sims.parameters import ConfigError

EXIT_INTERRUPTED = 130


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m sims sweep`."""
    add_base_flags(parser, "of the base")
    parser.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=SPEC",
        help="a grid axis: NAME=LOW:HIGH:COUNT (linspace) or NAME=V1,V2,...; "
        "several --grid form the product",
    )
    parser.add_argument(
        "--sample",
        action="append",
        default=[],
        metavar="NAME=LOW:HIGH[:log]",
        help="a range of the random design (:log for log-uniform)",
    )
    parser.add_argument("--samples", type=int, default=0, help="points of the random design")
    parser.add_argument("--design", default="sobol", help="sobol (default), lhs or uniform")
    parser.add_argument(
        "--seed",
        type=int,
        default=0,
        help="seed of the random design and of the Monte Carlo plants",
    )
    parser.add_argument(
        "--monte-carlo",
        type=int,
        default=0,
        metavar="N",
        help="N seeded plants from the mismatch, disturbance and noise "
        "settings, the same N for every controller and point",
    )
    parser.add_argument("--controllers", help=f"comma-separated, of {', '.join(ALL_CONTROLLERS)}")
    parser.add_argument("--cases", help="comma-separated, of sign, sat")
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS|FILE",
        help="run on a Dask cluster: tcp://HOST:PORT or a scheduler file "
        "(default: a local cluster on every core)",
    )
    parser.add_argument("--out", type=Path, help="write the table: FILE.parquet or FILE.csv")
    parser.add_argument(
        "--resume", action="store_true", help="skip the runs already in --out (same sweep)"
    )
    parser.add_argument(
        "--summary", action="store_true", help="print median / p95 / worst per controller and case"
    )
    parser.add_argument("--quiet", action="store_true", help="no progress line")
    parser.add_argument(
        "--kernel",
        choices=("scalar", "batch"),
        default="scalar",
        help="scalar: each row equals `sims run` bit for bit; batch: the runs of one "
        "controller and case stepped together (docs/batch.md), faster, within 1e-8 (sign "
        "switching: within a one-ulp change of the start); both any robot (a user law on "
        "another robot than the PUMA560 runs on scalar either way)",
    )
    parser.add_argument(
        "--max-runs",
        type=int,
        default=None,
        help="refuse sweeps larger than this (default 100,000)",
    )


def spec_from_args(args: argparse.Namespace):
    """The SweepSpec the options describe."""
    from sims.study import sweep

    return sweep.SweepSpec(
        base=base_config(args),
        grids=tuple(sweep.parse_grid(text) for text in args.grid),
        samples=tuple(sweep.parse_sample(text) for text in args.sample),
        n_samples=args.samples,
        design=args.design,
        seed=args.seed,
        monte_carlo=args.monte_carlo,
        controllers=(sweep.parse_names(args.controllers, ALL_CONTROLLERS, "--controllers")
                     if args.controllers else ()),
        cases=sweep.parse_names(args.cases, sweep.CASES, "--cases") if args.cases else (),
    )  # fmt: skip


def main(args: argparse.Namespace) -> int:
    """Run the sweep; 0 when it finished, 130 when interrupted, 2 on a bad option."""
    import pandas as pd

    from sims.study import engine, sweep, sweep_table

    spec = spec_from_args(args)
    configs, design = sweep.build_sweep(spec, args.max_runs or sweep.MAX_RUNS)
    if args.out is not None:
        sweep_table.table_format(args.out)
    if args.resume and args.out is None:
        raise ConfigError("--resume", "needs --out FILE, the table to resume")
    if args.scheduler and not args.scheduler.strip():
        raise ConfigError("--scheduler", "is empty")
    previous = _previous_rows(args.out, spec) if args.resume else None
    skip = set() if previous is None else set(previous["index"])

    started = time.perf_counter()
    interrupted = False
    try:
        rows = sweep.run_sweep(spec, scheduler=args.scheduler, progress=not args.quiet,
                               skip=skip, built=(configs, design),
                               kernel=args.kernel)  # fmt: skip
    except sweep.SweepInterrupted as stop:
        rows, interrupted = stop.rows, True
    except engine.EngineError as error:
        raise ConfigError("--scheduler", str(error)) from None
    elapsed = time.perf_counter() - started
    parts = [rows] if previous is None else [previous, rows]
    table = pd.concat([p for p in parts if len(p)] or [rows], ignore_index=True)
    table = table.sort_values("index", ignore_index=True)
    if args.out is not None:  # before any text: a closed stdout must not cost the table
        sweep_table.write_table(table, args.out, base=spec.base, spec=spec.to_dict())
    ran = len(table) - len(skip)
    where = args.scheduler or f"{engine.available_cores()} local workers"
    print(
        f"{ran:,} runs in {elapsed:.1f} s ({ran / elapsed if elapsed else 0:.1f} runs/s, "
        f"{where})" + (f"; {len(skip):,} already in {args.out}" if skip else "")
    )
    if interrupted:
        print(f"interrupted: {len(table):,} of {len(configs):,} runs finished", file=sys.stderr)
    if args.out is not None:
        print(f"wrote {len(table):,} rows to {args.out}")
    if (args.summary or args.out is None) and len(table):
        print(sweep_table.summary_text(table))
    return EXIT_INTERRUPTED if interrupted else 0


def _previous_rows(out: Path, spec):
    """The rows of an earlier run of the same sweep in `out`, or None if there is none."""
    from sims.study import sweep_table

    if not out.exists():
        return None
    table = sweep_table.read_table(out)
    if table.attrs["base_config"] != spec.base or table.attrs["sweep_spec"] != spec.to_dict():
        raise ConfigError("--resume", f"{out} holds a different sweep (its base config or "
                                      "axes differ); use another --out")  # fmt: skip
    return table
