"""The dashboard in headless Chromium: load the page, see the arm and the plots of paper
Case 1, move g0 through the page and see a new run, switch to saturation (Case 2).

Screenshots go to test-output/. The slider-to-plot latency (median of 10 arrow-key
steps of the g0 slider, keypress to the status line showing the new run plus two
animation frames) is printed and written to test-output/latency.json.
"""

from __future__ import annotations

import json
import statistics
import time
from pathlib import Path

import pytest

from app.server import Dashboard

pytestmark = pytest.mark.browser
playwright = pytest.importorskip("playwright.sync_api")

CHROMIUM = "/usr/bin/chromium"
OUTPUT = Path(__file__).resolve().parent.parent / "test-output"
WAIT_MS = 90_000  # generous: a noisy 2-core machine with software WebGL


@pytest.fixture(scope="module")
def dashboard():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"no Chromium at {CHROMIUM}")
    instance = Dashboard("127.0.0.1", 0, verbose=False)
    yield instance
    instance.close()


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        chromium = p.chromium.launch(
            executable_path=CHROMIUM,
            args=["--headless", "--no-sandbox", "--disable-gpu",
                  "--disable-background-networking"])
        yield chromium
        chromium.close()


def open_tab(browser, dashboard):
    """A new page on the dashboard, once its first runs are shown; with its session."""
    known = set(dashboard.sessions)
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(f"http://127.0.0.1:{dashboard.port}")
    page.wait_for_selector("canvas", timeout=WAIT_MS)
    wait_for_runs(page, 1)
    page.wait_for_function("document.querySelectorAll('.uplot canvas').length >= 3",
                           timeout=WAIT_MS)
    return page, newest_session(dashboard, known), errors


def runs_shown(page) -> int:
    return int(page.get_attribute("#sim-status", "data-runs"))


def wait_for_runs(page, at_least: int) -> None:
    page.wait_for_function(
        f"Number(document.querySelector('#sim-status')?.dataset.runs) >= {at_least}",
        timeout=WAIT_MS, polling="raf")


def settle(dashboard, session) -> None:
    assert session.worker.wait_idle(WAIT_MS / 1000)


def newest_session(dashboard, before: set[int]):
    deadline = time.monotonic() + WAIT_MS / 1000
    while time.monotonic() < deadline:
        added = set(dashboard.sessions) - before
        if added:
            return dashboard.sessions[max(added)]
        time.sleep(0.05)
    raise AssertionError("no session was created for the tab")


def pause(page, session) -> None:
    if session.playback.playing:
        page.get_by_role("button", name="❚❚ Pause").click()
        page.wait_for_function("!!document.evaluate(\"//button[contains(., 'Play')]\","
                               "document, null, 9, null).singleNodeValue", timeout=WAIT_MS)


def test_tune_g0_and_switch_to_case_2_in_the_browser(dashboard, browser):
    OUTPUT.mkdir(exist_ok=True)
    page, session, errors = open_tab(browser, dashboard)
    assert page.get_by_role("button", name="Share").count() == 0
    assert page.inner_text("#sim-status").startswith("done: 3 runs in")
    assert session.results["antsmc"].config.case == "sign"
    page.wait_for_timeout(1500)  # let the arm move a little
    page.screenshot(path=OUTPUT / "01_case1_angles.png")

    # Change g0 through the page: focus the slider and step it with the keyboard.
    settle(dashboard, session)
    pause(page, session)
    g0 = session.controls.handle("antsmc.g0")
    thumb = page.locator(f'[id="{g0._impl.uuid}"] [role="slider"]')
    before = runs_shown(page)
    thumb.focus()
    page.keyboard.press("ArrowRight")
    wait_for_runs(page, before + 1)
    settle(dashboard, session)
    assert session.results["antsmc"].config.antsmc.g0 == pytest.approx(15.1)
    assert page.inner_text("#sim-status").startswith("done: 3 runs in")

    # Slider-to-plot latency: keypress until the new run is on the page and painted.
    latencies = []
    for _ in range(10):
        settle(dashboard, session)
        count = runs_shown(page)
        started = time.perf_counter()
        page.keyboard.press("ArrowRight")
        wait_for_runs(page, count + 1)
        page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
        latencies.append(time.perf_counter() - started)
    settle(dashboard, session)
    assert session.config.antsmc.g0 == pytest.approx(16.1)
    median = statistics.median(latencies)
    print(f"slider-to-plot latency: median {1000 * median:.0f} ms over 10 steps "
          f"(min {1000 * min(latencies):.0f}, max {1000 * max(latencies):.0f})")
    (OUTPUT / "latency.json").write_text(json.dumps(
        {"median_s": median, "all_s": latencies}, indent=2))
    page.get_by_role("button", name="Error").click()
    page.wait_for_timeout(500)
    page.screenshot(path=OUTPUT / "02_g0_changed_errors.png")

    # Switch to saturation (Case 2).
    case = session.controls.handle("case")
    before = runs_shown(page)
    page.locator(f'[id="{case._impl.uuid}"]').click()
    page.get_by_role("option", name="sat (Case 2)").click()
    wait_for_runs(page, before + 1)
    settle(dashboard, session)
    assert {r.config.case for r in session.results.values()} == {"sat"}
    page.get_by_text("log |e|").click()
    page.wait_for_timeout(500)
    page.screenshot(path=OUTPUT / "03_case2_log_errors.png")
    page.get_by_role("button", name="Torque").click()
    page.wait_for_timeout(500)
    page.screenshot(path=OUTPUT / "04_case2_torque.png")
    assert errors == []
    page.close()


def test_each_tab_has_its_own_settings(dashboard, browser):
    first, first_session, _ = open_tab(browser, dashboard)
    second, second_session, _ = open_tab(browser, dashboard)
    assert second_session is not first_session
    second_session.controls.handle("antsmc.g0").value = 30.0
    settle(dashboard, second_session)
    assert second_session.results["antsmc"].config.antsmc.g0 == 30.0
    assert first_session.config.antsmc.g0 != 30.0
    first.close()
    second.close()
