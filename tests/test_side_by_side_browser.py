"""Every controller of the table chosen, in headless Chromium at 1600x1000 (issue 17 item
3): the charts' legends name all five (their overlays and Monte Carlo bands too), the
metrics table has a column each, the runs CSV the browser downloads has their columns,
and the Tuning tab tunes and draws each. Screenshots in test-output/five_*.png."""

from __future__ import annotations

import csv
import io
import time

import pytest
from chromium import FIRST_RUN_SHOWN, OUTPUT, WAIT_MS, chromium_browser

from app.panels.tuning import ALL
from sims import CONTROLLER_NAMES
from sims.controllers import ALL_CONTROLLERS

FIVE = ALL_CONTROLLERS
LEGEND_JS = """() => [...document.querySelectorAll('.uplot')][0]
    .querySelectorAll('.u-legend .u-series').values().filter(
        r => getComputedStyle(r).display !== 'none').map(
        r => r.querySelector('.u-label').textContent.trim()).toArray()"""


def wait_until(condition, what: str) -> None:
    deadline = time.monotonic() + WAIT_MS / 1000
    while not condition():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        time.sleep(0.05)


def legend_rows(page) -> list[str]:
    page.evaluate("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return page.evaluate(LEGEND_JS)


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_five_controllers_everywhere_in_chromium():
    from app.server import Dashboard

    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    try:
        with chromium_browser() as browser:
            page = browser.new_page(viewport={"width": 1600, "height": 1000}, accept_downloads=True)
            page.goto(f"http://127.0.0.1:{dashboard.port}/?controllers={','.join(FIVE)}")
            page.wait_for_function(FIRST_RUN_SHOWN, timeout=WAIT_MS, polling="raf")
            session = dashboard.session()
            assert session.worker.wait_idle(WAIT_MS / 1000)
            assert tuple(session.results) == FIVE
            OUTPUT.mkdir(exist_ok=True)

            # The charts and the metrics table.
            page.wait_for_function(
                "n => document.querySelectorAll('#metrics-table tr')[0]"
                "?.querySelectorAll('th').length === n",
                arg=1 + len(FIVE),
                timeout=WAIT_MS,
            )
            heads = page.locator("#metrics-table tr").first.locator("th")
            assert [heads.nth(i + 1).inner_text().strip() for i in range(len(FIVE))] == [
                CONTROLLER_NAMES[name] for name in FIVE
            ]
            rows = legend_rows(page)
            assert set(rows) >= {name.upper() for name in FIVE}, rows
            page.screenshot(path=OUTPUT / "five_plots.png")

            # The runs CSV, as the browser downloads it.
            with page.expect_download(timeout=WAIT_MS) as download:
                page.get_by_role("button", name="Download runs (CSV)").dispatch_event("click")
            text = download.value.path().read_text()
            header = next(csv.reader(io.StringIO(text.split("\n", 1)[1])))
            assert all(f"{name}.q1 (rad)" in header for name in FIVE), header[:8]

            # An overlay of the first run, and the Monte Carlo bands, on the error plot.
            session.history.history.transient_s = 0.0
            first = session.history.history.latest
            assert session.apply_config(session.config.with_values({"antsmc.g0": 25.0}))
            assert session.worker.wait_idle(WAIT_MS / 1000)
            session.history.run.value = first.name
            session.history.shown.value = True
            session.robustness.plants.value = 2
            session.robustness.enabled.value = True
            time.sleep(0.05)
            assert session.robustness.wait_idle(WAIT_MS / 1000)
            page.get_by_role("button", name="Error").dispatch_event("click")
            wait_until(lambda: session.view.quantity == "Error", "the error plot")
            (overlay,) = session.history.history.overlays(session.results)
            page.wait_for_function(
                "n => [...document.querySelectorAll('.uplot')][0].querySelectorAll("
                "'.u-legend .u-series').length >= n",
                arg=1 + 3 * len(FIVE),
                timeout=WAIT_MS,
            )
            rows = legend_rows(page)
            for name in FIVE:
                assert f"{overlay.label} · {name.upper()}" in rows, rows
                assert f"{name.upper()} p5-p95" in rows, rows
            page.screenshot(path=OUTPUT / "five_overlay_and_bands.png")

            # The Tuning tab: a tiny job of every chosen controller.
            tuning = session.tuning
            assert tuple(tuning.controller.options) == (
                ALL,
                *(CONTROLLER_NAMES[name] for name in FIVE),
            )
            tuning.trials.value = 8
            page.get_by_role("tab", name="Tuning").click(force=True)
            page.get_by_role("button", name="Start tuning").dispatch_event("click")
            page.wait_for_function(
                "document.querySelector('#tuning-status')?.textContent.startsWith('done')",
                timeout=WAIT_MS,
            )
            assert set(tuning.fronts()) <= set(FIVE)
            labels = [s["label"] for s in tuning.chart.series]
            assert [label for label in labels if label.endswith(" front")] == [
                f"{name.upper()} front" for name in FIVE
            ]
            page.wait_for_timeout(1000)
            page.screenshot(path=OUTPUT / "five_tuning.png")
    finally:
        dashboard.close()
