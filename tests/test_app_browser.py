"""The dashboard in headless Chromium: load the page, see the arm and the plots of paper
Case 1, move g0 through the page and see a new run, switch to saturation (Case 2).

Screenshots go to test-output/. The slider-to-plot latency is the median over 10 mouse
clicks on the g0 slider's track (each sets a new value), from the click to the first
animation frame in which the page shows the new run (plots and status line arrive
together, plots first); it is printed and written to test-output/latency.json, with how
many of the 10 clicks visibly changed the first chart's pixels. (Arrow keys on a focused
slider would also turn viser's camera, so the test uses the mouse.)
"""

from __future__ import annotations

import json
import statistics
import time

import pytest
from chromium import OUTPUT, WAIT_MS, chromium_browser

pytestmark = [
    pytest.mark.browser,
    # Closing a tab races its last playback frame; viser warns and drops that frame.
    pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning"),
]
playwright = pytest.importorskip("playwright.sync_api")


@pytest.fixture(scope="module")
def browser():
    with chromium_browser() as chromium:
        yield chromium


def open_tab(browser, dashboard):
    """A new page on the dashboard, once its first runs are shown; with its session."""
    known = set(dashboard.sessions)
    page = browser.new_page(viewport={"width": 1600, "height": 1000})
    errors: list[str] = []
    page.on("pageerror", lambda error: errors.append(str(error)))
    page.goto(f"http://127.0.0.1:{dashboard.port}")
    page.wait_for_selector("canvas", timeout=WAIT_MS)
    wait_for_runs(page, 1)
    page.wait_for_function(
        "document.querySelectorAll('.uplot canvas').length >= 3", timeout=WAIT_MS
    )
    # Headless Chromium renders WebGL in software; viser says so. Not for screenshots.
    # (dispatch_event: a click would wait for the busy page to hold still.)
    page.wait_for_timeout(500)
    warning = page.locator(".mantine-Notification-root", has_text="Software WebGL")
    if warning.count():
        warning.locator("button").first.dispatch_event("click")
    return page, newest_session(dashboard, known), errors


def runs_shown(page) -> int:
    return int(page.get_attribute("#sim-status", "data-runs"))


def wait_for_runs(page, at_least: int) -> None:
    page.wait_for_function(
        f"Number(document.querySelector('#sim-status')?.dataset.runs) >= {at_least}",
        timeout=WAIT_MS,
        polling="raf",
    )


def settle(dashboard, session) -> None:
    assert session.worker.wait_idle(WAIT_MS / 1000)


def newest_session(dashboard, before: set[int]):
    deadline = time.monotonic() + WAIT_MS / 1000
    while time.monotonic() < deadline:
        built = {i for i, session in dashboard.sessions.items() if session is not None}
        added = built - before
        if added:
            return dashboard.sessions[max(added)]
        time.sleep(0.05)
    raise AssertionError("no session was created for the tab")


def pause(page, session) -> None:
    if session.playback.playing:
        page.get_by_role("button", name="❚❚ Pause").dispatch_event("click")
        page.wait_for_function(
            "!!document.evaluate(\"//button[contains(., 'Play')]\","
            "document, null, 9, null).singleNodeValue",
            timeout=WAIT_MS,
        )


def test_tune_g0_and_switch_to_case_2_in_the_browser(dashboard, browser):
    OUTPUT.mkdir(exist_ok=True)
    page, session, errors = open_tab(browser, dashboard)
    assert page.get_by_role("button", name="Share").count() == 0
    assert page.inner_text("#sim-status").startswith("done: 3 runs in")
    assert session.results["antsmc"].config.case == "sign"
    page.wait_for_timeout(1500)  # let the arm move a little
    assert session.playback.playing and session.playback.time > 0.0
    page.screenshot(path=OUTPUT / "01_case1_angles.png")

    # The paper's Fig. 4 view, with the arm early on (the ghost at the reference).
    settle(dashboard, session)
    pause(page, session)
    page.get_by_role("button", name="Error").click()
    page.get_by_text("log |e|").click()
    time_slider = session.playback_controls.time
    scrubber = page.locator(f'[id="{time_slider._impl.uuid}"]').locator("xpath=..")
    scrubber.locator("input[type=text]").fill("0.4")
    scrubber.locator("input[type=text]").press("Enter")  # a typed value applies on Enter
    page.wait_for_function("document.querySelectorAll('.uplot canvas').length >= 3")
    deadline = time.monotonic() + WAIT_MS / 1000
    while abs(session.playback.time - 0.4) > 1e-9 and time.monotonic() < deadline:
        page.wait_for_timeout(50)
    assert session.playback.time == pytest.approx(0.4)
    page.wait_for_timeout(1500)
    page.screenshot(path=OUTPUT / "02_case1_log_errors.png")

    # Change g0 through the page: click its slider's track.
    g0 = session.controls.handle("antsmc.g0")

    def show_g0() -> None:
        """Scroll the control panel to the g0 slider, as a user would: the panel is
        taller than the window once the link and the status line wrap to two lines (a
        click below the window reaches nothing)."""
        page.locator(f'[id="{g0._impl.uuid}"]').evaluate(
            "track => track.scrollIntoView({block: 'center'})"
        )

    def click_g0(fraction: float) -> float:
        """Click the track where it is now (the status line above it grows and shrinks
        with the alarms it lists); return the value that point stands for."""
        track = page.locator(f'[id="{g0._impl.uuid}"]').bounding_box()
        x, y = track["x"] + fraction * track["width"], track["y"] + track["height"] / 2
        window = page.viewport_size
        assert 0 <= x < window["width"] and 0 <= y < window["height"], (
            f"the g0 track's point ({x:.0f}, {y:.0f}) is outside the window {window}"
        )
        page.mouse.click(x, y)
        return g0.min + fraction * (g0.max - g0.min)

    before = runs_shown(page)
    show_g0()
    aimed = click_g0(0.25)
    wait_for_runs(page, before + 1)
    settle(dashboard, session)
    tolerance = 0.03 * (g0.max - g0.min)  # where the thumb's edges put the track's ends
    assert session.results["antsmc"].config.antsmc.g0 == pytest.approx(aimed, abs=tolerance)
    assert page.inner_text("#sim-status").startswith("done: 3 runs in")

    # Slider-to-plot latency: click until a frame shows the new run.
    first_chart = "document.querySelector('.uplot canvas').toDataURL()"
    latencies, repainted = [], 0
    for step in range(10):
        settle(dashboard, session)
        page.wait_for_timeout(300)  # let the browser finish drawing the previous run
        count, pixels = runs_shown(page), page.evaluate(first_chart)
        show_g0()
        started = time.perf_counter()
        aimed = click_g0(0.12 + 0.01 * step)
        wait_for_runs(page, count + 1)
        latencies.append(time.perf_counter() - started)
        repainted += page.evaluate(first_chart) != pixels
    settle(dashboard, session)
    assert session.config.antsmc.g0 == pytest.approx(aimed, abs=tolerance)
    assert repainted > 0
    median = statistics.median(latencies)
    print(
        f"slider-to-plot latency: median {1000 * median:.0f} ms over 10 steps "
        f"(min {1000 * min(latencies):.0f}, max {1000 * max(latencies):.0f}; "
        f"first chart repainted in {repainted} of 10)"
    )
    (OUTPUT / "latency.json").write_text(
        json.dumps({"median_s": median, "all_s": latencies, "repainted": repainted}, indent=2)
    )
    page.screenshot(path=OUTPUT / "03_g0_changed_log_errors.png")

    # Switch to saturation (Case 2).
    case = session.controls.handle("case")
    before = runs_shown(page)
    page.locator(f'[id="{case._impl.uuid}"]').click()
    page.get_by_role("option", name="sat (Case 2)").click()
    wait_for_runs(page, before + 1)
    settle(dashboard, session)
    assert {r.config.case for r in session.results.values()} == {"sat"}
    page.wait_for_timeout(500)
    page.screenshot(path=OUTPUT / "04_case2_log_errors.png")
    page.get_by_role("button", name="Torque").click()
    page.wait_for_timeout(500)
    page.screenshot(path=OUTPUT / "05_case2_torque.png")
    assert errors == []
    page.close()


