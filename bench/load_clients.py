"""Many tabs at once, without browsers: N headless websocket clients on loopback, each
waiting for its first results, then changing g₀ a few times and timing each change to
its finished result (the moment the tab's status line counts one more run).

    python -m bench.load_clients --clients 50            # serves `python -m app` itself
    python -m bench.load_clients --clients 10 --heavy 2  # two tabs run 400,000-step horizons
    python -m bench.load_clients --url ws://127.0.0.1:8080 --clients 5
    python -m bench.load_clients --clients 0 --followers 200   # a lecture (bench.followers)
    python -m bench.load_clients --clients 20 --followers 180  # and tabs of their own

Prints the median, 90th percentile and worst change-to-result latency (for the tabs with
small settings and, with `--heavy`, for the heavy ones), the time from connecting to the
first results, and the server's resident memory (idle, peak, after the tabs closed);
`--json-path PATH` writes the same figures. It talks to 127.0.0.1 only and stops by itself:
every wait has a timeout, and a server it started is stopped (SIGINT, by its pid).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import dataclasses
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from sims.cli.command import bounded, calling, manual_parser, run_command
from sims.parameters import ConfigError

from .tab import TabReport, drive, stats


@dataclasses.dataclass
class LoadReport:
    clients: int
    changes: int
    tabs: list[TabReport]
    wall_s: float
    rss_idle_bytes: int | None = None
    rss_peak_bytes: int | None = None
    rss_after_bytes: int | None = None
    server_cpu_s: float | None = None  # CPU time the server used during the run
    clients_cpu_s: float | None = None  # and these headless clients, on the same cores

    def latencies(self, heavy: bool) -> list[float]:
        return [s for tab in self.tabs if tab.heavy == heavy for s in tab.latencies_s]

    def summary(self) -> dict:
        mib = 1024 * 1024
        return {
            "clients": self.clients,
            "changes_per_client": self.changes,
            "results": sum(len(t.latencies_s) for t in self.tabs),
            "expected_results": self.clients * self.changes,
            "failed_tabs": [f"{t.index}: {t.error}" for t in self.tabs if t.error],
            "wall_s": self.wall_s,
            "first_result": stats(
                [t.first_result_s for t in self.tabs if t.first_result_s is not None]
            ),
            "change_to_result_small": stats(self.latencies(False)),
            "change_to_result_heavy": stats(self.latencies(True)),
            "server_rss_mib": {
                name: None if value is None else round(value / mib, 1)
                for name, value in (
                    ("idle", self.rss_idle_bytes),
                    ("peak", self.rss_peak_bytes),
                    ("after", self.rss_after_bytes),
                )
            },
            "server_cpu_s": self.server_cpu_s,
            "clients_cpu_s": self.clients_cpu_s,
        }

    def describe(self) -> str:
        s = self.summary()
        lines = [
            f"{s['clients']} tabs x {s['changes_per_client']} g0 changes: "
            f"{s['results']}/{s['expected_results']} results in {s['wall_s']:.1f} s"
        ]
        for key, title in (
            ("first_result", "connect to first result"),
            ("change_to_result_small", "change to result (small settings)"),
            ("change_to_result_heavy", "change to result (heavy settings)"),
        ):
            if s[key]:
                lines.append(
                    f"  {title}: median {s[key]['median_s']:.2f} s, p90 "
                    f"{s[key]['p90_s']:.2f} s, worst {s[key]['worst_s']:.2f} s "
                    f"(n = {s[key]['count']})"
                )
        rss = s["server_rss_mib"]
        if rss["peak"] is not None:
            lines.append(
                f"  server RSS: idle {rss['idle']} MiB, peak {rss['peak']} MiB, "
                f"after {rss['after']} MiB"
            )
        if s["server_cpu_s"] is not None:
            lines.append(
                f"  CPU time: server {s['server_cpu_s']:.1f} s, these clients "
                f"{s['clients_cpu_s']:.1f} s, over {s['wall_s']:.1f} s on "
                f"{os.cpu_count()} cores"
            )
        lines.extend(f"  failed tab {failure}" for failure in s["failed_tabs"])
        return "\n".join(lines)


async def run_load(
    url: str,
    clients: int,
    *,
    changes: int = 3,
    heavy: int = 0,
    timeout: float = 300.0,
    rss: Callable[[], int] | None = None,
    sample_s: float = 0.05,
) -> LoadReport:
    """Open `clients` tabs at once (the first `heavy` of them with heavy settings) and
    drive them to the end. `rss` reads the server's resident memory; it is sampled every
    `sample_s` while the tabs run (the peak) and once before and after."""
    peak = idle = rss() if rss else None
    done = asyncio.Event()

    async def sample() -> None:
        nonlocal peak
        while not done.is_set():
            peak = max(peak, rss())
            with contextlib.suppress(asyncio.TimeoutError):
                await asyncio.wait_for(done.wait(), sample_s)

    sampler = asyncio.create_task(sample()) if rss else None
    started = time.perf_counter()
    tabs = await asyncio.gather(
        *(drive(url, i, changes=changes, heavy=i < heavy, timeout=timeout) for i in range(clients))
    )
    wall = time.perf_counter() - started
    done.set()
    if sampler is not None:
        await sampler
    return LoadReport(clients, changes, list(tabs), wall, idle, peak, rss() if rss else None)


def cpu_seconds(pid: int | str = "self") -> float:
    """User plus system CPU time of a process so far, from /proc."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def rss_bytes(pid: int | str = "self", field: str = "VmRSS") -> int:
    """Resident memory of a process (`VmHWM` for its peak), from /proc."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1]) * 1024
    raise LookupError(field)


@contextlib.contextmanager
def serve(
    *,
    max_sessions: int,
    sim_threads: int | None,
    autoplay: bool,
    timeout: float = 180.0,
    lecture: bool = False,
) -> Iterator[tuple[object, int]]:
    """Run `python -m app` on a free loopback port; yield its websocket URL (with
    `lecture`, its `bench.followers.LectureUrls`) and pid."""
    command = [
        sys.executable,
        "-m",
        "app",
        "--host",
        "127.0.0.1",
        "--port",
        "0",
        "--max-sessions",
        str(max_sessions),
        "--autoplay" if autoplay else "--no-autoplay",
    ] + (["--lecture"] * lecture)
    if sim_threads:
        command += ["--sim-threads", str(sim_threads)]
    log_path = Path(tempfile.gettempdir()) / f"load_clients_server_{os.getpid()}.log"
    with open(log_path, "w") as log:
        server = subprocess.Popen(
            command,
            stdout=subprocess.PIPE,
            stderr=log,
            text=True,
            cwd=Path(__file__).resolve().parent.parent,
        )
        try:
            if lecture:
                from .followers import served_lecture

                yield served_lecture(server, timeout), server.pid
            else:
                yield served_url(server, timeout), server.pid
        finally:
            stop(server)
            print(f"server log: {log_path}", file=sys.stderr)


def served_url(server: subprocess.Popen, timeout: float) -> str:
    """The websocket URL a starting `python -m app` prints; its stdout kept drained after."""
    url = _wait_for_url(server, timeout)
    threading.Thread(target=server.stdout.read, daemon=True).start()
    return url


def stop(server: subprocess.Popen) -> None:
    """Ctrl-C the server as a user would; kill it if it has not ended 30 s later."""
    server.send_signal(signal.SIGINT)
    try:
        server.wait(30)
    except subprocess.TimeoutExpired:
        server.kill()
        server.wait()


def _wait_for_url(server: subprocess.Popen, timeout: float) -> str:
    found: list[str] = []

    def read() -> None:
        for line in server.stdout:
            match = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
            if match:
                found.append(match.group(0))
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    if not found:
        raise RuntimeError(f"the server printed no websocket URL within {timeout:g} s")
    return found[0]


def main(
    clients: int = 50,
    changes: int = 3,
    heavy: int = 0,
    url: str | None = None,
    sim_threads: int | None = None,
    autoplay: bool = True,
    timeout: float = 600.0,
    json_path: Path | None = None,
    followers: int = 0,
    every: float = 3.0,
) -> None:
    """Drive `clients` concurrent tabs and print the latencies and the server's memory.

    Args:
        clients: Tabs opened at once.
        changes: g0 changes per tab, each waited for before the next.
        heavy: How many of the tabs first set a 200 s horizon at dt = 0.5 ms.
        url: A running dashboard's websocket (ws://127.0.0.1:PORT); default: start one.
        sim_threads: Simulation threads of the server it starts (default: the app's).
        autoplay: Let the tabs it serves animate the arm, as browser tabs do.
        timeout: Seconds any one wait may take.
        json_path: Also write the figures here.
        followers: Tabs following a presenter (`python -m app --lecture`,
            `bench.followers`); the `clients` tabs are then tabs of their own beside them.
        every: Seconds between the presenter's g0 changes (with `followers`).
    """
    if followers:
        if url is not None:
            raise ConfigError("--url", "a lecture is served by the bench itself (--followers)")
        return lecture_main(
            followers,
            clients,
            changes=changes,
            sim_threads=sim_threads,
            every_s=every,
            timeout=timeout,
            json_path=json_path,
        )
    if clients < 1:
        raise ConfigError("--clients", "must be >= 1 without --followers, got 0")
    if url is not None and not re.match(r"wss?://(127\.0\.0\.1|localhost)[:/]", url):
        raise ConfigError("--url", f"only loopback servers: ws://127.0.0.1:PORT, got {url}")
    with contextlib.ExitStack() as stack:
        pid = None
        if url is None:
            url, pid = stack.enter_context(
                serve(max_sessions=clients, sim_threads=sim_threads, autoplay=autoplay)
            )
            # One tab first: the kernel is loaded (or compiled, on a very first start).
            asyncio.run(run_load(url, 1, changes=0, timeout=timeout))
        cpu_before = (cpu_seconds(pid), cpu_seconds()) if pid else None
        report = asyncio.run(
            run_load(
                url,
                clients,
                changes=changes,
                heavy=heavy,
                timeout=timeout,
                rss=(lambda: rss_bytes(pid)) if pid else None,
            )
        )
        if cpu_before is not None:
            report.server_cpu_s = cpu_seconds(pid) - cpu_before[0]
            report.clients_cpu_s = cpu_seconds() - cpu_before[1]
        if pid is not None:
            # The last disconnects close their sessions; the server frees them a second
            # after the last one (app.server: RECLAIM_DELAY_S).
            time.sleep(3.0)
            report.rss_after_bytes = rss_bytes(pid)
            peak = rss_bytes(pid, "VmHWM")  # the kernel's own peak, between samples too
            report.rss_peak_bytes = max(report.rss_peak_bytes, peak)
    print(report.describe())
    if json_path is not None:
        json_path.write_text(json.dumps(report.summary(), indent=2))


def lecture_main(
    followers: int,
    clients: int,
    *,
    changes: int,
    sim_threads: int | None,
    every_s: float,
    timeout: float,
    json_path: Path | None,
) -> None:
    """`main` with `--followers`: a lecture of `followers` followers and `clients` tabs
    of their own, on a server started here."""
    from .followers import describe, followers_summary, run_lecture

    with serve(
        max_sessions=max(1, clients), sim_threads=sim_threads, autoplay=True, lecture=True
    ) as (urls, pid):
        idle = rss_bytes(pid)
        cpu_before = cpu_seconds(pid), cpu_seconds()
        started = time.perf_counter()
        reports, own, presenter = asyncio.run(
            run_lecture(
                urls,
                followers,
                clients,
                changes=max(1, changes),
                every_s=every_s,
                timeout=timeout,
                rss=lambda: rss_bytes(pid),
            )
        )
        wall = time.perf_counter() - started
        server_cpu, clients_cpu = cpu_seconds(pid) - cpu_before[0], cpu_seconds() - cpu_before[1]
        peak = rss_bytes(pid, "VmHWM")
    load = LoadReport(
        clients, max(1, changes), own, wall, idle, peak, None, server_cpu, clients_cpu
    )
    summary = load.summary()
    mib = 1024 * 1024
    summary["followers"] = followers_summary(
        reports,
        presenter,
        server_cpu_s=server_cpu,
        tabs=followers + clients + 1,
        rss_mib={"idle": round(idle / mib, 1), "peak": round(peak / mib, 1)},
    )
    if clients:
        print(load.describe())
    print(describe(summary["followers"]))
    print(
        f"  CPU time: server {server_cpu:.1f} s, these clients {clients_cpu:.1f} s, over "
        f"{wall:.1f} s on {os.cpu_count()} cores"
    )
    if json_path is not None:
        json_path.write_text(json.dumps(summary, indent=2))


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.load_clients", __doc__)
    add = parser.add_argument
    add(
        "--clients",
        type=bounded(int, 0),
        default=50,
        metavar="N",
        help="tabs opened at once "
        "(with --followers: tabs of their own beside the lecture; 0: none)",
    )
    add(
        "--followers",
        type=bounded(int, 0),
        default=0,
        metavar="N",
        help="tabs following a presenter who changes g0 every few seconds "
        "(python -m app --lecture)",
    )
    add(
        "--every",
        type=bounded(float, 0),
        default=3.0,
        metavar="SECONDS",
        help="seconds between the presenter's g0 changes (with --followers)",
    )
    add(
        "--changes",
        type=bounded(int, 0),
        default=3,
        metavar="N",
        help="g0 changes per tab, each waited for before the next",
    )
    add(
        "--heavy",
        type=bounded(int, 0),
        default=0,
        metavar="N",
        help="how many of the tabs first set a 200 s horizon at dt = 0.5 ms",
    )
    add(
        "--url",
        metavar="WS_URL",
        help="a running dashboard's websocket (ws://127.0.0.1:PORT; default: start one)",
    )
    add(
        "--sim-threads",
        type=bounded(int, 1),
        metavar="N",
        help="simulation threads of the server it starts (default: the app's)",
    )
    add(
        "--autoplay",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="let the tabs it serves animate the arm, as browser tabs do",
    )
    add(
        "--timeout",
        type=bounded(float, 0, strict=True),
        default=600.0,
        metavar="SECONDS",
        help="longest any one wait may take",
    )
    add("--json-path", type=Path, metavar="PATH", help="also write the figures here as JSON")
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
