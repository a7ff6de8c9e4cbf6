"""The first start as a user sees it: `python -m app` in a process of its own and one
headless tab (this process) connecting as soon as the server prints its address, timed
from the server's start to the tab's first results.

    python -m bench.first_start --cold --repeat 3   # fresh numba cache each time
    python -m bench.first_start --repeat 3          # the cache as it is (warm)

A cold start gets a fresh NUMBA_CACHE_DIR for the server only (the source tree's cache is
not touched). Prints each start and the median: seconds to the first results, the
server's CPU seconds and resident memory then, and its log line about the kernel.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from sims.cli.command import bounded, calling, manual_parser, run_command
from sims.parameters import ConfigError

from .load_clients import Tab, cpu_seconds, rss_bytes, served_url, stop

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Start:
    server_up_s: float  # the server printed its address
    first_result_s: float  # the tab showed its first results, from the server's start
    server_cpu_s: float
    server_rss_mib: float
    kernel_log: str


async def _first_result_at(url: str, timeout_s: float) -> float:
    """Open a tab; the perf_counter time its first results arrived."""
    tab = await Tab.open(url, timeout=timeout_s)
    arrived = tab.status.received_at
    await tab.close()
    return arrived


def one_start(cold: bool, timeout_s: float) -> Start:
    env = dict(os.environ)
    if cold:
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="first_start_numba_")
    with tempfile.TemporaryFile("w+") as log:
        started = time.perf_counter()
        server = subprocess.Popen([sys.executable, "-m", "app", "--port", "0"], env=env,
                                  cwd=ROOT, stdout=subprocess.PIPE, stderr=log, text=True)
        try:
            url = served_url(server, timeout_s)
            up = time.perf_counter() - started
            first = asyncio.run(_first_result_at(url, timeout_s)) - started
            cpu, rss = cpu_seconds(server.pid), rss_bytes(server.pid) / 2**20
        finally:
            stop(server)
        log.seek(0)
        kernel = [line.split(": ", 1)[-1].strip() for line in log
                  if re.search(r"simulation kernel", line)]
    return Start(up, first, cpu, rss, " | ".join(kernel))


def main(cold: bool = False, repeat: int = 1, timeout_s: float = 300.0) -> None:
    """Start the dashboard `repeat` times and time its first results.

    Args:
        cold: Give each start an empty numba cache (the first start after installing).
        repeat: Starts to time.
        timeout_s: Longest any one wait may take.
    """
    if repeat < 1:
        raise ConfigError("--repeat", f"must be >= 1, got {repeat}")
    starts = []
    for i in range(repeat):
        start = one_start(cold, timeout_s)
        starts.append(start)
        print(f"start {i + 1}: server up {start.server_up_s:.1f} s, first results "
              f"{start.first_result_s:.1f} s, server CPU {start.server_cpu_s:.1f} s, "
              f"RSS {start.server_rss_mib:.0f} MiB; {start.kernel_log}", flush=True)
    print(f"{'cold' if cold else 'warm'}: median first results "
          f"{statistics.median(s.first_result_s for s in starts):.1f} s, server CPU "
          f"{statistics.median(s.server_cpu_s for s in starts):.1f} s, RSS "
          f"{statistics.median(s.server_rss_mib for s in starts):.0f} MiB over {repeat} "
          f"start(s); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.first_start", __doc__)
    parser.add_argument("--cold", action="store_true",
                        help="give each start an empty numba cache (the first start after "
                        "installing)")
    parser.add_argument("--repeat", type=bounded(int, 1), default=1, metavar="N",
                        help="starts to time")
    parser.add_argument("--timeout-s", type=bounded(float, 0, strict=True), default=300.0,
                        metavar="SECONDS", help="longest any one wait may take")
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
