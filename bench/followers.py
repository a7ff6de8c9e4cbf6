"""The lecture hall under load (`python -m bench.load_clients --followers N`): one headless
presenter on `python -m app --lecture`, N followers opened at once, and (with `--clients M`)
M tabs of their own beside them on the dashboard's own port.

For the followers it measures the time from connecting to the first picture (the frame
that brought the first result's status line), the time from each presenter change of g0
to the frame that showed its result in each follower, the frames a follower receives per
second, and the server's CPU and memory per tab. The presenter changes g0 `changes` times,
one every `every_s` seconds, each once the followers showed the one before.
"""

from __future__ import annotations

import asyncio
import dataclasses
import re
import statistics
import subprocess
import threading
import time
from collections.abc import Callable

from .tab import GAIN, Tab, drive, gain_values, stats
from .viser_client import ViserClient

LECTURE_LINE = re.compile(r"Lecture: open (http://127\.0\.0\.1:(\d+)/\?presenter=\S+)")
OWN_PORT_LINE = re.compile(r"tab of its own at port (\d+)")


@dataclasses.dataclass(frozen=True)
class LectureUrls:
    """Where a started `python -m app --lecture` serves."""

    hall_ws: str  # the hall's websocket (followers and the presenter)
    presenter_page: str  # the presenter's address, with its token
    own_ws: str  # the tabs of their own


def served_lecture(server: subprocess.Popen, timeout: float) -> LectureUrls:
    """The addresses a starting `python -m app --lecture` prints; its stdout kept drained
    after."""
    found: dict[str, str] = {}

    def read() -> None:
        for line in server.stdout:
            if match := LECTURE_LINE.search(line):
                found["page"], found["hall"] = match.group(1), match.group(2)
            if match := OWN_PORT_LINE.search(line):
                found["own"] = match.group(1)
            if len(found) == 3:
                return

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    reader.join(timeout)
    if len(found) < 3:
        raise RuntimeError(f"the server printed no lecture addresses within {timeout:g} s")
    threading.Thread(target=server.stdout.read, daemon=True).start()
    return LectureUrls(
        f"ws://127.0.0.1:{found['hall']}", found["page"], f"ws://127.0.0.1:{found['own']}"
    )


@dataclasses.dataclass
class FollowerReport:
    index: int
    first_picture_s: float | None = None
    change_latencies_s: list[float] = dataclasses.field(default_factory=list)
    frames_per_s: float | None = None
    error: str = ""


async def open_follower(url: str, index: int, timeout: float) -> tuple[Tab | None, FollowerReport]:
    """Connect a follower and wait for its first picture."""
    report = FollowerReport(index)
    started = time.perf_counter()
    try:
        tab = Tab(await ViserClient.connect(url, timeout=timeout))
        await tab.client.wait_for(lambda: tab.status is not None and tab.status.runs >= 1, timeout)
    except Exception as error:
        report.error = f"open: {type(error).__name__}: {error}"
        return None, report
    report.first_picture_s = tab.status.received_at - started
    return tab, report


async def shown_at(tab: Tab, runs: int, sent: float, timeout: float) -> float:
    """Seconds from `sent` to the frame whose status line counted `runs` runs."""
    await tab.client.wait_for(lambda: tab.status.runs >= runs, timeout)
    return tab.status.received_at - sent


