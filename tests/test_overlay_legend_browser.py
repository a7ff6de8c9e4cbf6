"""A history overlay's legend names each of its lines (issue 22, point 6): one entry per
run and controller, "Run 1: paper_case_1 · ANTSMC", with the controller's colour, in
Presenter mode at a projector's 1280x720 as at 1600x1000, so one can tell whose dashed
line is whose. Headless Chromium on a dashboard, the first run overlaid on a second.
"""

from __future__ import annotations

import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page, wait_until
from matplotlib.colors import to_hex

from sims import CONTROLLERS
from sims.controllers import COLOURS

# The shown legend rows: their label (no live value) and their marker's border colour.
LEGEND_JS = """() => [...document.querySelectorAll('.uplot .u-legend')]
    .filter(l => l.getBoundingClientRect().height > 0)
    .map(l => [...l.querySelectorAll('.u-series')]
        .filter(r => getComputedStyle(r).display !== 'none')
        .map(r => [r.querySelector('.u-label').textContent.trim(),
                   getComputedStyle(r.querySelector('.u-marker')).borderColor]))"""


def rgb_hex(css: str) -> str:
    """'rgb(214, 39, 40)' -> '#d62728'."""
    return to_hex(tuple(int(c) / 255 for c in css[css.index("(") + 1 : -1].split(",")[:3]))


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
@pytest.mark.parametrize("width, height, presenter", [(1280, 720, True), (1600, 1000, False)])
def test_an_overlays_legend_names_each_run_and_controller_in_its_colour(width, height, presenter):
    # Paused: a legend's subject; a playing arm costs software WebGL ~1.7 cores (chromium.py).
    with dashboard_page(width=width, height=height, autoplay=False) as (page, session, _):
        if presenter:
            page.locator(f'[id="{session.presenter.checkbox._impl.uuid}"]').dispatch_event("click")
            wait_until(lambda: session.view.presenter, "presenter mode")
        history = session.history
        history.history.transient_s = 0.0  # the test changes g₀ faster than a user
        first = history.history.latest
        history.show_current()
        assert session.apply_config(session.config.with_values({"antsmc.g0": 25.0}))
        wait_until(lambda: len(history.history.entries) == 2, "the second run")
        assert session.worker.wait_idle(WAIT_MS / 1000)
        page.wait_for_function(
            "name => [...document.querySelectorAll('.u-legend .u-series')]"
            ".some(s => s.textContent.includes(name))",
            arg=first.name,
            timeout=WAIT_MS,
        )
        legends = page.evaluate(LEGEND_JS)
        OUTPUT.mkdir(exist_ok=True)
        page.screenshot(path=OUTPUT / f"overlay_legend_{width}x{height}.png")
    rows = [row for legend in legends for row in legend]
    overlaid = [(text, rgb_hex(colour)) for text, colour in rows if first.name in text]
    expected = {(f"{first.name} · {name.upper()}", COLOURS[name]) for name in CONTROLLERS}
    # Every legend shown lists the overlay's lines once each (presenter mode shows one).
    assert len(overlaid) == len(legends) * len(CONTROLLERS), rows
    assert set(overlaid) == expected, rows
