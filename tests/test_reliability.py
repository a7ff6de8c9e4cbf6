"""The dashboard under stress, driven over real websockets on loopback: slider storms,
many tabs, heavy settings beside small ones, dropped connections, refused input, and a
crash inside one simulation.

Tabs are `bench.tab.Tab`s: headless viser clients that speak the browser's wire
protocol (see `bench.viser_client`), so every change below crosses a real websocket and
viser's message handling. The server runs in this process, so the tests also read its
sessions, workers and threads. `sims.simulate` (what the worker calls) is wrapped by a
spy that records each call; one test makes it raise.

Bounds are structural (who waits for whom, how many runs, what is left over), not
machine speed: the machine is shared and noisy. The figures (runs started, latencies,
memory) are printed and written to test-output/reliability.json.
"""

from __future__ import annotations

import asyncio
import contextlib
import ctypes
import gc
import inspect
import json
import math
import random
import socket
import threading
import time
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from chromium import chromium_browser

import sims
from app import server as app_server
from app.runtime import limits
from app.runtime.result_cache import ResultCache
from app.runtime.worker import SimulationWorker
from app.server import Dashboard, LocalViserServer
from app.session import Session
from app.views.summary import metrics_html
from bench.load_clients import rss_bytes, run_load
from bench.tab import GAIN, Tab
from bench.viser_client import ViserClient

pytestmark = [
    # A tab's last frames race its disconnect; viser warns and drops them.
    pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning"),
]

WAIT_S = 120.0  # generous: a noisy 2-core machine
OUTPUT = Path(__file__).resolve().parent.parent / "test-output"
FIGURES: dict[str, dict] = {}
MIB = 1024 * 1024
# Heavy settings: 200,000 steps per controller, half the dashboard's largest run
# (app.runtime.limits.MAX_STEPS) and ten times paper Case 1's, yet quick enough for the suite.
HEAVY = sims.preset("paper_case_1").with_values({"duration": 100.0, "dt": 5e-4})
UPLOAD = "Load config (JSON)"


# --- Fixtures and helpers -----------------------------------------------------------------


@pytest.fixture(scope="module", autouse=True)
def figures():
    yield FIGURES
    OUTPUT.mkdir(exist_ok=True)
    (OUTPUT / "reliability.json").write_text(json.dumps(FIGURES, indent=2))


@pytest.fixture(scope="module")
def dashboard():
    # Three simulation threads, as on this 2-core machine (the app's default is
    # max(3, cores)): one run fills the pool, which is what the fairness test needs.
    instance = Dashboard("127.0.0.1", 0, sim_threads=3, verbose=False)
    asyncio.run(_open_and_close(instance))  # the kernel is loaded before any test times it
    yield instance
    instance.close()


async def _open_and_close(dashboard: Dashboard) -> None:
    tab = await Tab.open(url(dashboard), timeout=WAIT_S)
    await tab.close()
    await until(lambda: not dashboard.sessions, "the first session to close")


def url(dashboard: Dashboard) -> str:
    return f"ws://127.0.0.1:{dashboard.port}"


def run(coroutine):
    return asyncio.run(asyncio.wait_for(coroutine, 3 * WAIT_S))


async def open_tab(dashboard: Dashboard) -> tuple[Tab, Session]:
    """A tab with its first runs shown, and its session on the server."""
    known = set(dashboard.sessions)
    tab = await Tab.open(url(dashboard), timeout=WAIT_S)
    (client_id,) = set(dashboard.sessions) - known
    return tab, dashboard.sessions[client_id]


