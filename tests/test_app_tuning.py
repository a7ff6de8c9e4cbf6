"""The Tuning tab follows the tab's set of controllers (the "Controllers" folder): its
"Tune" choices, its chart's series (each controller in its colour) and its list are of
the set, "all chosen" tunes each of the set, and a controller leaving the set takes its
front with it and stops a job that tunes it."""

from __future__ import annotations

import time

import numpy as np
import pytest
from fakes import IDLE_TIMEOUT, fake_tab

from app.panels import tuning as tuning_module
from app.panels.tuning import ALL
from app.sharing import links
from app.views.plots import View
from sims import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.controllers import COLOURS

SHORT = {"duration": 1.0, "window_start": 0.2}
WITH_STA = ("antsmc", "sta")


@pytest.fixture
def tab(server):
    page_url = "http://127.0.0.1/?" + links.query_of(
        SimulationConfig().with_values(SHORT), view=View(controllers=WITH_STA)
    )
    with fake_tab(server, threads=8, autoplay=False, page_url=page_url) as session:
        assert session.wait_idle(IDLE_TIMEOUT)  # the panels have had the first run
        yield session


def front_series(tab) -> dict[str, str]:
    """The chart's front series: controller -> its stroke colour."""
    return {
        s["label"].removesuffix(" front").lower(): s["stroke"]
        for s in tab.tuning.chart.series
        if s["label"].endswith(" front")
    }


def test_a_tab_with_sta_chosen_shows_and_tunes_sta(tab, monkeypatch):
    tuning = tab.tuning
    assert tab.controllers == WITH_STA == tuning.controllers
    assert tuple(tuning.controller.options) == (ALL, *(CONTROLLER_NAMES[n] for n in WITH_STA))
    assert front_series(tab) == {name: COLOURS[name] for name in WITH_STA}
    assert len(tuning.chart.data) == len(tuning.chart.series)

    tuned = []
    real = tuning_module.tune

    def recording(spec, **options):
        tuned.append(spec.controller)
        return real(spec, **options)

    monkeypatch.setattr(tuning_module, "tune", recording)
    tuning.trials.value = 8
    tuning.controller.value = ALL
    tuning.start()
    time.sleep(0.05)
    assert tuning.wait_idle(IDLE_TIMEOUT)
    assert tuned == list(WITH_STA)  # "all chosen" is the set, not the paper's three
    front = tuning.fronts()["sta"]
    assert front and "done" in tuning._status.content
    # Drawn: x, the ANTSMC front, the STA front, then the two rings.
    data = tuning.chart.data
    assert np.isfinite(data[2]).sum() == len(front)
    assert np.isfinite(data[3]).sum() == len(WITH_STA)  # current gains of each
    assert any(option.startswith("STA trial") for option in tuning.choice.options)

    # Choosing an STA point loads STA's gains.
    point = front[-1]
    tuning.choice.value = point.label
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    for name, value in point.params.items():
        assert name.startswith("sta.") and tab.config.get(name) == pytest.approx(value)


def test_a_controller_leaving_the_set_takes_its_front_and_stops_its_job(tab):
    tuning = tab.tuning
    tuning.controller.value = CONTROLLER_NAMES["sta"]
    tuning.trials.value = 500
    tuning.start()
    deadline = time.monotonic() + IDLE_TIMEOUT
    while not tuning.fronts().get("sta") and time.monotonic() < deadline:
        time.sleep(0.05)
    assert tuning.fronts().get("sta") and tuning.busy

    tab.controller_set.boxes["sta"].value = False  # as a user unticking it
    assert tab.wait_idle(IDLE_TIMEOUT)
    assert tuning.controllers == ("antsmc",)
    assert "sta" not in tuning.fronts()
    assert "Super-twisting no longer chosen" in tuning._status.content  # its title
    assert tuple(tuning.controller.options) == (ALL, CONTROLLER_NAMES["antsmc"])
    assert tuning.controller.value == ALL  # Super-twisting is no longer a choice
    assert front_series(tab) == {"antsmc": COLOURS["antsmc"]}
    assert not any(option.startswith("STA") for option in tuning.choice.options)

    tab.set_controllers(CONTROLLERS)  # back to the paper's three
    assert tab.wait_idle(IDLE_TIMEOUT)
    assert front_series(tab) == {name: COLOURS[name] for name in CONTROLLERS}
