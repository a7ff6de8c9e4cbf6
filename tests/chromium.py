"""Headless Chromium (Debian's, driven by Playwright) for the browser tests: the browser
with the flags every test uses, and a fresh dashboard with one tab open on it."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator
from pathlib import Path

import pytest

CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking"]
OUTPUT = Path(__file__).resolve().parent.parent / "test-output"  # screenshots
WAIT_MS = 90_000  # generous: a noisy 2-core machine with software WebGL
# A tab whose arm plays costs Chromium 1.5-1.7 cores (measured: its GPU process, software
# WebGL) at any window size: viser's client renders frames for 250 ms after each message,
# and the arm's poses come faster than that, so it renders without pause, as fast as the
# cores let it. The suite's other tests (and the server under test) then wait for the
# cores: a test whose subject is not the playing arm (settings, links, legends, history)
# opens its dashboard paused (`autoplay=False`); the tests that name the playing arm, and
# the end-to-end tests of the default state, keep it playing.
FIRST_RUN_SHOWN = "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1"


def wait_until(condition, what: str) -> None:
    """`fakes.wait_until` at the browser tests' wait (`WAIT_MS`) and pace (every 50 ms)."""
    from fakes import wait_until as poll  # here: conftest imports this module, not the app

    poll(condition, what, WAIT_MS / 1000, every=0.05)


@contextlib.contextmanager
def chromium_browser() -> Iterator:
    """A headless Chromium (skips the test without Chromium or Playwright); closed after."""
    playwright = pytest.importorskip("playwright.sync_api")
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}")
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            yield browser
        finally:
            browser.close()


@contextlib.contextmanager
def dashboard_page(
    *, width: int = 1600, height: int = 1000, autoplay: bool = True, wait_for_run: bool = True
) -> Iterator[tuple]:
    """A new dashboard and one Chromium tab on it (skips the test without Chromium or
    Playwright).

    Args:
        width, height: the tab's viewport.
        autoplay: the dashboard's autoplay.
        wait_for_run: wait until the tab shows its first runs and its worker is idle.

    Yields:
        (page, session, dashboard); session is None unless `wait_for_run`.
    """
    from app.server import Dashboard

    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=autoplay)
    try:
        with chromium_browser() as browser:  # closed before the dashboard, as a user would
            page = browser.new_page(viewport={"width": width, "height": height})
            page.goto(f"http://127.0.0.1:{dashboard.port}")
            session = None
            if wait_for_run:
                page.wait_for_function(FIRST_RUN_SHOWN, timeout=WAIT_MS, polling="raf")
                session = dashboard.session()
                assert session.worker.wait_idle(WAIT_MS / 1000)
            yield page, session, dashboard
    finally:
        dashboard.close()


# Where a click reaches the element, once it is shown where it is laid out: the middle of
# its first box (the first line's, for a label that wraps), if what is drawn there is the
# element; null until then. A forced click would land where the element is laid out,
# shown there or not: the controls of a folder just expanded are laid out (and found)
# while the folder's Collapse still clips them to height 0, for a frame of the busy page
# (measured: up to 0.67 s after the click on the folder), and a click then lands on the
# folder: the dropdown never opens. An element laid out beyond the window is scrolled to
# (and looked at again on the next poll): nothing is drawn there to be hit.
WHERE_IT_IS_SHOWN = """element => {
    const box = [...element.getClientRects()].find(r => r.width * r.height >= 1);
    if (!box) return null;
    const x = box.x + box.width / 2, y = box.y + box.height / 2;
    if (x < 0 || y < 0 || x >= window.innerWidth || y >= window.innerHeight) {
        element.scrollIntoView({block: "center", inline: "center"});
        return null;
    }
    const hit = document.elementFromPoint(x, y);
    return hit !== null && element.contains(hit) ? [x, y] : null;
}"""


def click(tab, locator) -> None:
    """A click on an element where it is shown, scrolled to if it is beyond the window (the
    mouse's: a plain click would wait for the busy page, software WebGL, to hold still)."""
    element = locator.element_handle(timeout=WAIT_MS)
    point = tab.wait_for_function(WHERE_IT_IS_SHOWN, arg=element, timeout=WAIT_MS)
    tab.mouse.click(*point.json_value())
