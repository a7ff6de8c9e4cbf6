"""A user at the dashboard for minutes, in its default state: the arm playing, the 3D
canvas visible, in headless Chromium.

    python -m bench.soak --minutes 5              # serves the dashboard itself
    python -m bench.soak --minutes 1 --json-path soak.json

Over and over: type a new g₀ into its box and press Enter; now and then click Pause or
Play, and switch the plot view. Every typed value must win: the server's settings take it
and the page shows the run made with it. Timed, as the user sees them:
- typed value -> its run shown: from Enter to the first animation frame in which the
  page's status line counts the run made with the value;
- view switch: from the click to the first frame whose first chart has the new title;
- play / pause: from the click to the button showing the new label.
Each figure is reported for the actions started while the arm played (the default
state, which the soak returns to every few steps) and for those started while paused.
The server logs, per tab, every widget update it receives and every websocket frame it
sends (count and bytes), so a tab that stops getting messages (the frozen tab of viser's
lost wake-up, see `app.runtime.viser_compat`) is seen at once: the run then never shows and the
soak ends with the log around it. It talks to 127.0.0.1 only and stops by itself.
"""

from __future__ import annotations

import argparse
import json
import random
import statistics
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import viser._gui_api as viser_gui_api
import viser.infra._infra as viser_infra

from app.server import Dashboard
from sims.cli.command import bounded, calling, manual_parser, run_command

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
VIEWS = {
    "Error": "tracking error",
    "Torque": "torque",
    "Angle": "angle vs desired",
    "Sliding s": "sliding variable",
}


@dataclass
class WireLog:
    """What the server received and sent, per client, with times (s since the start)."""

    started: float = field(default_factory=time.perf_counter)
    events: list[tuple] = field(default_factory=list)
    sent: dict[int, list[int]] = field(default_factory=dict)  # client: [frames, bytes]
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def add(self, *event) -> None:
        with self._lock:
            self.events.append((round(time.perf_counter() - self.started, 3), *event))

    def count_sent(self, client_id: int, size: int) -> None:
        with self._lock:
            totals = self.sent.setdefault(client_id, [0, 0])
            totals[0] += 1
            totals[1] += size
        self.add("sent", client_id, size)

    def tail(self, n: int = 40) -> list[tuple]:
        with self._lock:
            return self.events[-n:]


def install_wire_log(log: WireLog) -> None:
    """Wrap viser's incoming GUI updates and its outgoing websocket frames."""
    handle_updates = viser_gui_api.GuiApi._handle_gui_updates

    async def logged_updates(self, client_id, message):
        handle = self._gui_input_handle_from_uuid.get(message.uuid)
        if handle is not None and self._owner is not None and hasattr(self._owner, "client_id"):
            log.add("received", client_id, handle.label, message.updates)
        return await handle_updates(self, client_id, message)

    viser_gui_api.GuiApi._handle_gui_updates = logged_updates
    produce = viser_infra._message_producer

    async def logged_producer(websocket, buffer, client_id, backlog_done_message=None):
        if not getattr(websocket, "_soak_logged", False):
            send = websocket.send

            async def logged_send(data):
                log.count_sent(client_id, len(data))
                return await send(data)

            websocket.send, websocket._soak_logged = logged_send, True
        return await produce(websocket, buffer, client_id, backlog_done_message)

    viser_infra._message_producer = logged_producer


def runs_shown(page) -> int:
    return int(page.get_attribute("#sim-status", "data-runs"))


def wait_for_runs(page, at_least: int, timeout_s: float) -> None:
    page.wait_for_function(
        f"Number(document.querySelector('#sim-status')?.dataset.runs) >= {at_least}",
        timeout=timeout_s * 1000,
        polling="raf",
    )


def click(page, locator) -> float:
    """Click the middle of an element as a user does (no waiting for it to hold still
    first, as Playwright's own click does); return when the click was sent."""
    box = locator.bounding_box()
    sent = time.perf_counter()
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    return sent


