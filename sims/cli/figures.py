"""`python -m sims figures`: the counterparts of the paper's Figures 3-12, and a report.

    python -m sims figures --out figures/ --preset paper_case_1 --monte-carlo 200

Runs Case 1 and Case 2 with every controller, the paper's three and the rivals
(`sims.paper.runs`), the robustness Monte Carlo on the same plants for all of them unless
`--monte-carlo 0`, draws the figures and box plots (`sims.paper.figures`)
and writes `report.md` and `report.html` (`sims.paper.report`) and `monte_carlo.parquet`
beside them. `--sweep FILE` only draws a saved sweep table. `--robot NAME|PATH` (another
robot than the PUMA560) draws the same figures of that robot on its defaults and nothing
else: the paper's claims, its report and its Monte Carlo are the PUMA560's. Every option
is checked, and the Monte Carlo built and its cluster reached, before anything runs; a
bad one exits with code 2 and one line naming it.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import threading
from pathlib import Path
from typing import IO

from sims import robots
from sims.cli.base_flags import parse_assignments, robot_name
from sims.controllers import ALL_CONTROLLERS, CONTROLLERS, RIVALS
from sims.paper import claims, figures, report, runs
from sims.parameters import ConfigError
from sims.presets import PRESETS
from sims.result import OK

MONTE_CARLO_TABLE = "monte_carlo.parquet"
OTHER_ROBOTS = tuple(name for name in robots.NAMES if name != robots.DEFAULT)
EXIT_DIVERGED, EXIT_INVALID, EXIT_INTERRUPTED = 1, 2, 130


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of `python -m sims figures`."""
    parser.add_argument(
        "--out",
        required=True,
        type=Path,
        help="directory for the images, report.md and report.html",
    )
    parser.add_argument(
        "--dt", type=float, default=None, help="integration step in s (default: the preset's, 1e-3)"
    )
    parser.add_argument(
        "--duration",
        type=float,
        default=None,
        help="horizon in s (default: the preset's, 20); must exceed the metric window start, 5 s",
    )
    parser.add_argument(
        "--preset",
        default=runs.DEFAULT_PRESET,
        choices=tuple(PRESETS),
        help="either preset of a pair; its Case 1 / Case 2 partner is used "
        "for the other case (paper_case_1 <-> paper_case_2, "
        "paper_case_1_as_printed <-> paper_case_2_as_printed)",
    )
    parser.add_argument(
        "--robot",
        metavar="NAME|PATH",
        help=f"draw the figures of another robot, {', '.join(OTHER_ROBOTS)} or a "
        f".urdf/.toml file, on its defaults (default {robots.DEFAULT}: the paper's arm, "
        "with the claims, report and Monte Carlo)",
    )
    parser.add_argument(
        "--formats",
        default="png,svg",
        help=f"comma-separated image formats, of {', '.join(figures.FORMATS)}",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="set a parameter of both cases by dotted name, e.g. "
        "antsmc.g0=20 (list: python -m sims params)",
    )
    parser.add_argument(
        "--monte-carlo",
        type=int,
        default=runs.DEFAULT_PLANTS,
        metavar="N",
        help="plants of the robustness Monte Carlo, the same N for every "
        f"controller and both cases (default {runs.DEFAULT_PLANTS}; 0 "
        "skips it); they spread over ±20 %% link mass and inertia and a "
        "payload of up to 5 kg unless --set gives mismatch.mass_error, "
        "mismatch.inertia_error or mismatch.payload",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of the Monte Carlo plants (default 0)"
    )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS|FILE",
        help="run the Monte Carlo on a Dask cluster: tcp://HOST:PORT or a "
        "scheduler file (default: a local cluster on every core)",
    )
    parser.add_argument(
        "--sweep",
        type=Path,
        metavar="FILE",
        help="only draw a saved table of python -m sims sweep (.parquet or "
        ".csv): heat maps of a two-parameter grid, or box plots of a "
        "Monte Carlo; runs nothing, ignores the other run options",
    )