async def run_lecture(
    urls: LectureUrls,
    followers: int,
    clients: int,
    *,
    changes: int,
    every_s: float,
    timeout: float,
    rss: Callable[[], int] | None = None,
) -> tuple[list[FollowerReport], list, dict]:
    """The presenter, `followers` followers and `clients` tabs of their own at once.

    Returns:
        The followers' reports, the tabs of their own's (`bench.tab.TabReport`), and
        the presenter's: its changes' latencies to its own result, and the server's
        resident memory (`rss`) once every follower showed its first picture.
    """
    presenter = Tab(
        await ViserClient.connect(urls.hall_ws, page_url=urls.presenter_page, timeout=timeout)
    )
    await presenter.client.wait_for(
        lambda: presenter.status is not None and presenter.status.runs >= 1, timeout
    )
    own = asyncio.gather(
        *(
            drive(urls.own_ws, i, changes=changes, heavy=False, timeout=timeout)
            for i in range(clients)
        )
    )
    opened = await asyncio.gather(
        *(open_follower(urls.hall_ws, i, timeout) for i in range(followers))
    )
    tabs = [(tab, report) for tab, report in opened if tab is not None]
    rss_with_followers = rss() if rss else None
    frames_before = [tab.client.frames for tab, _ in tabs]
    watched_from = time.perf_counter()
    presenter_latencies = []
    for value in gain_values(10_000, changes):
        sent = time.perf_counter()
        presenter_latencies.append(await presenter.change(GAIN, value, timeout=timeout))
        runs = presenter.status.runs
        shown = await asyncio.gather(
            *(shown_at(tab, runs, sent, timeout) for tab, _ in tabs), return_exceptions=True
        )
        for (_, report), latency in zip(tabs, shown, strict=True):
            if isinstance(latency, BaseException):
                report.error = report.error or f"change: {type(latency).__name__}"
            else:
                report.change_latencies_s.append(latency)
        await asyncio.sleep(max(0.0, every_s - (time.perf_counter() - sent)))
    watched_s = time.perf_counter() - watched_from
    for (tab, report), before in zip(tabs, frames_before, strict=True):
        report.frames_per_s = (tab.client.frames - before) / watched_s
    own_reports = await own
    for tab, _ in tabs:
        await tab.close()
    await presenter.close()
    return (
        [report for _, report in opened],
        list(own_reports),
        {
            "presenter_change_to_result": stats(presenter_latencies),
            "rss_with_followers_bytes": rss_with_followers,
        },
    )


def followers_summary(
    reports: list[FollowerReport],
    presenter: dict,
    *,
    server_cpu_s: float | None,
    tabs: int,
    rss_mib: dict,
) -> dict:
    """The followers' figures, as `--json-path` writes them under "followers";
    `rss_mib`: the server's idle and peak resident memory (MiB), `tabs`: every tab of
    the run (the server's CPU and memory are shared out over them)."""
    presenter = dict(presenter)
    with_followers = presenter.pop("rss_with_followers_bytes")
    if with_followers is not None:
        rss_mib = {**rss_mib, "with_followers": round(with_followers / 1024**2, 1)}
    frames = [r.frames_per_s for r in reports if r.frames_per_s is not None]
    return {
        "followers": len(reports),
        "failed": [f"{r.index}: {r.error}" for r in reports if r.error],
        "first_picture": stats(
            [r.first_picture_s for r in reports if r.first_picture_s is not None]
        ),
        "presenter_change_to_follower": stats([s for r in reports for s in r.change_latencies_s]),
        "changes_seen": sum(len(r.change_latencies_s) for r in reports),
        "frames_per_s": None
        if not frames
        else {"median": statistics.median(frames), "min": min(frames), "max": max(frames)},
        **presenter,
        "server_cpu_s_per_tab": None if server_cpu_s is None else server_cpu_s / max(1, tabs),
        "server_rss_mib_per_tab": None
        if rss_mib.get("with_followers") is None
        else round((rss_mib["with_followers"] - rss_mib["idle"]) / max(1, tabs), 2),
        "server_rss_mib": rss_mib,
    }


def describe(summary: dict) -> str:
    """The followers' lines of the bench's printout."""
    lines = [
        f"{summary['followers']} followers of one presenter: "
        f"{summary['changes_seen']} presenter changes seen"
    ]
    for key, title in (
        ("first_picture", "connect to first picture"),
        ("presenter_change_to_follower", "presenter change to follower"),
        ("presenter_change_to_result", "presenter change to its own result"),
    ):
        if summary.get(key):
            s = summary[key]
            lines.append(
                f"  {title}: median {s['median_s']:.2f} s, p90 {s['p90_s']:.2f} s, "
                f"worst {s['worst_s']:.2f} s (n = {s['count']})"
            )
    if summary["frames_per_s"]:
        f = summary["frames_per_s"]
        lines.append(
            f"  frames a follower receives: median {f['median']:.1f}/s "
            f"(min {f['min']:.1f}, max {f['max']:.1f})"
        )
    if summary["server_cpu_s_per_tab"] is not None:
        lines.append(
            f"  server per tab: {summary['server_cpu_s_per_tab']:.3f} s CPU, "
            f"{summary['server_rss_mib_per_tab']} MiB; RSS "
            f"{summary['server_rss_mib']}"
        )
    lines.extend(f"  failed follower {failure}" for failure in summary["failed"][:10])
    return "\n".join(lines)