async def until(predicate, what: str, timeout: float = WAIT_S) -> None:
    """Poll a server-side condition from the test's event loop."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        await asyncio.sleep(0.02)


def alive_after_collection(refs: list[weakref.ref]) -> list[str]:
    """The kinds of the objects still alive, after a garbage collection, of `refs`."""
    gc.collect()
    return [type(ref()).__name__ for ref in refs if ref() is not None]


async def idle(session: Session) -> None:
    """The tab's run and its panels' background runs are done (memory is measured then:
    a run in flight holds its arrays)."""
    assert await asyncio.to_thread(session.wait_idle, WAIT_S)


def session_threads(session: Session) -> list[threading.Thread]:
    return [session.worker._thread]


def tab_threads() -> set[threading.Thread]:
    """Live threads that belong to sessions (one worker each; the playback clock and the
    simulation pool are the dashboard's)."""
    return {t for t in threading.enumerate() if t.name.startswith("simulation-worker")}


def trimmed_rss(dashboard: Dashboard) -> int:
    """Resident memory once the dashboard's result cache is emptied (it keeps a bounded
    number of finished runs on purpose: it is not what a leak check is about), garbage
    is collected and glibc has handed freed heap pages back (without the trim, RSS keeps
    freed arrays and says nothing about leaks)."""
    dashboard.cache.clear()
    gc.collect()
    with contextlib.suppress(OSError, AttributeError):  # not glibc: RSS is less tight
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    return rss_bytes()


@dataclass
class Call:
    config: sims.SimulationConfig
    started: float
    ended: float | None = None
    status: str | None = None  # "ok", "diverged", "cancelled", or "raised"


class SimulateSpy:
    """Stands in for `sims.simulate`: runs the real one, recording every call."""

    def __init__(self, real, fail_g0: float | None = None):
        self.real, self.fail_g0 = real, fail_g0
        self.calls: list[Call] = []
        self._lock = threading.Lock()

    def __call__(self, config, progress=None, cancel=None):
        call = Call(config, time.perf_counter())
        with self._lock:
            self.calls.append(call)
        try:
            if config.antsmc.g0 == self.fail_g0:
                call.status = "raised"
                raise RuntimeError("injected fault in the kernel")
            result = self.real(config, progress, cancel)
            call.status = result.status
            return result
        finally:
            call.ended = time.perf_counter()

    def of(self, **values) -> list[Call]:
        """Calls whose config has these values (dotted names as keyword-safe `__`)."""
        with self._lock:
            calls = list(self.calls)
        return [
            c
            for c in calls
            if all(c.config.get(k.replace("__", ".")) == v for k, v in values.items())
        ]

    def in_flight(self) -> int:
        with self._lock:
            return sum(c.ended is None for c in self.calls)


@pytest.fixture
def spy(monkeypatch):
    instance = SimulateSpy(sims.simulate)
    monkeypatch.setattr(sims, "simulate", instance)
    return instance


def shown_metrics(tab: Tab) -> str:
    """The metrics table the tab received."""
    (widget,) = [
        w
        for w in tab.client.widgets.values()
        if 'id="metrics-table"' in str(w.props.get("content", ""))
    ]
    return widget.props["content"]


def assert_shows_a_direct_run_of(tab: Tab, session: Session, config: sims.SimulationConfig) -> None:
    """The session's results, and the metrics table its tab shows, are those of a
    direct `sims` run of `config`."""
    assert session.config == config
    direct = sims.simulate_all(config)
    for name, result in direct.items():
        assert session.results[name].config == result.config
        # The same kernel on the same config: equal to the last bit.
        np.testing.assert_array_equal(
            session.results[name].metrics.rms_error, result.metrics.rms_error
        )
    assert shown_metrics(tab) == metrics_html(direct)


# --- Slider storm -------------------------------------------------------------------------

STORM_PARAMETERS = {  # parameter: (low, high) of the random values the storm sets
    "antsmc.g0": (5.0, 60.0),
    "antsmc.gamma": (0.1, 0.9),
    "antsmc.upsilon": (5.0, 60.0),
    "smc.c": (0.5, 8.0),
}


def storm(session: Session, changes: int, *, seed: int, pause_s: float = 0.005) -> dict:
    """Set `changes` random widget values, one every `pause_s` (a browser sends at most
    one every 50 ms); return the last value set per parameter."""
    rng = random.Random(seed)
    names = list(STORM_PARAMETERS)
    last = {}
    for i in range(changes):
        name = names[i % len(names)]
        value = round(rng.uniform(*STORM_PARAMETERS[name]), 3)
        session.controls.handle(name).value = value
        last[name] = value
        time.sleep(pause_s)
    return last


def max_runs_for(elapsed_s: float) -> int:
    """At most one run starts per `max_settle_s` while requests keep coming (see
    `SimulationWorker._take_request`), plus the first and the last."""
    settle = inspect.signature(SimulationWorker).parameters["max_settle_s"].default
    return math.ceil(elapsed_s / settle) + 2


def test_a_slider_storm_costs_few_runs_shows_the_last_settings_and_leaves_nothing(
    dashboard, monkeypatch
):
    produced = []  # a weak reference to every result the storm's runs made

    def recording(config, progress=None, cancel=None):
        result = simulate(config, progress, cancel)
        produced.append(weakref.ref(result))
        return result

    simulate = sims.simulate

    async def scenario():
        threads_before = tab_threads()
        tab, session = await open_tab(dashboard)
        # A first, smaller storm warms what grows once: allocator pools, viser's
        # message buffers, the widened slider ranges.
        await asyncio.to_thread(storm, session, 50, seed=1)
        await idle(session)
        rss_before = trimmed_rss(dashboard)
        worker = session.worker
        requests, started, finished = worker.requests, worker.runs_started, worker.runs_finished

        monkeypatch.setattr(sims, "simulate", recording)
        t0 = time.perf_counter()
        last = await asyncio.to_thread(storm, session, 300, seed=2)
        elapsed = time.perf_counter() - t0
        await idle(session)
        monkeypatch.setattr(sims, "simulate", simulate)
        rss_after = trimmed_rss(dashboard)  # the result cache emptied, garbage collected
        runs = worker.runs_started - started

        assert worker.requests - requests == 300
        assert runs <= max_runs_for(elapsed), (runs, elapsed)
        await tab.client.wait_for(lambda: tab.status.runs == session.runs_shown, WAIT_S)
        assert tab.status.text.startswith("done: 3 runs in")
        assert tab.widget(GAIN).value == last["antsmc.g0"]
        assert_shows_a_direct_run_of(tab, session, sims.preset("paper_case_1").with_values(last))
        # Of all the storm's results, only those the tab shows or keeps on purpose live:
        # the current runs (also the Paper tab's nominal ones) and the run history's.
        # (RSS is reported, not asserted: with constant live results it moved by -10 to
        # +17 MiB from one storm to the next here, and by +41 MiB in a fresh CI process.)
        kept = {id(r) for r in session.results.values()}
        kept |= {id(r) for e in session.history.history.entries for r in e.results.values()}
        alive = [ref() for ref in produced if ref() is not None]
        assert produced and [r for r in alive if id(r) not in kept] == []
        del alive

        await tab.close()
        await until(lambda: session not in dashboard.sessions.values(), "the session to close")
        await until(
            lambda: not any(t.is_alive() for t in session_threads(session)),
            "the session's threads to end",
        )
        assert tab_threads() <= threads_before
        FIGURES["storm_python"] = {
            "changes": 300,
            "seconds": elapsed,
            "runs_started": runs,
            "runs_finished": worker.runs_finished - finished,
            "runs_bound": max_runs_for(elapsed),
            "results_made": len(produced),
            "rss_before_mib": rss_before / MIB,
            "rss_after_mib": rss_after / MIB,
        }
        print(
            f"storm: 300 changes in {elapsed:.2f} s started {runs} runs; RSS "
            f"{rss_before / MIB:.1f} -> {rss_after / MIB:.1f} MiB"
        )

    run(scenario())


# --- Many clients ------------------------------------------------------------------------


def test_ten_tabs_changing_gains_at_once_each_get_their_own_results(dashboard, monkeypatch):
    snapshots = []  # each session as it closes: what it ran and what it shows
    kept = []  # weak references to each closed session and the results it showed
    close = Session.close

    def recording_close(session):
        shown = {r.config.antsmc.g0 for r in session.results.values()}
        snapshots.append(
            (session.config, shown, session.worker.runs_started, session.worker.runs_cancelled)
        )
        kept.extend(weakref.ref(o) for o in (session, *session.results.values()))
        close(session)

    # A first, smaller round warms what grows once: the simulation pool and viser's
    # callback pool start threads as tabs need them (from 8 threads to 21 here, +26 MiB
    # with their malloc arenas; later rounds add 1-3 MiB), which is not a leak.
    run(run_load(url(dashboard), 10, changes=1, timeout=WAIT_S))
    run(until(lambda: not dashboard.sessions, "the warm-up tabs to close"))
    monkeypatch.setattr(Session, "close", recording_close)
    threads_before = tab_threads()
    rss_before = trimmed_rss(dashboard)
    report = run(run_load(url(dashboard), 10, changes=3, timeout=WAIT_S, rss=rss_bytes))
    summary = report.summary()
    print(report.describe())

    assert summary["failed_tabs"] == []
    assert summary["results"] == 30
    assert all(tab.final_status.startswith("done: 3 runs in") for tab in report.tabs)
    run(until(lambda: len(snapshots) == 10 and not dashboard.sessions, "the sessions to close"))
    # Each tab waited for each result: one run per change plus the first, none wasted,
    # and what each session showed last is its own last setting.
    assert sorted(config.antsmc.g0 for config, *_ in snapshots) == sorted(
        tab.values[-1] for tab in report.tabs
    )
    for config, shown, runs_started, runs_cancelled in snapshots:
        assert (runs_started, runs_cancelled) == (1 + 3, 0)
        assert shown == {config.antsmc.g0}
    run(until(lambda: tab_threads() <= threads_before, "the tabs' threads to end"))
    # Ten closed tabs that kept their results would hold 10 x 12 MB. What is asserted is
    # that none is kept: every session and every result it showed is freed by the garbage
    # collector (a session is a cycle: its widgets' callbacks point back at it). The check
    # collects until they are gone, because a session is still held for a moment after
    # its close() returns, by the frames that called it (the dashboard's `_disconnect` and
    # the recording wrapper above): a collection in that moment leaves its cycle for the
    # next one. (A CI run saw one session and its results alive after a single
    # collection; sleeping 0.3 s after `close(session)` above makes that happen every
    # time.) A leaked session never goes, and the wait ends in a failure.
    dashboard.cache.clear()  # it keeps recent results on purpose (see trimmed_rss)
    run(
        until(
            lambda: not alive_after_collection(kept),
            "the closed sessions and their results to be freed",
        )
    )
    rss_after = trimmed_rss(dashboard)
    # The resident size is reported, not asserted: in full-suite runs from a fresh clone it
    # grew by 47-71 MiB over this round (with and without a warm-up round) while in a
    # process of its own the same round adds 1-3 MiB after the first; the freed objects
    # above say the growth is not these tabs (the allocator's, not found further).
    FIGURES["load_10"] = {
        **summary,
        "rss_before_mib": rss_before / MIB,
        "rss_after_closed_mib": rss_after / MIB,
    }
    print(f"10 tabs: RSS {rss_before / MIB:.0f} -> {rss_after / MIB:.0f} MiB after closing")


def test_a_heavy_tab_delays_a_small_one_by_at_most_the_run_already_in_the_pool(
    dashboard, spy, monkeypatch
):
    # The tabs' own runs, not the Paper tab's background runs of the other case.
    nominal = HEAVY.case
    # Every g0 change runs all three controllers, as a change of a setting they share
    # does: with the cache, the SMC's and the NTSMC's runs of the heavy tab would come
    # from its first heavy run (they do not depend on g0), and it would not fill the pool.
    monkeypatch.setattr(dashboard, "cache", ResultCache(capacity_bytes=0))

    submitted: list[tuple[str, float]] = []  # (controller, g0) of each run, as submitted
    submit = dashboard.pool.submit

    def recording_submit(fn, *args, **kwargs):
        config = args[3]  # run_in_turns(turns, priority, simulate, config, ...)
        if config.case == nominal:
            submitted.append((config.controller, config.antsmc.g0))
        return submit(fn, *args, **kwargs)

    monkeypatch.setattr(dashboard.pool, "submit", recording_submit)

    async def scenario():
        heavy, heavy_session = await open_tab(dashboard)
        small, small_session = await open_tab(dashboard)
        alone = await small.change(GAIN, 16.0)

        runs = heavy.status.runs
        await heavy.client.upload(heavy.widget(UPLOAD).uuid, "heavy.json", HEAVY.to_json().encode())
        await heavy.client.wait_for(lambda: heavy.status.runs > runs, WAIT_S)
        assert heavy_session.config == HEAVY
        heavy_s = heavy_session.worker.last_run_s

        # A: the heavy tab's run fills the pool; the small tab asks.
        runs = heavy.status.runs
        await heavy.set(GAIN, 20.0)
        await until(
            lambda: len(spy.of(antsmc__g0=20.0, case=nominal)) == 3, "the heavy run to start"
        )
        waited = await small.change(GAIN, 21.0)
        await heavy.client.wait_for(lambda: heavy.status.runs > runs, WAIT_S)
        heavy_a = spy.of(antsmc__g0=20.0, case=nominal)
        small_a = spy.of(antsmc__g0=21.0, case=nominal)
        assert {c.status for c in heavy_a + small_a} == {"ok"}
        # A freed pool thread takes the small run's first task at once: 0.25 s covers
        # the hand-off on a loaded machine and is far less than another heavy run.
        assert min(c.started for c in small_a) <= max(c.ended for c in heavy_a) + 0.25

        # B: the heavy tab asks again right after the small one: it does not jump the
        # queue, and the small tab's result does not wait for the new heavy run.
        runs = heavy.status.runs
        await heavy.set(GAIN, 22.0)
        await until(
            lambda: len(spy.of(antsmc__g0=22.0, case=nominal)) == 3, "the heavy run to start"
        )
        small_runs = small_session.worker.runs_started
        small_sent = time.perf_counter()
        await small.set(GAIN, 23.0)
        await until(
            lambda: small_session.worker.runs_started > small_runs, "the small run to be queued"
        )
        await heavy.set(GAIN, 24.0)
        await small.client.wait_for(lambda: small.status.runs > small_runs, WAIT_S)
        small_result = small.status.received_at
        await heavy.client.wait_for(lambda: heavy.status.runs > runs, WAIT_S)
        await idle(heavy_session)
        heavy_b = spy.of(antsmc__g0=24.0, case=nominal)
        assert heavy_session.results["antsmc"].config.antsmc.g0 == 24.0
        assert small_session.results["antsmc"].config.antsmc.g0 == 23.0
        assert small_result < min(c.ended for c in heavy_b)
        # Handed to the pool (its threads FIFO) before the heavy tab's new run: the order
        # of submission, not of the threads' first steps, which the OS may swap (seen: a
        # small run's thread first ran 0.35 s after a heavy one's, at load 10).
        # (the tabs' own controllers: the Paper tab runs the rivals in the background)
        small_runs_b = [(name, 23.0) for name in small_session.results]
        heavy_runs_b = [(name, 24.0) for name in heavy_session.results]
        assert max(map(submitted.index, small_runs_b)) < min(map(submitted.index, heavy_runs_b))
        FIGURES["fairness"] = {
            "heavy_run_s": heavy_s,
            "small_alone_s": alone,
            "small_behind_a_heavy_run_s": waited,
            "small_while_heavy_asks_again_s": small_result - small_sent,
            "pool_threads": dashboard.pool._max_workers,
        }
        print(
            f"fairness: heavy run {heavy_s:.2f} s; small change alone {alone:.2f} s, "
            f"behind a heavy run {waited:.2f} s, while the heavy tab asks again "
            f"{small_result - small_sent:.2f} s"
        )
        await heavy.close()
        await small.close()

    run(scenario())


@pytest.mark.parametrize("how", ["close", "drop"])
def test_a_connection_lost_mid_run_frees_its_work(dashboard, spy, how):
    async def scenario():
        tab, session = await open_tab(dashboard)
        heavy = HEAVY.with_values({"antsmc.g0": 31.0 if how == "close" else 32.0})
        await tab.client.upload(tab.widget(UPLOAD).uuid, "heavy.json", heavy.to_json().encode())
        await until(lambda: len(spy.of(antsmc__g0=heavy.antsmc.g0)) == 3, "the heavy run to start")
        await tab.client.wait_for(lambda: tab.status.text.startswith("running"), WAIT_S)
        lost = time.perf_counter()
        await (tab.close() if how == "close" else tab.drop())
        await until(lambda: session not in dashboard.sessions.values(), "the session to close")
        await until(lambda: spy.in_flight() == 0, "the pool to be free")
        freed = time.perf_counter() - lost
        await until(
            lambda: not any(t.is_alive() for t in session_threads(session)),
            "the session's threads to end",
        )
        calls = spy.of(antsmc__g0=heavy.antsmc.g0)
        assert [c.status for c in calls] == ["cancelled"] * 3
        assert session.worker.runs_cancelled == 1 and session.worker.runs_finished == 1
        assert dashboard.pool._work_queue.empty()
        FIGURES[f"lost_connection_{how}"] = {"pool_free_after_s": freed}
        print(f"connection {how}: pool free {freed:.2f} s later")

    run(scenario())


def test_a_closed_tab_leaves_no_session_results_or_scene_behind(dashboard):
    async def scenario():
        tab, session = await open_tab(dashboard)
        await tab.change(GAIN, 19.0)
        refs = [
            weakref.ref(session),
            weakref.ref(session.results["antsmc"]),
            weakref.ref(session.scene),
            weakref.ref(session.client),
        ]
        await tab.close()
        await until(lambda: session not in dashboard.sessions.values(), "the session to close")
        return refs

    refs = run(scenario())
    dashboard.cache.clear()  # the cache may keep the last results on purpose
    deadline = time.monotonic() + WAIT_S
    while any(ref() is not None for ref in refs):
        assert time.monotonic() < deadline, [type(r()).__name__ for r in refs if r()]
        gc.collect()
        time.sleep(0.1)


# --- Connects and disconnects that race the building of a session --------------------------


@pytest.fixture
def small_dashboard():
    """A dashboard of its own, with room for two tabs: if the races below come back,
    the sessions they leave behind stay out of the shared one."""
    instance = Dashboard("127.0.0.1", 0, sim_threads=3, max_sessions=2, verbose=False)
    yield instance
    instance.close()


def test_a_tab_gone_before_its_session_is_built_leaves_nothing_behind(small_dashboard):
    threads_before = tab_threads()

    async def connect_and_leave():
        client = await ViserClient.connect(url(small_dashboard))
        await client.close()  # a reload: the browser leaves before the controls arrive

    async def scenario():
        await asyncio.gather(*(connect_and_leave() for _ in range(2)))
        # Nothing to poll for: a leaked session appears once built (0.2 to 1 s here).
        await asyncio.sleep(3.0)

    run(scenario())
    assert small_dashboard.sessions == {}
    assert tab_threads() <= threads_before


def test_tabs_connecting_together_beyond_the_limit_get_no_session(small_dashboard):
    async def scenario():
        tabs = await asyncio.gather(*(ViserClient.connect(url(small_dashboard)) for _ in range(4)))
        await asyncio.sleep(3.0)  # every tab has its session or its refusal by then
        built = len(small_dashboard.sessions)
        full = sum(any(n.title == "Dashboard full" for n in t.notifications) for t in tabs)
        for tab in tabs:
            await tab.close()
        return built, full

    built, full = run(scenario())
    assert (built, full) == (2, 2)


def test_a_tab_that_connects_while_the_dashboard_starts_gets_its_session(monkeypatch):
    # viser listens from its constructor on, before the dashboard is whole: a browser that
    # reconnects to a restarted server does so at once. Such a tab got "Could not start"
    # (AttributeError: the dashboard had no kernel warm-up yet) and never a result.
    servers: list[LocalViserServer] = []
    original_init = LocalViserServer.__init__

    def recorded_init(self, **options):
        original_init(self, **options)
        servers.append(self)

    starting, go, connect_called = threading.Event(), threading.Event(), threading.Event()
    original_connect = Dashboard._connect

    def connect(self, client):
        connect_called.set()
        original_connect(self, client)

    class SlowWarmUp(app_server.KernelWarmUp):
        def __init__(self, **options):
            starting.set()  # the server listens; the dashboard is not built yet
            assert go.wait(WAIT_S)
            super().__init__(**options)

    monkeypatch.setattr(LocalViserServer, "__init__", recorded_init)
    monkeypatch.setattr(Dashboard, "_connect", connect)
    monkeypatch.setattr(app_server, "KernelWarmUp", SlowWarmUp)
    built: dict[str, Dashboard] = {}
    starter = threading.Thread(
        target=lambda: built.update(dashboard=Dashboard("127.0.0.1", 0, verbose=False))
    )
    starter.start()

    async def scenario():
        assert await asyncio.to_thread(starting.wait, WAIT_S)
        address = f"ws://127.0.0.1:{servers[-1].get_port()}"
        opening = asyncio.create_task(Tab.open(address, timeout=WAIT_S))
        # Before the fix the tab's session was built (and failed) at once; now it waits
        # for the dashboard, and this wait runs out.
        await asyncio.to_thread(connect_called.wait, 2.0)
        go.set()
        tab = await opening
        titles = [n.title for n in tab.client.notifications]
        await tab.close()
        return titles

    try:
        titles = run(scenario())
    finally:
        go.set()
        starter.join(WAIT_S)
        if "dashboard" in built:
            built["dashboard"].close()
    assert "Could not start" not in titles


def test_an_open_tabs_change_is_not_held_up_by_tabs_opening(monkeypatch):
    # viser runs its connect callbacks and every tab's widget callbacks on one pool of 32
    # threads. A tab opening held its thread for its address's round trip and its turn to
    # be built; with 32 tabs opening at once (here: tabs slow to answer), a change in a tab
    # already open waited until one of them was done.
    slow, release = threading.Event(), threading.Event()
    reading = []
    read_page_url = app_server.read_page_url

    def slow_read(client, *args, **kwargs):
        if slow.is_set():
            reading.append(client.client_id)
            release.wait(WAIT_S)
        return read_page_url(client, *args, **kwargs)

    monkeypatch.setattr(app_server, "read_page_url", slow_read)
    dashboard = Dashboard("127.0.0.1", 0, sim_threads=2, max_sessions=48, verbose=False)

    async def scenario():
        tab = await Tab.open(url(dashboard), timeout=WAIT_S)
        slow.set()
        openers = await asyncio.gather(*(ViserClient.connect(url(dashboard)) for _ in range(40)))
        await until(lambda: len(reading) >= 32, "32 tabs opening")
        try:
            return await tab.change(GAIN, 31.0, timeout=30.0)
        finally:
            release.set()
            for client in openers:
                await client.close()
            await tab.close()

    try:
        assert run(scenario()) < 30.0
    finally:
        release.set()
        dashboard.close()


# --- Limits -------------------------------------------------------------------------------


async def refused(tab: Tab, session: Session, send, title: str) -> str:
    """Send something the dashboard must refuse; return the notification's body, after
    checking no run started."""
    runs, seen = session.worker.runs_started, len(tab.client.notifications)
    await send()
    await tab.client.wait_for(lambda: len(tab.client.notifications) > seen, WAIT_S)
    notification = tab.client.notifications[-1]
    assert notification.title == title
    assert notification.color == "red"
    await asyncio.sleep(0.2)  # a run would start within the worker's settle time
    assert session.worker.runs_started == runs
    return notification.body


def test_settings_beyond_the_limits_are_refused_by_name_even_from_a_hostile_client(dashboard):
    async def scenario():
        tab, session = await open_tab(dashboard)

        def setting(label, value):
            return lambda: tab.set(label, value)

        # The browser's widgets stop at their bounds; a client can send anything.
        body = await refused(tab, session, setting("Horizon", 500.0), "Invalid setting")
        assert (
            body == f"duration: must be at most {limits.MAX_DURATION:g} s in the dashboard, got 500"
        )
        await tab.client.wait_for(lambda: tab.widget("Horizon").value == 20.0, WAIT_S)
        body = await refused(tab, session, setting("Horizon", 700.0), "Invalid setting")
        assert body.startswith("duration: must be in (0, 600]")
        await tab.change("Horizon", 50.0)
        body = await refused(tab, session, setting("Integration step", 1e-4), "Invalid setting")
        assert body.startswith(
            f"dt: duration / dt = 500,000 steps exceeds the dashboard's "
            f"limit of {limits.MAX_STEPS:,}"
        )
        for value in (math.nan, math.inf, -1.0):
            body = await refused(tab, session, setting(GAIN, value), "Invalid setting")
            assert body.startswith("antsmc.g0: must be in (0, 1000]")
        assert session.config.dt == 1e-3 and session.config.duration == 50.0
        await tab.change(GAIN, 17.0)
        assert session.results["antsmc"].config.antsmc.g0 == 17.0
        await tab.close()

    run(scenario())


def test_the_longest_horizon_the_dashboard_offers_runs(dashboard):
    async def scenario():
        tab, session = await open_tab(dashboard)
        runs, seen = tab.status.runs, len(tab.client.notifications)
        await tab.set("Horizon", limits.MAX_DURATION)
        await tab.client.wait_for(
            lambda: tab.status.runs > runs or len(tab.client.notifications) > seen, WAIT_S
        )
        notes = [f"{n.title}: {n.body}" for n in tab.client.notifications[seen:]]
        await tab.close()
        return notes, session.results["antsmc"].config.duration

    notes, duration = run(scenario())
    assert notes == []
    assert duration == limits.MAX_DURATION


def test_uploads_that_are_too_large_malformed_or_beyond_the_limits_are_refused(dashboard):
    async def scenario():
        tab, session = await open_tab(dashboard)

        def upload(name, content):
            return lambda: tab.client.upload(tab.widget(UPLOAD).uuid, name, content)

        good = sims.preset("paper_case_2").with_values({"antsmc.g0": 12.5}).to_json()
        big = (good + " " * 100_000).encode()  # valid JSON, padded past the size limit
        body = await refused(tab, session, upload("big.json", big), "Could not load big.json")
        assert body == f"config: file is {len(big):,} bytes, larger than the 65,536 allowed"
        body = await refused(
            tab, session, upload("bad.json", b"{not json"), "Could not load bad.json"
        )
        assert body.startswith("config: not valid JSON")
        body = await refused(
            tab, session, upload("long.json", b'{"duration": 400}'), "Invalid config"
        )
        assert body.startswith("duration: must be at most 200 s in the dashboard")
        runs = tab.status.runs
        await tab.client.upload(tab.widget(UPLOAD).uuid, "mine.json", good.encode())
        await tab.client.wait_for(lambda: tab.status.runs > runs, WAIT_S)
        await idle(session)
        assert tab.client.notifications[-1].title == "Config loaded"
        assert_shows_a_direct_run_of(tab, session, sims.SimulationConfig.from_json(good))
        await tab.close()

    run(scenario())


def test_the_share_tunnel_is_refused_and_its_button_hidden(dashboard, monkeypatch):
    answers = []
    refuse = LocalViserServer.request_share_url

    def recording(server, verbose=True):
        answers.append(refuse(server, verbose))
        return answers[-1]

    monkeypatch.setattr(LocalViserServer, "request_share_url", recording)

    async def scenario():
        tab, _ = await open_tab(dashboard)
        assert tab.client.theme["show_share_button"] is False
        await tab.client.send({"type": "ShareUrlRequest"})  # what the share button sends
        await until(lambda: answers, "the share request to be handled")
        await asyncio.sleep(0.2)
        await tab.close()
        return tab.client.share_urls

    share_urls = run(scenario())
    assert answers == [None]
    assert dashboard.server._share_tunnel is None
    assert all(u is None for u in share_urls)


def listening_addresses(port: int) -> set[str]:
    """Local addresses of the TCP sockets listening on `port`, from /proc/net."""
    found = set()
    for table in ("tcp", "tcp6"):
        path = Path("/proc/net") / table
        if not path.exists():
            continue
        for line in path.read_text().splitlines()[1:]:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                raw = bytes.fromhex(address)
                if table == "tcp":
                    found.add(socket.inet_ntop(socket.AF_INET, raw[::-1]))
                else:  # four little-endian 32-bit words
                    words = b"".join(raw[i : i + 4][::-1] for i in range(0, 16, 4))
                    found.add(socket.inet_ntop(socket.AF_INET6, words))
    return found


def test_the_dashboard_listens_on_loopback_unless_told_otherwise(dashboard):
    assert inspect.signature(Dashboard).parameters["host"].default == "127.0.0.1"
    assert listening_addresses(dashboard.port) == {"127.0.0.1"}
    # The host is what gets bound (another loopback address: nothing is exposed here).
    other = Dashboard("127.0.0.2", 0, sim_threads=1, verbose=False)
    try:
        assert listening_addresses(other.port) == {"127.0.0.2"}
    finally:
        other.close()


# --- Recovery -----------------------------------------------------------------------------


def test_a_crash_in_one_simulation_is_reported_to_its_tab_which_keeps_working(dashboard, spy):
    spy.fail_g0 = 33.3

    async def scenario():
        tab, session = await open_tab(dashboard)
        other, other_session = await open_tab(dashboard)
        other_notes, other_runs = len(other.client.notifications), other.status.runs

        seen = len(tab.client.notifications)
        await tab.change(GAIN, 33.3)
        await tab.client.wait_for(lambda: len(tab.client.notifications) > seen, WAIT_S)
        notification = tab.client.notifications[-1]
        assert (notification.title, notification.body, notification.color) == (
            "Simulation failed",
            "injected fault in the kernel",
            "red",
        )
        assert tab.status.text == "error: injected fault in the kernel"
        await idle(session)

        await tab.change(GAIN, 21.0)
        await idle(session)
        assert tab.status.text.startswith("done: 3 runs in")
        assert_shows_a_direct_run_of(
            tab, session, sims.preset("paper_case_1").with_values({"antsmc.g0": 21.0})
        )
        # The other tab saw nothing of it, and still works.
        assert len(other.client.notifications) == other_notes
        assert other.status.runs == other_runs
        await other.change(GAIN, 22.0)
        assert other_session.results["antsmc"].config.antsmc.g0 == 22.0
        await tab.close()
        await other.close()

    run(scenario())


# --- The storm, once through the browser ---------------------------------------------------

# Software WebGL makes every key press wait for a 3D frame (~80 ms instead of ~20 ms);
# the arm is not what this test watches, so its canvas is hidden (the plots stay).
HIDE_SCENE = (
    "for (const c of document.querySelectorAll('canvas'))"
    " if (!c.closest('.uplot')) c.style.display = 'none';"
)


@pytest.mark.browser
def test_a_typing_storm_in_the_browser_ends_with_the_last_value_and_its_results(
    dashboard, monkeypatch
):
    monkeypatch.setattr(dashboard, "autoplay", False)  # software-rendered animation crawls
    with chromium_browser() as browser:
        page = browser.new_page(viewport={"width": 1600, "height": 1000})
        known = set(dashboard.sessions)
        page.goto(f"http://127.0.0.1:{dashboard.port}")
        page.wait_for_function(
            "Number(document.querySelector('#sim-status')?.dataset.runs) >= 1",
            timeout=WAIT_S * 1000,
        )
        (client_id,) = set(dashboard.sessions) - known
        session = dashboard.sessions[client_id]
        assert session.worker.wait_idle(WAIT_S)
        page.evaluate(HIDE_SCENE)
        uuid = session.controls.handle("antsmc.g0")._impl.uuid
        box = page.locator(f'[id="{uuid}"]').locator("xpath=..").locator("input[type=text]")
        box.click()
        requests, started = session.worker.requests, session.worker.runs_started

        # 60 values typed over the old one, Ctrl+A, four characters and Enter each: 360
        # key presses, 60 values (a value is sent on Enter, see app.widgets.typed_input); the
        # page sends the newest at most every 50 ms (viser's throttle), the last always.
        t0 = time.perf_counter()
        for i in range(60):
            page.keyboard.press("Control+A")
            page.keyboard.type(f"{20 + 0.1 * i:.1f}")
            page.keyboard.press("Enter")
        elapsed = time.perf_counter() - t0
        config = sims.preset("paper_case_1").with_values({"antsmc.g0": 25.9})
        # The last value arrives within 50 ms or so; a run of an earlier one may
        # still finish and be shown first. Wait for the last value's own results.
        deadline = time.monotonic() + WAIT_S
        while session.results["antsmc"].config.antsmc != config.antsmc:
            assert time.monotonic() < deadline, (
                f"the last value's results never came: g0 = {session.config.antsmc.g0} "
                f"in force, {session.results['antsmc'].config.antsmc.g0} shown"
            )
            time.sleep(0.02)
        assert session.worker.wait_idle(WAIT_S)
        assert session.config == config
        page.wait_for_function(
            f"Number(document.querySelector('#sim-status').dataset.runs) == {session.runs_shown}",
            timeout=WAIT_S * 1000,
        )
        runs = session.worker.runs_started - started
        changes = session.worker.requests - requests
        assert runs <= min(changes, max_runs_for(elapsed + 0.1)), (runs, changes, elapsed)

        assert page.inner_text("#sim-status").startswith("done: 3 runs in")
        direct = sims.simulate_all(config)
        assert session.results["antsmc"].config == direct["antsmc"].config
        assert session.view_controls.metrics.content == metrics_html(direct)
        rms = page.locator("#metrics-table tr", has_text="RMS e₁").inner_text()
        assert f"{direct['antsmc'].metrics.rms_error[0]:.2e}" in rms
        FIGURES["storm_browser"] = {
            "key_presses": 360,
            "seconds": elapsed,
            "changes_received": changes,
            "runs_started": runs,
        }
        print(
            f"browser storm: 360 key presses in {elapsed:.2f} s sent {changes} "
            f"changes and started {runs} runs"
        )
        page.close()