def soak(minutes: float, seed: int, timeout_s: float) -> dict:
    from playwright.sync_api import sync_playwright

    log = WireLog()
    install_wire_log(log)
    dashboard = Dashboard("127.0.0.1", 0, verbose=False)
    rng = random.Random(seed)
    # Each figure: (seconds, whether the arm was playing when the action started).
    figures: dict = {"typed_s": [], "view_s": [], "play_pause_s": [], "lost": None}
    try:
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=FLAGS)
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{dashboard.port}")
            wait_for_runs(page, 1, timeout_s)
            (session,) = [s for s in dashboard.sessions.values() if s is not None]
            uuid = session.controls.handle("antsmc.g0")._impl.uuid
            box = page.locator(f'[id="{uuid}"]').locator("xpath=..").locator("input[type=text]")
            page.wait_for_timeout(1000)
            end = time.monotonic() + 60.0 * minutes
            step = 0
            while time.monotonic() < end:
                step += 1
                value = round(rng.uniform(5.0, 45.0), 1)
                while value == session.config.antsmc.g0:
                    value = round(rng.uniform(5.0, 45.0), 1)
                box.click()
                page.keyboard.press("Control+A")
                page.keyboard.type(f"{value:g}", delay=rng.uniform(40, 120))
                playing = session.playback.playing
                pressed = time.perf_counter()
                page.keyboard.press("Enter")
                log.add("typed", value)
                deadline = time.monotonic() + timeout_s
                while (
                    session.results is None
                    or session.results["antsmc"].config.antsmc.g0 != value
                    or session.worker.busy
                ):
                    if time.monotonic() > deadline:
                        figures["lost"] = {
                            "value": value,
                            "server_g0": session.config.antsmc.g0,
                            "log": log.tail(),
                        }
                        return figures
                    time.sleep(0.005)
                wait_for_runs(page, session.runs_shown, timeout_s)
                figures["typed_s"].append((time.perf_counter() - pressed, playing))
                page.wait_for_timeout(rng.uniform(300, 1500))
                if step % 3 == 0:
                    label = "❚❚ Pause" if session.playback.playing else "▶ Play"
                    other = "▶ Play" if label == "❚❚ Pause" else "❚❚ Pause"
                    clicked = click(page, page.get_by_role("button", name=label))
                    page.get_by_role("button", name=other).wait_for(timeout=timeout_s * 1000)
                    figures["play_pause_s"].append(
                        (time.perf_counter() - clicked, label == "❚❚ Pause")
                    )
                if step % 2 == 0:
                    name = rng.choice([v for v in VIEWS if v != session.view.quantity])
                    playing = session.playback.playing
                    clicked = click(page, page.get_by_role("button", name=name, exact=True))
                    page.wait_for_function(
                        "document.querySelector('.uplot .u-title')?.textContent"
                        f".includes({json.dumps(VIEWS[name])})",
                        timeout=timeout_s * 1000,
                        polling="raf",
                    )
                    figures["view_s"].append((time.perf_counter() - clicked, playing))
                if step % 7 == 0 and not session.playback.playing:  # the default state
                    click(page, page.get_by_role("button", name="▶ Play"))
            figures["playing_at_end"] = session.playback.playing
            figures["frames_rendered"] = dashboard.clock.frames
            browser.close()
    finally:
        dashboard.close()
    figures["sent"] = log.sent
    return figures


def _stats(values: list[float]) -> dict | None:
    if not values:
        return None
    ordered = sorted(values)
    return {
        "n": len(values),
        "median": statistics.median(values),
        "p90": ordered[int(0.9 * (len(values) - 1))],
        "worst": max(values),
    }


def main(
    minutes: float = 3.0, seed: int = 0, timeout_s: float = 30.0, json_path: Path | None = None
) -> int:
    """Soak the dashboard in its default state.

    Args:
        minutes: how long to keep typing, pausing and switching views.
        seed: of the values and the order of the actions.
        timeout_s: a typed value or a view not shown within this long is lost.
        json_path: write the figures here.
    """
    figures = soak(minutes, seed, timeout_s)
    summary: dict = {"lost": figures["lost"]}
    for name in ("typed_s", "view_s", "play_pause_s"):
        for state, playing in (("playing", True), ("paused", False)):
            values = [s for s, was_playing in figures[name] if was_playing == playing]
            stats = summary[f"{name}_{state}"] = _stats(values)
            if stats:
                print(
                    f"{name:13s} {state:8s} n={stats['n']:3d} median {stats['median']:.3f} s"
                    f"  p90 {stats['p90']:.3f} s  worst {stats['worst']:.3f} s"
                )
    if figures["lost"]:
        print(f"LOST: {figures['lost']['value']} never showed; the log's tail:")
        for event in figures["lost"]["log"]:
            print("  ", event)
    if json_path:
        json_path.write_text(json.dumps({"summary": summary, **figures}, indent=2, default=str))
    return 1 if figures["lost"] else 0


def make_parser() -> argparse.ArgumentParser:
    parser = manual_parser("python -m bench.soak", __doc__)
    add = parser.add_argument
    add(
        "--minutes",
        type=bounded(float, 0, strict=True),
        default=3.0,
        help="how long to keep typing, pausing and switching views",
    )
    add("--seed", type=int, default=0, help="of the values and the order of the actions")
    add(
        "--timeout-s",
        type=bounded(float, 0, strict=True),
        default=30.0,
        metavar="SECONDS",
        help="a typed value or a view not shown within this long is lost",
    )
    add("--json-path", type=Path, metavar="PATH", help="write the figures here as JSON")
    parser.set_defaults(handler=calling(main))
    return parser


if __name__ == "__main__":
    sys.exit(run_command(make_parser()))
