"""`python -m sims.batch.warm_up`: compile the batch kernel of every controller of the
table into numba's disk cache, one short batch each, so that the first Monte Carlo, tuning
search or `sweep --kernel batch` of a law does not wait for its compile (20-45 s a law on
this 2-core machine, once per install). CI runs it beside the tests, on the second core.

    python -m sims.batch.warm_up                 # the vector math, every controller
    python -m sims.batch.warm_up --math vector,libm
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from sims.batch.runner import MATHS, run_batch
from sims.controllers import ALL_CONTROLLERS
from sims.presets import paper_case_1

PLANTS, DURATION = 2, 0.01  # s: the compile is what takes the time


def warm_up(maths: Sequence[str] = ("vector",),
            names: Sequence[str] = ALL_CONTROLLERS) -> dict[tuple[str, str], float]:
    """Run a short batch of each controller `names` on each math; the seconds each took."""
    config = paper_case_1().with_values({"duration": DURATION, "window_start": 0.0})
    seconds = {}
    for math in maths:
        for name in names:
            started = time.perf_counter()
            run_batch([config.with_values({"controller": name})] * PLANTS, math)
            seconds[(math, name)] = time.perf_counter() - started
    return seconds


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sims.batch.warm_up",
                                     description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--math", default="vector",
                        help=f"comma-separated, of {', '.join(MATHS)} (default vector)")
    args = parser.parse_args(argv)
    maths = [m.strip() for m in args.math.split(",") if m.strip()]
    unknown = [m for m in maths if m not in MATHS]
    if unknown or not maths:
        print(f"error: --math: must be a comma-separated list of {', '.join(MATHS)}, "
              f"got {args.math!r}", file=sys.stderr)
        return 2
    for (math, name), seconds in warm_up(maths).items():
        print(f"batch kernel {name} ({math}): {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
