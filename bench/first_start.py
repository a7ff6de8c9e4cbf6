"""The first start as a user sees it: `python -m app` in a process of its own and one
headless tab (this process) connecting as soon as the server prints its address, timed
from the server's start to the tab's first results.

    python -m bench.first_start --cold --repeat 3   # fresh numba cache each time
    python -m bench.first_start --repeat 3          # the cache as it is (warm)
    python -m bench.first_start --browser           # the tab a page in headless Chromium

The tab is a viser client of this process's (`bench.tab.Tab`), or with
`--browser` a page in headless Chromium (Debian's, driven by Playwright; started before
the server, as a user's browser is open already), which also loads, parses and draws the
page: the first results are then those the page shows (its status line's run count).

A cold start gets a fresh NUMBA_CACHE_DIR for the server only (the source tree's cache is
not touched). Prints each start and the median: seconds to the first results, the
server's CPU seconds and resident memory then, and its log line about the kernel.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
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

from .load_clients import cpu_seconds, rss_bytes, served_url, stop
from .tab import Tab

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


CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
PAGE_SHOWS_RUNS = "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1"


def _first_picture_at(page, url: str, timeout_s: float) -> float:
    """Load the dashboard in `page`; the perf_counter time the page showed its first results."""
    page.goto(url.replace("ws://", "http://", 1), timeout=timeout_s * 1000)
    page.wait_for_function(PAGE_SHOWS_RUNS, timeout=timeout_s * 1000, polling="raf")
    return time.perf_counter()


def one_start(cold: bool, timeout_s: float, page=None) -> Start:
    """Start the dashboard once and time its first results in a tab (`page`: a Chromium
    page to load it in, else a viser client)."""
    env = dict(os.environ)
    if cold:
        env["NUMBA_CACHE_DIR"] = tempfile.mkdtemp(prefix="first_start_numba_")
    with tempfile.TemporaryFile("w+") as log:
        started = time.perf_counter()
        server = subprocess.Popen(
            [sys.executable, "-m", "app", "--port", "0"],
            env=env,
            cwd=ROOT,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
        )
        try:
            url = served_url(server, timeout_s)
            up = time.perf_counter() - started
            arrived = (
                asyncio.run(_first_result_at(url, timeout_s))
                if page is None
                else _first_picture_at(page, url, timeout_s)
            )
            first = arrived - started
            cpu, rss = cpu_seconds(server.pid), rss_bytes(server.pid) / 2**20
        finally:
            stop(server)
        log.seek(0)
        kernel = [
            line.split(": ", 1)[-1].strip() for line in log if re.search(r"simulation kernel", line)
        ]
    return Start(up, first, cpu, rss, " | ".join(kernel))


def main(
    cold: bool = False, repeat: int = 1, timeout_s: float = 300.0, browser: bool = False
) -> None:
    """Start the dashboard `repeat` times and time its first results.

    Args:
        cold: Give each start an empty numba cache (the first start after installing).
        repeat: Starts to time.
        timeout_s: Longest any one wait may take.
        browser: The tab a page in headless Chromium, not a viser client.
    """
    if repeat < 1:
        raise ConfigError("--repeat", f"must be >= 1, got {repeat}")
    with _chromium_page() if browser else contextlib.nullcontext() as page:
        starts = [_report(i, one_start(cold, timeout_s, page)) for i in range(repeat)]
    print(
        f"{'cold' if cold else 'warm'}{' (Chromium)' if browser else ''}: median first "
        f"results {statistics.median(s.first_result_s for s in starts):.1f} s, server CPU "
        f"{statistics.median(s.server_cpu_s for s in starts):.1f} s, RSS "
        f"{statistics.median(s.server_rss_mib for s in starts):.0f} MiB over {repeat} "
        f"start(s); load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
    )


@contextlib.contextmanager
def _chromium_page():
    """A page of a headless Chromium, closed after."""
    if not Path(CHROMIUM).exists():
        raise ConfigError("--browser", f"needs Debian's chromium at {CHROMIUM}")
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield browser.new_page(viewport={"width": 1600, "height": 1000})
        finally:
            browser.close()


def _report(index: int, start: Start) -> Start:
    """Print one start's figures; the start."""
    print(
        f"start {index + 1}: server up {start.server_up_s:.1f} s, first results "
        f"{start.first_result_s:.1f} s, server CPU {start.server_cpu_s:.1f} s, "
        f"RSS {start.server_rss_mib:.0f} MiB; {start.kernel_log}",
        flush=True,
    )
    return start


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.first_start", __doc__)
    parser.add_argument(
        "--cold",
        action="store_true",
        help="give each start an empty numba cache (the first start after installing)",
    )
    parser.add_argument(
        "--repeat", type=bounded(int, 1), default=1, metavar="N", help="starts to time"
    )
    parser.add_argument(
        "--timeout-s",
        type=bounded(float, 0, strict=True),
        default=300.0,
        metavar="SECONDS",
        help="longest any one wait may take",
    )
    parser.add_argument(
        "--browser",
        action="store_true",
        help="the tab a page in headless Chromium (/usr/bin/chromium), not a viser client",
    )
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
