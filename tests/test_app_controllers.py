"""The tab's set of controllers (the "Controllers" folder): a fake tab without SMC runs and
shows the other two everywhere, the last one cannot be unticked, links carry the set, and
once in headless Chromium a tab opened with two controllers shows those two."""

from __future__ import annotations

import csv
import html
import io
import time

import pytest
from chromium import FIRST_RUN_SHOWN, OUTPUT, WAIT_MS, chromium_browser
from fakes import IDLE_TIMEOUT, fake_tab

import sims
from app.panels.paper import OWN_RUNS_NOTE
from app.session import Session
from app.sharing import links
from app.views.plots import EVERY_CONTROLLER, View
from app.widgets.controller_set import REFUSED_TITLE

SHORT = {"duration": 1.0, "window_start": 0.2}
WITHOUT_SMC = ("antsmc", "ntsmc")


def run(tab: Session, **values) -> None:
    assert tab.apply_config(tab.config.with_values({**SHORT, **values}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)


def series_names(tab: Session) -> set[str]:
    """The controllers named in the charts' legends (current runs and overlays)."""
    labels = [s["label"] for handle in tab.charts.handles for s in handle.series]
    return {
        label.rsplit("· ", 1)[-1].lower()
        for label in labels
        if label.rsplit("· ", 1)[-1].lower() in EVERY_CONTROLLER
    }


def test_a_box_per_table_row_and_the_paper_three_ticked(server):
    with fake_tab(server, autoplay=False) as tab:
        boxes = tab.controller_set.boxes
        assert list(boxes) == list(EVERY_CONTROLLER)
        assert tab.controller_set.chosen == sims.CONTROLLERS == tab.controllers
        assert [box.label for box in boxes.values()] == [
            sims.CONTROLLER_NAMES[name] for name in EVERY_CONTROLLER
        ]


def test_unticking_smc_runs_and_shows_the_other_two_everywhere(server):
    with fake_tab(server, autoplay=False) as tab:
        tab.history.history.transient_s = 0.0  # every run is kept, however fast
        run(tab)
        first = tab.history.history.latest
        run(tab, **{"antsmc.g0": 25.0})
        tab.history.run.value = first.name
        tab.history.shown.value = True  # an overlay of a run of all three
        assert "smc" in series_names(tab)

        tab.controller_set.boxes["smc"].value = False  # as a user unticking it
        assert tab.worker.wait_idle(IDLE_TIMEOUT)
        assert tab.controllers == WITHOUT_SMC
        assert tuple(tab.results) == WITHOUT_SMC
        assert series_names(tab) == set(WITHOUT_SMC)  # the overlay's SMC line went too
        head = tab.view_controls.metrics.content.split("</tr>", 1)[0]
        assert sims.CONTROLLER_NAMES["ntsmc"] in head
        assert f">{sims.CONTROLLER_NAMES['smc']}<" not in head
        assert tuple(tab.history.history.latest.results) == WITHOUT_SMC
        assert all(
            tuple(o.results) == WITHOUT_SMC for o in tab.history.history.overlays(tab.results)
        )
        assert "SMC</span>" not in tab.history._table.content.replace("NTSMC</span>", "")
        assert not tab.view_controls.visible["smc"].visible  # its show box is hidden

        tab.files.download("csv")
        tab.files.download("metrics")
        name, text = next((n, c.decode()) for n, c in tab.client.downloads.items() if "_runs_" in n)
        assert "_antsmc-ntsmc_" in name
        header = next(csv.reader(io.StringIO(text.split("\n", 2)[2])))
        assert "ntsmc.q1 (rad)" in header and f"{first.key}.antsmc.q1 (rad)" in header
        assert not [
            column
            for column in header
            if column.split(".")[-2:-1] == ["smc"]
            or column.startswith(("smc.", f"{first.key}.smc."))
        ]
        metrics = next(c for n, c in tab.client.downloads.items() if "_metrics_" in n).decode()
        assert metrics.splitlines()[0].endswith(
            f"antsmc,ntsmc,{first.key}.antsmc,{first.key}.ntsmc"
        )

        # The Paper tab keeps the paper's three, and says so.
        assert tab.wait_idle(IDLE_TIMEOUT)
        assert tab.paper._status.content.count(html.escape(OWN_RUNS_NOTE.strip())) == 1


def test_the_monte_carlo_bands_are_of_the_set(server):
    with fake_tab(server, autoplay=False) as tab:
        tab.set_controllers(("smc",))
        run(tab)
        tab.robustness.plants.value = 4
        tab.robustness.enabled.value = True
        time.sleep(0.05)
        assert tab.robustness.wait_idle(IDLE_TIMEOUT)
        band_set = tab.charts.bands_of(tab.results)
        assert band_set is not None and band_set.plants == {"smc": 4}


def test_the_last_controller_cannot_be_unticked(server):
    with fake_tab(server, autoplay=False) as tab:
        boxes = tab.controller_set.boxes
        boxes["antsmc"].value = False
        boxes["smc"].value = False
        assert tab.controllers == ("ntsmc",)
        boxes["ntsmc"].value = False
        assert boxes["ntsmc"].value and tab.controllers == ("ntsmc",)
        assert tab.client.notifications[-1][0] == REFUSED_TITLE
        assert tab.worker.wait_idle(IDLE_TIMEOUT)
        assert tuple(tab.results) == ("ntsmc",)
        assert tab.view_controls.arm_controller == "ntsmc"
        assert tab.playback_controls.arm.options == (sims.CONTROLLER_NAMES["ntsmc"],)


def test_a_link_carries_the_set_only_when_it_differs_from_the_paper_three(server):
    config = sims.preset("paper_case_1")
    assert "controllers" not in links.query_of(config, view=View())
    query = links.query_of(config, view=View(controllers=WITHOUT_SMC))
    assert "&controllers=antsmc,ntsmc" in query
    assert links.parse_view(query).changes == {"controllers": WITHOUT_SMC}
    assert links.parse_query(query).config == config  # not a setting
    bad = links.parse_view("controllers=antsmc,pid")
    assert bad.changes == {} and bad.problems[0].startswith("controllers: must be one or more")

    with fake_tab(
        server,
        autoplay=False,
        page_url="http://127.0.0.1/?"
        + links.query_of(config.with_values(SHORT), view=View(controllers=WITHOUT_SMC)),
    ) as tab:
        assert tab.controllers == WITHOUT_SMC == tab.controller_set.chosen
        assert tuple(tab.results) == WITHOUT_SMC
        assert not tab.client.notifications  # nothing skipped or refused


@pytest.mark.browser
def test_a_tab_opened_with_two_controllers_shows_those_two_in_chromium():
    from app.server import Dashboard

    chosen = ("antsmc", "ntsmc")
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    try:
        with chromium_browser() as browser:
            page = browser.new_page(viewport={"width": 1600, "height": 1000})
            page.goto(f"http://127.0.0.1:{dashboard.port}/?controllers={','.join(chosen)}")
            page.wait_for_function(FIRST_RUN_SHOWN, timeout=WAIT_MS, polling="raf")
            session = dashboard.session()
            assert session.worker.wait_idle(WAIT_MS / 1000)
            assert tuple(session.results) == chosen
            heads = page.locator("#metrics-table tr").first.locator("th")
            assert heads.count() == 1 + len(chosen)
            assert heads.nth(1).inner_text().strip() == sims.CONTROLLER_NAMES["antsmc"]
            assert heads.nth(2).inner_text().strip() == sims.CONTROLLER_NAMES["ntsmc"]
            page.get_by_text("Controllers", exact=True).first.scroll_into_view_if_needed()
            page.wait_for_timeout(500)
            OUTPUT.mkdir(exist_ok=True)
            page.screenshot(path=OUTPUT / "controllers_two_chosen.png")
    finally:
        dashboard.close()
