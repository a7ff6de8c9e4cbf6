"""The robustness and tuning panels: driven from Python on a FakeClient (bands computed
from real plant runs and drawn, cancelled by a newer change; a tiny tuning job whose
front is shown and loads into the sliders), then once each in headless Chromium with a
screenshot in test-output/."""

from __future__ import annotations

import gc
import math
import time
import weakref
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page
from fakes import IDLE_TIMEOUT, FakeClient, fake_tab

import sims
from app.panels import robustness
from app.panels import tuning as tuning_module
from app.panels.robustness import BAND_HIGH, nominal_edges
from app.runtime.background import JobRunner
from app.session import Session
from app.views.plots import envelope
from sims.paper.robustness import PLANT_SPREAD
from sims.study.sweep import monte_carlo_plants
from sims.study.tune import OBJECTIVES

SHORT = {"duration": 1.0, "window_start": 0.2, "mismatch.mass_error": 0.2, "mismatch.payload": 2.0}


@pytest.fixture
def tab(server):
    with fake_tab(server, threads=8, autoplay=False) as session:
        yield session


def short(tab: Session, **values) -> None:
    assert tab.apply_config(tab.config.with_values({**SHORT, **values}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)


def test_bands_are_the_plants_quantiles_and_are_drawn_on_the_error_plot(tab):
    short(tab)
    tab.view_controls.set_view(quantity="Error", log_error=True)
    assert tab.charts.handles[0].bands is None  # off by default
    tab.robustness.plants.value = 10
    tab.robustness.enabled.value = True
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    band_set = tab.charts.bands_of(tab.results)
    assert band_set is not None and band_set.plants == dict.fromkeys(sims.CONTROLLERS, 10)

    # The worst plant's envelope, from the same plants run one by one.
    edges = nominal_edges(tab.results)
    peaks = []
    base = tab.robustness.plant_base(tab.config)
    for plant in monte_carlo_plants(base.with_values({"controller": "smc"}), 10):
        run = sims.simulate(plant)
        pairs = envelope(run.time, run.tracking_error[:, 0], edges).reshape(-1, 2)
        peaks.append(np.fmax(np.abs(pairs[:, 0]), np.abs(pairs[:, 1])))
    band = band_set.bands[("smc", "Error log")]
    np.testing.assert_allclose(band.worst_high[0], np.nanmax(peaks, axis=0), rtol=1e-6)
    np.testing.assert_allclose(band.high[0], np.nanquantile(peaks, BAND_HIGH, axis=0), rtol=1e-6)
    assert np.all(band.low <= band.high) and np.all(band.high <= band.worst_high)

    # Drawn: a shaded band between two added series per controller.
    handle = tab.charts.handles[0]
    assert len(handle.bands) == 3
    for fill in handle.bands:
        upper, lower = fill["series"]
        assert "p95" in handle.series[upper]["label"] and "p5" in handle.series[lower]["label"]
    assert len(handle.data) == len(handle.series)
    table = tab.robustness._table.content
    assert "robustness-table" in table and "30 of 30 plant runs" in table
    assert "done: 10 of 10" in tab.robustness._status.content

    # Off again: the bands go.
    tab.robustness.enabled.value = False
    assert tab.charts.handles[0].bands is None


def test_the_bands_spread_as_the_figures_do_by_default_and_say_so(tab, monkeypatch):
    drawn = []
    real = robustness.run_blocks

    def recording(pool, turns, blocks, **options):
        drawn.append([config for block in blocks for config in block])
        return real(pool, turns, blocks, **options)

    monkeypatch.setattr(robustness, "run_blocks", recording)
    assert tab.apply_config(tab.config.with_values({"duration": 1.0, "window_start": 0.2}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    assert tab.config.mismatch.mass_error == 0 and tab.config.mismatch.payload == 0
    tab.robustness.plants.value = 10
    tab.robustness.enabled.value = True
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    # The plants `python -m sims figures` draws around the same settings.
    figures_base = tab.config.with_values(PLANT_SPREAD)
    expected = monte_carlo_plants(figures_base.with_values({"controller": "antsmc"}), 10)
    (first,) = drawn
    assert [c for c in first if c.controller == "antsmc"] == expected
    payloads = [c.mismatch.payload for c in first]
    assert 0 < min(payloads) < max(payloads) < PLANT_SPREAD["mismatch.payload"]
    spread = tab.robustness._spread_text.content
    assert "link masses ±20 %, inertias ±20 %, payload 0-5 kg" in spread

    # The tab's spread is its own: none at all leaves only the disturbance and noise.
    for slider in tab.robustness.spread.values():
        slider.value = 0.0
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    assert "link masses ±0 %, inertias ±0 %, payload 0-0 kg" in tab.robustness._spread_text.content
    assert all(c.mismatch.payload == 0 and c.mismatch.mass_error == 0 for c in drawn[-1])


def test_the_first_monte_carlo_says_it_waits_for_the_batch_kernels(tab, monkeypatch):
    from sims.batch import runner as batch_runner

    said = []
    monkeypatch.setattr(batch_runner, "_loaded", set())  # as in a process's first
    monkeypatch.setattr(batch_runner, "kernel_cached", lambda config, math="vector": True)
    monkeypatch.setattr(
        robustness,
        "run_blocks",
        lambda *args, **options: said.append(tab.robustness._status.content),
    )
    assert tab.apply_config(tab.config.with_values({"duration": 1.0, "window_start": 0.2}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    tab.robustness.plants.value = 10
    tab.robustness.enabled.value = True
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    assert said[-1].endswith(
        "0 of 10 plants per controller · loading the batch kernel of "
        "Proposed ANTSMC, SMC, NTSMC</div>"
    )  # from numba's cache
    batch_runner._loaded.update(("vector", name) for name in ("antsmc", "smc", "ntsmc"))
    tab.robustness.plants.value = 20
    time.sleep(0.05)
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    assert "loading" not in said[-1] and "0 of 20 plants" in said[-1]
    tab.robustness.enabled.value = False


def test_a_newer_change_cancels_the_bands_and_they_restart_for_it(tab, monkeypatch):
    calls, starts = [], []
    real = robustness.run_blocks

    def recording(pool, turns, blocks, **options):
        starts.append(blocks[0][0].antsmc.g0)
        started = time.monotonic()
        results = real(pool, turns, blocks, **options)
        calls.append(
            (
                blocks[0][0].antsmc.g0,
                sum(len(block) for block in blocks),
                sum(len(runs) for runs in results if runs is not None),
                time.monotonic() - started,
            )
        )
        return results

    monkeypatch.setattr(robustness, "run_blocks", recording)
    short(tab, duration=20.0)
    tab.robustness.plants.value = 500  # 1500 runs of 20 s: far longer than the test waits
    tab.robustness.enabled.value = True
    deadline = time.monotonic() + IDLE_TIMEOUT
    while tab.charts.bands_of(tab.results) is None and time.monotonic() < deadline:
        time.sleep(0.05)  # the first bands are published
    assert tab.charts.bands_of(tab.results) is not None
    tab.controls.handle("antsmc.g0").value = 33.0
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    deadline = time.monotonic() + IDLE_TIMEOUT
    while len(calls) < 1 and time.monotonic() < deadline:
        time.sleep(0.05)
    first_g0, total, done, seconds = calls[0]
    assert first_g0 != 33.0 and total == 1500 and 0 < done < total
    # The bands of the new run start after its nominal result is shown: wait for that
    # (a fresh CI run once stopped the panel first and saw no second Monte Carlo).
    while len(starts) < 2 and time.monotonic() < deadline:
        time.sleep(0.05)
    tab.robustness.enabled.value = False  # stops the second Monte Carlo too
    assert tab.robustness.wait_idle(IDLE_TIMEOUT)
    assert [call[0] for call in calls] == [first_g0, 33.0]
    assert calls[1][2] < 1500


def test_a_tiny_tuning_job_shows_its_front_and_a_point_loads_into_the_sliders(tab):
    short(tab)
    tuning = tab.tuning
    tuning.controller.value = "SMC"
    tuning.trials.value = 8
    tuning.start()
    time.sleep(0.05)
    assert tuning.wait_idle(IDLE_TIMEOUT)
    front = tuning.fronts()["smc"]
    assert front and "done" in tuning._status.content
    values = np.array([p.values for p in front])
    assert sims.study.pareto.non_dominated(values).all()
    # Drawn: x is log10 max |e|, the SMC front is the series after x.
    data = tuning.chart.data
    shown = np.isfinite(data[2])
    assert shown.sum() == len(front)
    np.testing.assert_allclose(sorted(data[0][shown]), sorted(np.log10(values[:, 0])))
    assert np.isfinite(data[4]).sum() == 1 and np.isfinite(data[5]).sum() == 1  # markers
    assert len(tuning.choice.options) == len(front) + 1

    # Choosing a point (as the browser does) loads its gains and reruns.
    label = tuning.choice.options[-1]
    point = front[-1]
    assert point.label == label
    runs = tab.runs_shown
    tuning.choice.value = label
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    for name, value in point.params.items():
        assert tab.controls.read(name) == pytest.approx(value)
        assert tab.config.get(name) == pytest.approx(value)
    assert tab.runs_shown == runs + 1
    assert tab.results["smc"].config.smc == tab.config.smc


def test_tuning_takes_the_cli_objectives_and_torque_bound(tab, monkeypatch):
    short(tab)
    specs = []
    real = tuning_module.tune

    def recording(spec, **options):
        specs.append(spec)
        return real(spec, **options)

    monkeypatch.setattr(tuning_module, "tune", recording)
    tuning = tab.tuning
    tuning.controller.value = "SMC"
    tuning.trials.value = 8
    tuning.objectives.value = "max |e| + chattering + peak |τ| over 0-0.5 s"
    bound = 400.0
    tuning.max_torque.value = bound
    tuning.start()
    time.sleep(0.05)
    assert tuning.wait_idle(IDLE_TIMEOUT)
    (spec,) = specs
    assert spec.objectives == OBJECTIVES and spec.max_torque == bound  # as sims tune's
    front = tuning.fronts()["smc"]
    assert front and "done" in tuning._status.content
    assert all(len(p.values) == 3 and "peak |τ| over 0-0.5 s" in p.label for p in front)
    assert sims.study.pareto.non_dominated(np.array([p.values for p in front])).all()
    for point in front:  # every point shown keeps the bound over the whole run
        run = sims.simulate(tab.config.with_values({"controller": "smc", **point.params}))
        assert np.abs(run.torque).max() <= bound
    assert "peak |τ| over 0-0.5 s" in tuning.chart.title

    tuning.max_torque.value = 1.0  # below any run's peak: no point is feasible
    tuning.start()
    time.sleep(0.05)
    assert tuning.wait_idle(IDLE_TIMEOUT)
    assert specs[-1].max_torque == 1.0 and tuning.fronts().get("smc", []) == []


@pytest.mark.parametrize(
    "bound, says",
    [
        (-5.0, "--max-torque: must be a positive number"),
        (math.inf, "--max-torque: must be a positive number"),
    ],
)
def test_a_bad_torque_bound_is_refused_in_one_line(tab, bound, says):
    tab.tuning.max_torque.value = bound
    tab.tuning.start()
    assert not tab.tuning.busy
    assert says in tab.tuning._status.content and "cannot start" in tab.tuning._status.content


def test_closing_the_tab_cancels_its_tuning_job(server):
    executor = ThreadPoolExecutor(max_workers=8)
    session = Session(FakeClient(server), executor, autoplay=False)
    try:
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        session.tuning.trials.value = 500
        session.tuning.start()
        time.sleep(0.3)
        assert session.tuning.busy
        started = time.monotonic()
        session.close()
        assert not session.tuning._runner._thread.is_alive()
        assert time.monotonic() - started < 5.0
    finally:
        executor.shutdown(wait=True)
        server.gui.reset()


def test_a_panels_thread_starts_with_its_first_job(server):
    # A thread's start waits for the new thread to take the interpreter's lock; a tab's
    # build, under a room of tabs opening, waited behind every busy thread for each.
    executor = ThreadPoolExecutor(max_workers=8)
    session = Session(FakeClient(server), executor, autoplay=False)
    try:
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        runner = session.tuning._runner
        assert not runner._thread.is_alive()
        assert runner.wait_idle(0.0) and not runner.busy
        session.tuning.trials.value = 500
        session.tuning.start()
        assert runner._thread.is_alive()
    finally:
        session.close()
        executor.shutdown(wait=True)
        server.gui.reset()
    assert not runner._thread.is_alive()


def test_a_runner_closed_before_any_job_never_starts_its_thread():
    runner = JobRunner("never-used")
    runner.close()
    runner.start(lambda stopped: None)  # refused once closed
    assert not runner._thread.is_alive() and runner._thread.ident is None


# --- In headless Chromium -----------------------------------------------------------


@pytest.fixture(scope="module")
def page():
    with dashboard_page(autoplay=False) as (tab, session, _):
        yield tab, session


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_robustness_bands_in_the_browser(page):
    tab, session = page
    OUTPUT.mkdir(exist_ok=True)
    assert session.apply_config(
        session.config.with_values(
            {
                "duration": 5.0,
                "window_start": 1.0,
                "mismatch.mass_error": 0.2,
                "mismatch.payload": 3.0,
            }
        )
    )
    assert session.worker.wait_idle(WAIT_MS / 1000)
    # force: a plain click would wait for the busy page (software WebGL) to hold still.
    tab.get_by_role("tab", name="Robustness").click(force=True)
    tab.get_by_text("Monte Carlo", exact=True).click(force=True)
    tab.wait_for_function(
        "document.querySelector('#robustness-status')?.textContent.startsWith('done')",
        timeout=WAIT_MS,
    )
    tab.get_by_role("tab", name="Plots").click(force=True)
    tab.get_by_role("button", name="Error").dispatch_event("click")
    tab.get_by_text("log |e|").dispatch_event("click")
    tab.wait_for_selector("#robustness-table", timeout=WAIT_MS)
    tab.wait_for_timeout(1500)
    tab.screenshot(path=OUTPUT / "panels_robustness_bands.png")
    assert session.robustness.enabled.value and session.view.log_error  # set by the page
    assert len(session.charts.handles[0].bands) == 3
    assert "diverged" in tab.inner_text("#robustness-table")


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_tuning_front_in_the_browser(page):
    tab, session = page
    OUTPUT.mkdir(exist_ok=True)
    session.tuning.trials.value = 12
    tab.get_by_role("tab", name="Tuning").click(force=True)
    tab.get_by_role("button", name="Start tuning").dispatch_event("click")
    tab.wait_for_function(
        "document.querySelector('#tuning-status')?.textContent.startsWith('done')", timeout=WAIT_MS
    )
    assert all(session.tuning.fronts()[name] for name in sims.CONTROLLERS)
    tab.wait_for_timeout(1500)
    tab.screenshot(path=OUTPUT / "panels_tuning_front.png")


def test_a_finished_background_job_is_not_kept_while_the_runner_waits():
    # A job closes over its results (a Monte Carlo's nominal run: about 12 MB).
    class Results:
        pass

    held = Results()
    gone = weakref.ref(held)
    runner = JobRunner("test-runner")
    try:
        runner.start(lambda stopped, held=held: None)
        del held
        assert runner.wait_idle(10.0)
        gc.collect()
        assert gone() is None
    finally:
        runner.close()


def test_the_band_cache_recomputes_only_the_controllers_with_new_plants(monkeypatch):
    rng = np.random.default_rng(3)

    def plant() -> dict:
        return {q: np.sort(rng.normal(size=(3, 4, 2)), axis=-1) for q in ("Error", "Torque")}

    extremes = {"smc": [plant(), plant()], "antsmc": [plant()], "ntsmc": []}
    computed = []
    real = robustness.band_of
    monkeypatch.setattr(
        robustness,
        "band_of",
        lambda values, magnitude: computed.append(len(values)) or real(values, magnitude),
    )
    cache = robustness.BandCache()
    first = cache.of(extremes, lambda: False)
    assert sorted(computed) == [1, 1, 1, 2, 2, 2] and {name for name, _ in first} == {
        "smc",
        "antsmc",
    }
    extremes["antsmc"].append(plant())
    computed.clear()
    second = cache.of(extremes, lambda: False)
    assert computed == [2, 2, 2]  # antsmc's three bands; smc's kept
    assert second[("smc", "Error")] is first[("smc", "Error")]
    expected = real([p["Torque"] for p in extremes["antsmc"]], False)
    np.testing.assert_array_equal(second[("antsmc", "Torque")].high, expected.high)
    extremes["smc"].append(plant())
    assert cache.of(extremes, lambda: True) is None  # stale: nothing computed


def _blocks(n_blocks: int, duration: float = 0.3) -> list[list]:
    """Blocks of two SMC plants each, as the panel makes them."""
    from sims.presets import paper_case_1

    base = paper_case_1().with_values(
        {"controller": "smc", **SHORT, "duration": duration, "window_start": 0.1}
    )
    plants = monte_carlo_plants(base, 2 * n_blocks)
    return [plants[i : i + 2] for i in range(0, len(plants), 2)]


def test_a_block_loads_its_kernel_before_it_takes_a_cpu_turn(monkeypatch):
    from app.runtime import background
    from app.runtime.fair_share import Turns

    turns = Turns(1)
    busy_while_loading = []
    real = background.load_batch_kernel

    def loading(config, stopped):
        busy_while_loading.append(turns.busy)
        real(config, stopped)

    monkeypatch.setattr(background, "load_batch_kernel", loading)
    blocks = _blocks(1)
    with ThreadPoolExecutor(2) as pool:
        runs = background.run_blocks(pool, turns, blocks, stopped=lambda: False,
                                     bucket_edges=nominal_edges({"smc": sims.simulate(
                                         blocks[0][0])}))  # fmt: skip
    assert busy_while_loading == [0]  # no turn held through a compile
    assert runs[0] is not None and all(run.extremes is not None for run in runs[0])


def test_run_blocks_starts_no_block_after_a_stop():
    from app.runtime import background
    from app.runtime.fair_share import Turns

    blocks = _blocks(4, duration=3.0)
    finished = []
    with ThreadPoolExecutor(2) as pool:
        runs = background.run_blocks(pool, Turns(2), blocks, stopped=lambda: len(finished) > 0,
                                     on_block=lambda index, block: finished.append(index),
                                     in_flight=1)  # fmt: skip
    assert finished == [0] and runs[0] is not None and runs[1:] == [None, None, None]