def main(args: argparse.Namespace) -> int:
    """Run both cases and the Monte Carlo, write the figures and the report (or, with
    `--sweep`, only draw a saved table). Returns the exit status: 0 when every nominal run
    completed, 1 when one diverged (the files are still written), 2 on bad options, 130
    when interrupted during the Monte Carlo (nothing written)."""
    try:
        formats = parse_formats(args.formats)
        if getattr(args, "sweep", None) is not None:
            paths = figures.sweep_figures(args.sweep, Path(args.out), formats)
            print(f"wrote {len(paths)} images to {args.out}")
            return 0
        settings = parse_settings(getattr(args, "set", None) or [])
        robot = robot_name(args.robot) if getattr(args, "robot", None) else robots.DEFAULT
        if robot != robots.DEFAULT:
            settings = {"robot": robot, **settings}  # the robot first: its defaults, then --set
        configs = runs.case_configs(args.preset, dt=args.dt, duration=args.duration,
                                    values=settings)  # fmt: skip
        plan = None if robot != robots.DEFAULT else _monte_carlo_plan(args, settings)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return EXIT_INVALID
    if robot != robots.DEFAULT:
        return robot_figures(args, configs, formats)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    pair = runs.preset_pair(args.preset)

    # At the default settings the ten runs take about two seconds, the drawing ten, and the
    # Monte Carlo's 2,000 runs a minute or two on two cores.
    shares = (0.1, 0.5) if plan is not None else (0.15, 0.0)
    bar = ProgressBar()
    bar.update(0.0, "running simulations")
    paper_share = shares[0] * len(CONTROLLERS) / len(ALL_CONTROLLERS)
    results = runs.run_cases(configs, lambda f: bar.update(paper_share * f,
                                                           "running simulations"))  # fmt: skip
    rivals = runs.run_cases(
        configs, lambda f: bar.update(paper_share + (shares[0] - paper_share) * f,
                                      "running simulations"),
        controllers=RIVALS)  # fmt: skip
    table = summary = None
    if plan is not None:
        from sims.paper import robustness
        from sims.study import sweep

        label = f"Monte Carlo ({plan.runs:,} runs)"
        bar.update(shares[0], label)
        try:
            table = runs.run_monte_carlo(
                plan, scheduler=getattr(args, "scheduler", None),
                on_progress=lambda done, total: bar.update(
                    shares[0] + shares[1] * done / total, label))  # fmt: skip
        except sweep.SweepInterrupted:
            bar.close()
            print("interrupted during the Monte Carlo; nothing written", file=sys.stderr)
            return EXIT_INTERRUPTED
        summary = robustness.summarise(table, plan.spec)
        paper_table = table[table["controller"].isin(CONTROLLERS)]
    drawn = shares[0] + shares[1]
    paths = figures.write_figures(results, out, formats=formats, presets=pair,
                                  progress=lambda f: bar.update(drawn + 0.8 * (1 - drawn) * f,
                                                                "drawing figures"))  # fmt: skip
    shown = next((f for f in ("png", "svg") if f in formats), None)
    images = (
        [] if shown is None else [(f"{spec.stem}.{shown}", spec.title) for spec in figures.FIGURES]
    )
    robustness_images = []
    if table is not None:
        bar.update(drawn + 0.8 * (1 - drawn), "drawing the Monte Carlo")
        from sims.study import sweep_table

        footnote = (figures.settings_text(configs["sign"], pair["sign"])
                    + f"\n{summary.plants} plants: " + summary.spread)  # fmt: skip
        paths += figures.write_robustness_figures(paper_table, out, formats=formats,
                                                  nominal=results,
                                                  footnote=footnote)  # fmt: skip
        sweep_table.write_table(table, out / MONTE_CARLO_TABLE, base=plan.spec.base,
                                spec=plan.spec.to_dict())  # fmt: skip
        if shown is not None:
            robustness_images = [(f"{figures.robustness_stem(metric)}.{shown}",
                                  figures.robustness_title(metric, summary.plants))
                                 for metric in figures.ROBUSTNESS_METRICS]  # fmt: skip
    bar.update(0.98, "writing the report")
    written = report.write_report(out, results, images, presets=pair,
                                  command=_command_line(args), robustness=summary,
                                  robustness_images=robustness_images,
                                  rivals=rivals)  # fmt: skip
    bar.update(1.0, "done")
    bar.close()

    outcomes = claims.evaluate_claims(results)
    reproduced = sum(outcome.reproduced for outcome in outcomes)
    extra = f" and {MONTE_CARLO_TABLE}" if table is not None else ""
    print(f"wrote {len(paths)} images{extra} and {', '.join(p.name for p in written)} to {out}")
    print(
        f"{reproduced} of {len(outcomes)} claims reproduced on the nominal plant; see {written[0]}"
    )
    if summary is not None:
        print(
            f"over the Monte Carlo ({summary.plants} plants): {summary.reproduced} of "
            f"{len(summary.outcomes)} ranking claims hold on every plant"
        )
    both = {case: {**results[case], **rivals[case]} for case in results}
    compared = [o for o in claims.evaluate_comparisons(both) if o.holds is not None]
    beyond = (f"beyond the paper: {sum(bool(o.holds) for o in compared)} of {len(compared)} "
              "comparisons with the rivals hold on the nominal plant")  # fmt: skip
    if summary is not None:
        over = [o for o in summary.comparisons if o.holds is not None]
        beyond += f", {sum(bool(o.holds) for o in over)} of {len(over)} on every plant"
    print(beyond)
    failed = [
        f"{case}/{name}: {r.status_text()}"
        for case, case_runs in both.items()
        for name, r in case_runs.items()
        if r.status != OK
    ]
    if failed:
        print("runs that did not complete: " + "; ".join(failed), file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def robot_figures(args: argparse.Namespace, configs: dict, formats: tuple[str, ...]) -> int:
    """The figures of another robot than the PUMA560 (`configs`: its Case 1 and Case 2),
    and nothing else. Returns 0, or 1 when a run diverged (the figures are still drawn)."""
    model = configs["sign"].robot_model
    paper_arm = robots.get(robots.DEFAULT).title
    print(f"the paper's claims are for the {paper_arm}: drawing the figures of {model.title} "
          f"({model.name}) only, no claims checked, no report, no Monte Carlo")  # fmt: skip
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    bar = ProgressBar()
    bar.update(0.0, "running simulations")
    results = runs.run_cases(configs, lambda f: bar.update(0.2 * f, "running simulations"))
    paths = figures.write_figures(results, out, formats=formats,
                                  presets=runs.preset_pair(args.preset),
                                  progress=lambda f: bar.update(0.2 + 0.8 * f,
                                                                "drawing figures"))  # fmt: skip
    bar.update(1.0, "done")
    bar.close()
    print(f"wrote {len(paths)} images to {out}")
    failed = [f"{case}/{name}: {r.status_text()}" for case, case_runs in results.items()
              for name, r in case_runs.items() if r.status != OK]  # fmt: skip
    if failed:
        print("runs that did not complete: " + "; ".join(failed), file=sys.stderr)
        return EXIT_DIVERGED
    return 0


def _monte_carlo_plan(args: argparse.Namespace, settings: dict) -> runs.MonteCarloPlan | None:
    """The Monte Carlo, checked and built before anything runs; None for `--monte-carlo
    0`. The local cluster (or the --scheduler one) is reached here too, so an unreachable
    one is a bad option."""
    plants = getattr(args, "monte_carlo", 0)
    if plants == 0:
        return None
    if plants < 0:
        raise ConfigError("--monte-carlo", f"must be 0 (skip) or at least 1 plant, got {plants}")
    seed = getattr(args, "seed", 0)
    from sims.study import engine, sweep

    if not 0 <= seed <= sweep.SEED_HIGH:
        raise ConfigError("--seed", f"must be in [0, {sweep.SEED_HIGH}], got {seed}")
    plan = runs.monte_carlo_plan(args.preset, plants, seed, dt=args.dt, duration=args.duration,
                                 values=settings, controllers=ALL_CONTROLLERS)  # fmt: skip
    try:
        engine.get_client(scheduler=getattr(args, "scheduler", None))
    except engine.EngineError as error:
        raise ConfigError("--scheduler", str(error)) from None
    return plan


def parse_formats(text: str) -> tuple[str, ...]:
    """ "png,svg" -> ("png", "svg"); unknown formats raise ConfigError."""
    formats = tuple(dict.fromkeys(part.strip().lower() for part in text.split(",") if part.strip()))
    unknown = [f for f in formats if f not in figures.FORMATS]
    if not formats or unknown:
        raise ConfigError(
            "formats",
            f"must be a comma-separated list of {', '.join(figures.FORMATS)}, got {text!r}",
        )
    return formats


def parse_settings(items: list[str]) -> dict:
    """["antsmc.g0=20"] -> {"antsmc.g0": 20.0}. The case and the controller are what the
    command varies, and the robot has its flag, so they cannot be set."""
    message = (
        "is chosen by the figures command (both cases, all controllers); use "
        "--preset for the pair of presets"
    )
    reserved = {"case": message, "controller": message, "robot": "is chosen with --robot"}
    return parse_assignments(items, reserved=reserved)


def _command_line(args: argparse.Namespace) -> str:
    parts = ["python", "-m", "sims", "figures", "--out", str(args.out), "--preset", args.preset]
    if args.dt is not None:
        parts += ["--dt", f"{args.dt:g}"]
    if args.duration is not None:
        parts += ["--duration", f"{args.duration:g}"]
    parts += ["--formats", args.formats]
    for item in getattr(args, "set", None) or []:
        parts += ["--set", item]
    parts += ["--monte-carlo", str(getattr(args, "monte_carlo", 0))]
    if getattr(args, "monte_carlo", 0) and getattr(args, "seed", 0):
        parts += ["--seed", str(args.seed)]
    return shlex.join(parts)


class ProgressBar:
    """A one-line text bar on a terminal stream, e.g.
    `figures [##########..........]  50%  Case 2: running`.

    Safe to update from the simulation worker threads. On a stream that is not a
    terminal it prints one line per stage instead of redrawing.
    """

    def __init__(self, stream: IO[str] | None = None, *, width: int = 30, prefix: str = "figures"):
        self._stream = sys.stderr if stream is None else stream
        self._width = width
        self._prefix = prefix
        self._lock = threading.Lock()
        self._shown: tuple[int, str] | None = None
        self._interactive = bool(getattr(self._stream, "isatty", lambda: False)())

    def update(self, fraction: float, label: str) -> None:
        fraction = min(1.0, max(0.0, fraction))
        percent = int(100 * fraction)
        with self._lock:
            if self._interactive:
                if self._shown == (percent, label):
                    return
                filled = round(self._width * fraction)
                bar = "#" * filled + "." * (self._width - filled)
                self._stream.write(f"\r{self._prefix} [{bar}] {percent:3d}%  {label:<32}")
            else:
                if self._shown is not None and self._shown[1] == label:
                    return
                self._stream.write(f"{self._prefix} {percent:3d}%  {label}\n")
            self._stream.flush()
            self._shown = (percent, label)

    def close(self) -> None:
        with self._lock:
            if self._interactive and self._shown is not None:
                self._stream.write("\n")
                self._stream.flush()
            self._shown = None
