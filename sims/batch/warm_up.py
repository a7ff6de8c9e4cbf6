"""`python -m sims.batch.warm_up`: compile the batch kernel of every built-in controller,
or of the user laws of `--law FILE`, into numba's disk cache, one short batch each, so that
the first Monte Carlo, tuning search or `sweep --kernel batch` of a law does not wait for
its compile (8-22 s a built-in law on this 2-core machine, 15-45 s a user law set; once
per install or law set). CI runs it beside the tests, on the second core.

    python -m sims.batch.warm_up                 # the vector math, every controller
    python -m sims.batch.warm_up --math vector,libm
    python -m sims.batch.warm_up --laws antsmc,smc
    python -m sims.batch.warm_up --law examples/ismc.py   # a user law's (its law set's)
    python -m sims.batch.warm_up --robot planar2 # the n-joint kernel (every other robot)

Every robot but the PUMA560 runs on one n-joint batch kernel (`sims.batch.arm_kernel`): one
compile (30-45 s here) serves every built-in law, both maths and any robot, so `--robot NAME`
compiles it once, whatever the laws.

The dashboard runs it as a child process for a law whose kernel is not in the cache
(`compile_in_child`, with the files of the user laws it has loaded): numba's compiler holds
the GIL for much of a compile, so in the server its tabs stalled (a 27 s compile of SMC's
kernel beside a thread ticking every 10 ms: 17 stalls over 0.2 s, the longest 0.64 s, 7.6 s
in all), where loading the compiled kernel from the cache afterwards takes 0.7 s without a
stall over 0.05 s.
"""

from __future__ import annotations

import argparse
import logging
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

from sims import controllers, robots
from sims.batch.runner import MATHS, run_batch, runs_on_batch
from sims.config import SimulationConfig
from sims.laws import law_files, load_laws
from sims.parameters import ConfigError
from sims.presets import paper_case_1
from sims.warm_up import loaded_law_files

PLANTS, DURATION = 2, 0.01  # s: the compile is what takes the time
BUILT_IN_LAWS = tuple(row.name for row in controllers.TABLE if row.user_law is None)
ARM_ROBOT = "planar2"  # any robot but the PUMA560 compiles the one n-joint kernel
CHILD_TIMEOUT_S = 600.0
POLL_S = 0.2  # a wait on the child checks this often whether to stop it
_PACKAGE_ROOT = Path(__file__).resolve().parent.parent.parent

log = logging.getLogger(__name__)


def compile_in_child(
    names: Sequence[str],
    math: str = "vector",
    stop: Callable[[], bool] = lambda: False,
    *,
    robot: str = robots.DEFAULT,
) -> bool:
    """Compile the batch kernels of the laws `names` on `robot` (a built-in name: the
    PUMA560's, else the n-joint kernel) into the disk cache in a child process
    (`python -m sims.batch.warm_up`, which loads the user laws loaded here first); True if
    it did. On a failure, a timeout (CHILD_TIMEOUT_S) or `stop()` turning True the child is
    ended and the caller compiles (or gives up) itself; a failure is logged."""
    laws = [argument for path in loaded_law_files() for argument in ("--law", path)]
    command = [sys.executable, "-m", "sims.batch.warm_up", "--math", math, *laws,
               "--laws", ",".join(names)]  # fmt: skip
    if robot != robots.DEFAULT:
        command += ["--robot", robot]
    child = subprocess.Popen(command, cwd=_PACKAGE_ROOT, stdout=subprocess.DEVNULL,
                             stderr=subprocess.PIPE)  # fmt: skip
    deadline = time.monotonic() + CHILD_TIMEOUT_S
    try:
        while child.poll() is None:
            if stop() or time.monotonic() > deadline:
                return False
            time.sleep(POLL_S)
    finally:
        if child.poll() is None:
            child.kill()
        _, stderr = child.communicate()
    if child.returncode != 0:
        log.warning(
            "the batch kernels' child compile failed (exit %s): %s",
            child.returncode,
            stderr.decode(errors="replace")[-500:],
        )
    return child.returncode == 0


def warm_up(
    maths: Sequence[str] = ("vector",),
    names: Sequence[str] = BUILT_IN_LAWS,
    robot: str = robots.DEFAULT,
) -> dict[tuple[str, str], float]:
    """Run a short batch of each controller `names` on each math, on `robot` (the PUMA560:
    the paper's Case 1; another: its defaults, the laws the n-joint kernel runs, a user
    law's runs being the scalar kernel's); the seconds each took."""
    base = paper_case_1() if robot == robots.DEFAULT else SimulationConfig.for_robot(robot)
    config = base.with_values({"duration": DURATION, "window_start": 0.0})
    seconds = {}
    for math in maths:
        for name in names:
            if not runs_on_batch(config.with_values({"controller": name})):
                continue
            started = time.perf_counter()
            run_batch([config.with_values({"controller": name})] * PLANTS, math)
            seconds[(math, name)] = time.perf_counter() - started
    return seconds


def main(argv: Sequence[str] | None = None) -> int:
    """The command line; its `--law` files load before the parser is built (its help lists
    their laws)."""
    try:
        user_laws = load_laws(law_files(argv))
    except ConfigError as error:  # a LawError too
        print(f"error: {error}", file=sys.stderr)
        return 2
    parser = argparse.ArgumentParser(
        prog="python -m sims.batch.warm_up",
        description=__doc__.split("\n\n")[0],
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument(
        "--math", default="vector", help=f"comma-separated, of {', '.join(MATHS)} (default vector)"
    )
    parser.add_argument(
        "--law",
        action="append",
        default=[],
        metavar="FILE",
        help="a user law's file to load first (repeatable)",
    )
    parser.add_argument(
        "--laws",
        default=",".join(user_laws or BUILT_IN_LAWS),
        help=f"comma-separated, of {', '.join(controllers.ALL_CONTROLLERS)} "
        "(default: the laws of --law, else the built-ins)",
    )
    parser.add_argument(
        "--robot",
        default=robots.DEFAULT,
        choices=robots.NAMES,
        help=f"whose batch kernel (default {robots.DEFAULT}; any other: the n-joint one)",
    )
    args = parser.parse_args(argv)
    chosen = {}
    for flag, text, known in (
        ("math", args.math, MATHS),
        ("laws", args.laws, controllers.ALL_CONTROLLERS),
    ):
        chosen[flag] = [name.strip() for name in text.split(",") if name.strip()]
        if not chosen[flag] or any(name not in known for name in chosen[flag]):
            print(
                f"error: --{flag}: must be a comma-separated list of {', '.join(known)}, "
                f"got {text!r}",
                file=sys.stderr,
            )
            return 2
    maths, names = chosen["math"], chosen["laws"]
    kernel = "" if args.robot == robots.DEFAULT else f"{args.robot}, "
    for (math, name), seconds in warm_up(maths, names, robot=args.robot).items():
        print(f"batch kernel {name} ({kernel}{math}): {seconds:.1f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
