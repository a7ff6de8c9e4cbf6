"""`python -m app.replay`: one self-contained HTML file of a comparison to hand out.

    python -m app.replay --out run.html                       # the default config
    python -m app.replay --config tuned.json --out run.html   # a config JSON, then the flags
    python -m app.replay --preset paper_case_2 --out -        # the page to stdout

The chosen controllers (`--controllers`, default the paper's three; `--law FILE` adds a
user law, docs/laws.md) run on the config the base flags describe (those of `python -m
sims run`); the page opens offline from disk, no server needed (`app.sharing.replay_page`:
the arm's animation, the plots, the metrics and the config). A diverged run exits with
code 3 (the page is still written); bad input with code 2 and one line.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence
from pathlib import Path

from app.sharing.replay_page import replay_html
from sims import controllers
from sims.cli.base_flags import add_base_flags, base_config
from sims.cli.command import EXIT_DIVERGED, manual_parser, run_command
from sims.config import SimulationConfig
from sims.controllers import CONTROLLERS
from sims.laws import law_files, load_laws
from sims.parameters import ConfigError
from sims.result import DIVERGED, SimulationResult
from sims.simulation import simulate_all


def write_replay(
    config: SimulationConfig, path: str | Path, names: tuple[str, ...] = CONTROLLERS
) -> dict[str, SimulationResult]:
    """Run the controllers `names` on `config` and write their replay page to `path`.

    Returns:
        The runs, by controller name.
    """
    results = simulate_all(config, names)
    Path(path).write_text(replay_html(results), encoding="utf-8")
    return results


def _write(args: argparse.Namespace) -> int:
    from sims.study.sweep import parse_names  # the sweep's parser, loaded when needed

    names = parse_names(args.controllers, controllers.ALL_CONTROLLERS, "--controllers")
    results = write_replay(base_config(args), args.out, names)
    size = os.path.getsize(args.out)
    where = "stdout" if args.to_stdout == "out" else args.out
    print(f"wrote {where} ({size / 1e6:.2f} MB): open it in a browser, no server needed")
    return EXIT_DIVERGED if any(r.status == DIVERGED for r in results.values()) else 0


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m app.replay", __doc__)
    add_base_flags(parser)
    parser.add_argument(
        "--controllers",
        default=",".join(CONTROLLERS),
        metavar="NAMES",
        help=f"comma-separated, of {', '.join(controllers.ALL_CONTROLLERS)}",
    )
    parser.add_argument(
        "--out", metavar="PATH", default="replay.html", help="the HTML file to write (- for stdout)"
    )
    parser.set_defaults(handler=_write, stdout_flags={"out": ".html"})
    return parser


def cli(argv: Sequence[str] | None = None) -> int:
    """`python -m app.replay` with `argv`; its exit code."""
    try:
        load_laws(law_files(argv))  # before the parser, whose choices name the laws
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    return run_command(make_parser(), argv)


if __name__ == "__main__":
    sys.exit(cli())
