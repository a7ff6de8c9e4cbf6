"""The status lines of the Robustness and Tuning tabs and of the runs, as a tab shows them in
headless Chromium: a Monte Carlo that waits for a law's batch kernel says so until it is
loaded, the tuning names each law by its title, and a run served from the shared cache
says so rather than "in 0.00 s"."""

from __future__ import annotations

import threading
from types import SimpleNamespace

import pytest
from chromium import WAIT_MS, dashboard_page

from app.panels import robustness
from app.views.summary import done_text
from sims import CONTROLLER_NAMES, CONTROLLERS, SimulationConfig
from sims.batch import runner as batch_runner
from sims.batch import warm_up as batch_warm_up

SHORT = {"duration": 2.0, "window_start": 0.5}
STATUS = "(document.querySelector('#{}')?.textContent ?? '')"


@pytest.fixture(scope="module")
def page():
    with dashboard_page(autoplay=False) as (tab, session, dashboard):
        assert session.apply_config(session.config.with_values(SHORT))
        assert session.worker.wait_idle(WAIT_MS / 1000)
        yield tab, session, dashboard


@pytest.fixture
def ntsmc_compiling(monkeypatch):
    """NTSMC's batch kernel is neither loaded nor in numba's cache, and its child compile
    lasts until the event is set; the other laws' kernels are loaded."""
    compiled = threading.Event()
    monkeypatch.setattr(
        batch_runner, "_loaded", {key for key in batch_runner._loaded if key[1] != "ntsmc"}
    )
    real_cached = batch_runner.kernel_cached
    monkeypatch.setattr(
        batch_runner,
        "kernel_cached",
        lambda config, math="vector": (
            compiled.is_set() if config.controller == "ntsmc" else real_cached(config, math)
        ),
    )

    def compile_in_child(names, math="vector", stop=lambda: False, *, robot="puma560"):
        while not compiled.wait(0.05) and not stop():
            pass
        return compiled.is_set()

    monkeypatch.setattr(batch_warm_up, "compile_in_child", compile_in_child)
    monkeypatch.setattr(robustness, "REDRAW_S", 0.0)  # every finished block is shown
    for name in CONTROLLERS:  # the others' kernels in this process (from the cache)
        if name != "ntsmc":
            batch_runner.load_kernel(robustness_base(name))
    yield compiled
    compiled.set()


def robustness_base(name: str) -> SimulationConfig:
    return SimulationConfig(controller=name).with_values(SHORT)


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_a_monte_carlo_says_it_waits_for_a_compile_while_the_other_laws_plants_finish(
    page, ntsmc_compiling
):
    tab, session, _ = page
    session.robustness.plants.value = 10
    tab.get_by_role("tab", name="Robustness").click(force=True)
    tab.get_by_text("Monte Carlo", exact=True).click(force=True)
    status = STATUS.format("robustness-status")
    # The other laws' plants are shown while NTSMC's kernel compiles: the line says so.
    tab.wait_for_function(f"{status}.startsWith('running')", timeout=WAIT_MS)
    text = tab.evaluate(status)
    assert "running: 0 of 10 plants per controller" in text
    assert "compiling the batch kernel of NTSMC (once per install or law, 20-45 s)" in text, text
    ntsmc_compiling.set()
    tab.wait_for_function(f"{status}.startsWith('done')", timeout=WAIT_MS)
    assert "compiling" not in tab.evaluate(status)
    session.robustness.enabled.value = False


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_tuning_status_names_each_law_by_its_title(page):
    tab, session, _ = page
    session.tuning.trials.value = 8
    tab.get_by_role("tab", name="Tuning").click(force=True)
    tab.get_by_role("button", name="Start tuning").dispatch_event("click")
    status = STATUS.format("tuning-status")
    tab.wait_for_function(f"{status}.startsWith('done')", timeout=WAIT_MS)
    text = tab.evaluate(status)
    for name in CONTROLLERS:
        assert f"{CONTROLLER_NAMES[name]} front of" in text, text
    assert "ANTSMC front" not in text.replace("Proposed ANTSMC front", "")


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_a_new_tabs_first_run_served_from_the_cache_says_so(page):
    tab, session, dashboard = page
    other = tab.context.browser.new_page(viewport={"width": 1600, "height": 1000})
    try:
        other.goto(f"http://127.0.0.1:{dashboard.port}")
        status = STATUS.format("sim-status")
        other.wait_for_function(f"{status}.startsWith('done')", timeout=WAIT_MS)
        assert other.evaluate(status).startswith(f"done: {len(CONTROLLERS)} runs from the cache")
    finally:
        other.close()


def test_a_run_partly_from_the_cache_says_how_many_and_its_time():
    results = {
        name: SimpleNamespace(controller=name, status="ok", alarm_names=()) for name in CONTROLLERS
    }
    assert done_text(results, 0.314, ("smc",)) == "done: 3 runs in 0.31 s (1 from the cache)"
    assert done_text(results, 0.0, CONTROLLERS) == "done: 3 runs from the cache"
    assert done_text(results, 0.314) == "done: 3 runs in 0.31 s"