def g0_box(page, session):
    """The number field beside the g0 slider."""
    uuid = session.controls.handle("antsmc.g0")._impl.uuid
    return page.locator(f'[id="{uuid}"]').locator("xpath=..").locator("input[type=text]")


def test_each_tab_has_its_own_settings(dashboard, browser, monkeypatch):
    monkeypatch.setattr(dashboard, "autoplay", False)  # software-rendered animations crawl
    first, first_session, _ = open_tab(browser, dashboard)
    second, second_session, _ = open_tab(browser, dashboard)
    assert second_session is not first_session
    before = runs_shown(second)
    g0_box(second, second_session).fill("30")
    g0_box(second, second_session).press("Enter")
    wait_for_runs(second, before + 1)
    settle(dashboard, second_session)
    assert second_session.results["antsmc"].config.antsmc.g0 == 30.0
    assert first_session.config.antsmc.g0 == 15.0
    assert g0_box(first, first_session).input_value() == "15"
    first.close()
    second.close()


def test_a_zoom_made_while_the_arm_plays_stays_and_survives_a_rerun(dashboard, browser):
    # While playing, nothing but the pose and the time is sent: no chart option changes,
    # which would make the browser rebuild the charts and drop the zoom.
    page, session, errors = open_tab(browser, dashboard)
    assert session.playback.playing
    uuid = session.charts.handles[0]._impl.uuid
    chart = f"window.__viserTestpoints.uplots[{uuid!r}].chart"
    page.evaluate(f"window.__zoomed = {chart}")
    over = page.locator(f'[id="{uuid}"] .u-over').first
    if not over.count():  # the testpoint's chart is the inline one; find its overlay
        over = page.locator(".uplot .u-over").first
    box = over.bounding_box()
    y = box["y"] + box["height"] / 2
    page.mouse.move(box["x"] + 0.2 * box["width"], y)
    page.mouse.down()
    page.mouse.move(box["x"] + 0.5 * box["width"], y, steps=5)
    page.mouse.up()
    page.wait_for_function(f"{chart}.scales.x.max - {chart}.scales.x.min < 10", timeout=WAIT_MS)
    zoom = page.evaluate(f"[{chart}.scales.x.min, {chart}.scales.x.max]")
    played_from = session.playback.time
    page.wait_for_timeout(3000)
    # The playback loops: from 19.9 s of the 20 s horizon it goes on at 2.9 s (a run of
    # the whole suite on a loaded machine met that), so the time played is taken modulo it.
    played = (session.playback.time - played_from) % session.playback.duration
    assert session.playback.playing and played > 1.0
    assert page.evaluate(f"window.__zoomed === {chart}")  # not rebuilt
    assert page.evaluate(f"[{chart}.scales.x.min, {chart}.scales.x.max]") == zoom

    # A rerun sends new data, not new options: the zoom stays.
    before = runs_shown(page)
    session.controls.handle("antsmc.g0").value = 21.0
    wait_for_runs(page, before + 1)
    page.wait_for_timeout(500)
    assert page.evaluate(f"window.__zoomed === {chart}")
    assert page.evaluate(f"[{chart}.scales.x.min, {chart}.scales.x.max]") == pytest.approx(zoom)
    assert errors == []
    page.close()
