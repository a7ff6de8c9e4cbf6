"""The dashboard without a browser: the coalescing worker, the decimation, and a session
driven by setting widget values from Python and waiting for the worker to go idle."""

from __future__ import annotations

import base64
import csv
import inspect
import io
import json
import os
import re
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest
import viser
from fakes import IDLE_TIMEOUT, FakeClient, fake_tab, wait_until

import app.server as server_module
import sims
from app.__main__ import main
from app.runtime import limits
from app.runtime.result_cache import ResultCache
from app.runtime.worker import SimulationWorker
from app.server import Dashboard, LocalViserServer
from app.session import INVALID_GRACE_S, Session
from app.views.plots import bucket_times, envelope, time_edges, upper_envelope
from app.widgets.controls import SKIPPED, ParameterControls, nice_down, nice_up
from sims.warm_up import IN_CHILD

# --- The worker, with a stand-in for sims.simulate --------------------------------------


class FakeSimulate:
    """Stands in for `sims.simulate`: a run is `ticks` sleeps of `tick` s (`slow_ticks`
    for g0 = `slow_g0`), checking `cancel` before each, like the kernel's chunks."""

    def __init__(
        self,
        ticks: int = 20,
        tick: float = 0.01,
        *,
        fail_on_g0: float | None = None,
        slow_g0: float | None = None,
        slow_ticks: int = 10_000,
    ):
        self.ticks, self.tick, self.fail_on_g0 = ticks, tick, fail_on_g0
        self.slow_g0, self.slow_ticks = slow_g0, slow_ticks
        self.started = threading.Event()

    def __call__(self, config, progress=None, cancel=None):
        if config.antsmc.g0 == self.fail_on_g0:
            raise RuntimeError("kernel exploded")
        ticks = self.slow_ticks if config.antsmc.g0 == self.slow_g0 else self.ticks
        for i in range(ticks):
            if cancel is not None and cancel():
                return SimpleNamespace(config=config, status="cancelled")
            time.sleep(self.tick)
            if progress is not None:
                progress((i + 1) / ticks)
            self.started.set()  # some progress is known
        return SimpleNamespace(config=config, status="ok")


@pytest.fixture
def pool():
    executor = ThreadPoolExecutor(max_workers=3)
    yield executor
    executor.shutdown(wait=True, cancel_futures=True)


def make_worker(pool, monkeypatch, fake: FakeSimulate, **options):
    monkeypatch.setattr(sims, "simulate", fake)
    record = SimpleNamespace(outcomes=[], errors=[], progress=[], threads=set())

    def on_result(outcome):
        record.threads.add(threading.current_thread().name)
        record.outcomes.append(outcome)

    def on_progress(fraction):
        record.threads.add(threading.current_thread().name)
        record.progress.append(fraction)

    worker = SimulationWorker(
        pool,
        on_result=on_result,
        on_progress=on_progress,
        on_error=record.errors.append,
        name="worker-under-test",
        **options,
    )
    return worker, record


def gains(g0: float) -> sims.SimulationConfig:
    return sims.SimulationConfig().with_values({"antsmc.g0": g0})


def test_a_change_of_one_laws_gain_reruns_that_law_alone(pool, monkeypatch):
    # The SMC's and the NTSMC's runs do not depend on the ANTSMC's g0: a g0 change takes
    # them from the cache (their arrays, under the config asked for) and runs one kernel.
    ran: list[str] = []
    simulate = sims.simulate

    def counted(config, *args, **kwargs):
        ran.append(config.controller)
        return simulate(config, *args, **kwargs)

    monkeypatch.setattr(sims, "simulate", counted)
    outcomes: list = []
    worker = SimulationWorker(pool, on_result=outcomes.append, cache=ResultCache())
    short = {"duration": 0.5, "window_start": 0.25}
    try:
        for g0 in (20.0, 21.0):
            worker.submit(sims.SimulationConfig().with_values({**short, "antsmc.g0": g0}))
            assert worker.wait_idle(IDLE_TIMEOUT)
    finally:
        worker.close()
    first, second = outcomes
    assert sorted(ran) == sorted([*first.results, "antsmc"])  # three runs, then one
    assert first.from_cache == () and set(second.from_cache) == set(first.results) - {"antsmc"}
    for name, result in second.results.items():
        assert result.config == second.config.with_values({"controller": name})
        if name != "antsmc":
            assert result.q is first.results[name].q  # shared, not copied
    assert second.results["antsmc"].q.tobytes() != first.results["antsmc"].q.tobytes()


def test_a_request_runs_every_controller_and_reports_from_the_worker_thread(pool, monkeypatch):
    worker, record = make_worker(pool, monkeypatch, FakeSimulate())
    worker.submit(gains(20.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    (outcome,) = record.outcomes
    assert outcome.config == gains(20.0)
    assert {name: r.config.controller for name, r in outcome.results.items()} == {
        name: name for name in sims.CONTROLLERS
    }
    assert record.progress[0] == 0.0
    assert record.threads == {"worker-under-test"}
    worker.close()


def test_a_burst_of_100_requests_costs_a_handful_of_runs_and_the_last_one_wins(pool, monkeypatch):
    worker, record = make_worker(pool, monkeypatch, FakeSimulate())
    for i in range(100):
        worker.submit(gains(10.0 + i))
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert worker.requests == 100
    assert worker.runs_started <= 5
    assert record.outcomes[-1].config == gains(109.0)
    worker.close()


def test_a_newer_request_cancels_a_slow_run(pool, monkeypatch):
    fake = FakeSimulate(slow_g0=11.0)  # 100 s: far beyond the finish grace
    worker, record = make_worker(pool, monkeypatch, fake)
    worker.submit(gains(11.0))
    assert fake.started.wait(IDLE_TIMEOUT)
    worker.submit(gains(12.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert worker.runs_cancelled == 1
    assert [o.config for o in record.outcomes] == [gains(12.0)]
    worker.close()


def test_a_run_about_to_finish_is_shown_before_the_newer_one(pool, monkeypatch):
    fake = FakeSimulate(ticks=20, tick=0.01)
    worker, record = make_worker(pool, monkeypatch, fake, finish_grace_s=1e6)
    worker.submit(gains(11.0))
    assert fake.started.wait(IDLE_TIMEOUT)
    worker.submit(gains(12.0))
    worker.submit(gains(13.0))  # replaces 12 in the mailbox: coalesced
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert [o.config for o in record.outcomes] == [gains(11.0), gains(13.0)]
    assert worker.runs_cancelled == 0
    worker.close()


def test_closing_cancels_the_run_in_progress_and_reports_nothing(pool, monkeypatch):
    fake = FakeSimulate(slow_g0=11.0)
    worker, record = make_worker(pool, monkeypatch, fake)
    worker.submit(gains(11.0))
    assert fake.started.wait(IDLE_TIMEOUT)
    assert not worker.wait_idle(0.05)
    worker.close(timeout=IDLE_TIMEOUT)
    assert not worker._thread.is_alive()
    assert record.outcomes == []
    assert worker.runs_cancelled == 1
    worker.submit(gains(12.0))  # ignored once closed
    assert worker.requests == 1


def test_a_run_that_raises_is_reported_and_the_worker_carries_on(pool, monkeypatch):
    worker, record = make_worker(pool, monkeypatch, FakeSimulate(fail_on_g0=99.0))
    worker.submit(gains(99.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert [str(e) for e in record.errors] == ["kernel exploded"]
    worker.submit(gains(20.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert [o.config for o in record.outcomes] == [gains(20.0)]
    worker.close()


def test_a_failing_result_callback_does_not_stop_the_worker(pool, monkeypatch):
    monkeypatch.setattr(sims, "simulate", FakeSimulate())
    calls = []

    def broken(outcome):
        calls.append(outcome)
        raise ValueError("display broke")

    worker = SimulationWorker(pool, on_result=broken)
    worker.submit(gains(11.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    worker.submit(gains(12.0))
    assert worker.wait_idle(IDLE_TIMEOUT)
    assert len(calls) == 2
    worker.close()


# --- Decimation ---------------------------------------------------------------------------


def test_envelope_keeps_each_buckets_extremes_in_the_order_they_occur():
    t = np.arange(8.0)
    y = np.array([0.0, 5.0, -1.0, 2.0, 3.0, 1.0, 9.0, -4.0])
    edges = np.array([0.0, 4.0, 8.0])
    np.testing.assert_array_equal(envelope(t, y, edges), [5.0, -1.0, 9.0, -4.0])


def test_envelope_keeps_the_width_of_a_chattering_signal():
    # 20 001 samples of a +-1e-3 sign-chattering torque on a slow ramp, into 1000 buckets:
    # plain subsampling at a stride of 20 would land on one sign only.
    t = np.linspace(0.0, 20.0, 20_001)
    y = t + 1e-3 * np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)
    edges = time_edges(20.0, t.size)
    pairs = envelope(t, y, edges).reshape(-1, 2)
    assert len(pairs) == 1000
    width = np.abs(pairs[:, 1] - pairs[:, 0])
    # Each bucket spans 20 ms of ramp (2e-2) plus the 2e-3 chattering band.
    assert np.all(width >= 2e-3)
    assert subsample_width(y[::20]) < 1e-6


def subsample_width(values: np.ndarray) -> float:
    return float(np.max(np.abs(np.diff(values) - np.diff(values).mean())))


def test_envelope_of_a_monotonic_signal_follows_the_signal():
    t = np.linspace(0.0, 1.0, 1001)
    y = np.exp(-3.0 * t)
    edges = time_edges(1.0, t.size, max_points=100)
    decimated = envelope(t, y, edges)
    assert np.all(np.diff(decimated) <= 0.0)
    np.testing.assert_allclose(decimated, np.exp(-3.0 * bucket_times(edges)), atol=0.02)


def test_envelope_marks_buckets_without_samples_as_nan():
    t = np.array([0.0, 0.5, 3.5])  # a run that stopped early still has a late sample
    y = np.array([1.0, np.nan, 2.0])
    edges = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    np.testing.assert_array_equal(
        envelope(t, y, edges), [1.0, 1.0, np.nan, np.nan, np.nan, np.nan, 2.0, 2.0]
    )
    np.testing.assert_array_equal(upper_envelope(t, y, edges)[:2], [1.0, 1.0])


def test_every_series_stays_under_2000_points():
    for n in (10, 2001, 20_001, 100_001):
        edges = time_edges(1.0, n)
        assert 2 <= len(bucket_times(edges)) <= 2000


# --- Controls -----------------------------------------------------------------------------


def test_nice_numbers_are_1_2_5_times_a_power_of_ten():
    assert [nice_up(x) for x in (0.6, 15, 60, 100, 101)] == [1.0, 20.0, 100.0, 100.0, 200.0]
    assert [nice_down(x) for x in (0.06, 0.6, 1.0, 7.0)] == [0.05, 0.5, 1.0, 5.0]


def test_every_parameter_but_the_skipped_ones_gets_a_widget():
    server = viser.ViserServer(port=0, verbose=False)
    try:
        controls = ParameterControls(server.gui, sims.SimulationConfig(), lambda name: None)
        expected = {p.name for p in sims.PARAMETERS} - set(SKIPPED)
        assert set(controls.fields) == expected
        for name, field in controls.fields.items():
            assert field.parameter.range_text() in field.input.hint, name
    finally:
        server.stop()


def test_the_share_tunnel_is_refused():
    server = LocalViserServer(port=0, verbose=False)
    try:
        assert server.request_share_url() is None
        assert server._share_tunnel is None
    finally:
        server.stop()


def test_the_cli_serves_this_machine_only_by_default():
    defaults = {name: p.default for name, p in inspect.signature(main).parameters.items()}
    assert defaults["host"] == "127.0.0.1" and defaults["port"] == 8080


def test_the_dashboard_limits_name_the_parameter():
    with pytest.raises(sims.ConfigError, match="^duration: "):
        limits.check(sims.SimulationConfig(duration=500.0))
    with pytest.raises(sims.ConfigError, match="^dt: .*400,000"):
        limits.check(sims.SimulationConfig(duration=100.0, dt=1e-4))
    with pytest.raises(sims.ConfigError, match="^record_every: "):
        limits.check(sims.SimulationConfig(duration=100.0, record_every=1))
    assert limits.check(sims.preset("paper_case_1")) == sims.preset("paper_case_1")


# --- A session, driven from Python ---------------------------------------------------------


@pytest.fixture
def session(server):
    with fake_tab(server) as tab:
        yield tab


def test_the_log_times_a_tabs_first_results_from_its_connection(server, caplog):
    # Under a room the build waits for the tabs before it: the log line counts that wait.
    caplog.set_level("INFO", logger="app.session")
    connected_at = time.perf_counter() - 5.0
    with fake_tab(server, autoplay=True, connected_at=connected_at):
        pass
    (line,) = [r.getMessage() for r in caplog.records if "first results shown" in r.getMessage()]
    shown_after, built_from = map(float, re.findall(r"([\d.]+) s", line))
    assert 5.0 <= built_from < shown_after, line


def settle(tab: Session) -> None:
    assert tab.worker.wait_idle(IDLE_TIMEOUT)


def refusal(tab: Session, seen: int) -> tuple[str, str, str]:
    """The notification that refuses an invalid value: it comes once the value has stood
    for `INVALID_GRACE_S` (typing may still be under way before that)."""
    deadline = time.monotonic() + IDLE_TIMEOUT
    while len(tab.client.notifications) <= seen:
        assert time.monotonic() < deadline, "no notification"
        time.sleep(0.02)
    return tab.client.notifications[-1]


def test_a_new_session_shows_all_three_controllers_of_paper_case_1(session):
    assert session.status.startswith("done: 3 runs in")
    assert set(session.results) == set(sims.CONTROLLERS)
    assert session.results["antsmc"].config.case == "sign"
    labels = [s["label"] for s in session.charts.handles[0].series]
    assert labels == ["t (s)", "desired", "SMC", "NTSMC", "ANTSMC"]
    assert all(len(values) <= 2000 for values in session.charts.handles[0].data)
    assert "metrics-table" in session.view_controls.metrics.content


def test_moving_g0_reruns_the_controllers_with_the_new_gain(session):
    session.controls.handle("antsmc.g0").value = 20.0
    settle(session)
    assert session.results["antsmc"].config.antsmc.g0 == 20.0
    assert session.results["smc"].config.antsmc.g0 == 20.0


def test_whoever_sees_a_new_setting_in_force_finds_its_run_asked_for(session, monkeypatch):
    # Rewriting the widgets after a change takes a while (20 ms seen in a browser storm);
    # a watcher that saw the new config during it and waited for the worker used to
    # find it idle with the previous results (a CI failure of the typing-storm test).
    show = session.controls.show

    def slow_show(*args, **kwargs):
        time.sleep(0.3)
        show(*args, **kwargs)

    monkeypatch.setattr(session.controls, "show", slow_show)
    changer = threading.Thread(
        target=lambda: setattr(session.controls.handle("antsmc.g0"), "value", 21.0)
    )
    changer.start()
    deadline = time.monotonic() + IDLE_TIMEOUT
    while session.config.antsmc.g0 != 21.0:
        assert time.monotonic() < deadline, "the change never took effect"
        time.sleep(0.001)
    settle(session)
    assert session.results["antsmc"].config.antsmc.g0 == 21.0
    changer.join()


def test_a_burst_of_100_slider_moves_costs_a_handful_of_runs(session):
    before = session.worker.runs_started
    slider = session.controls.handle("antsmc.g0")
    for i in range(100):
        slider.value = 10.0 + 0.1 * i
    settle(session)
    assert session.worker.runs_started - before <= 10
    assert session.results["antsmc"].config.antsmc.g0 == pytest.approx(19.9)


def test_switching_to_saturation_reruns_case_2(session):
    session.controls.handle("case").value = "sat (Case 2)"
    settle(session)
    assert {r.config.case for r in session.results.values()} == {"sat"}


def test_an_invalid_value_is_refused_with_a_notification_and_the_widget_reverts(session):
    runs, seen = session.worker.runs_started, len(session.client.notifications)
    session.controls.handle("window_start").value = 25.0  # beyond the 20 s horizon
    title, body, color = refusal(session, seen)
    assert body.startswith("window_start: must be below the horizon")
    assert color == "red"
    assert session.controls.handle("window_start").value == 5.0
    assert session.worker.runs_started == runs


def test_an_invalid_step_of_what_is_being_typed_is_not_refused_nor_reverted(session):
    # Typing "0.05" into the boundary layer, which must be above 0: "0" comes first.
    seen = len(session.client.notifications)
    box = session.controls.handle("eps")
    box.value = 0.0
    box.value = 0.05
    settle(session)
    time.sleep(INVALID_GRACE_S + 0.5)  # past the moment "0" would have been refused
    assert session.client.notifications[seen:] == []
    assert box.value == 0.05
    assert session.results["antsmc"].config.eps == 0.05


def test_a_horizon_beyond_the_dashboard_limit_is_refused(session):
    session.controls.handle("duration").value = 50.0
    seen = len(session.client.notifications)
    session.controls.handle("dt").value = 1e-4  # half a million steps
    assert refusal(session, seen)[1].startswith("dt: duration / dt = 500,000 steps")
    assert session.config.dt == 1e-3


def test_beta_can_be_tied_to_gamma_or_set_free(session):
    field = session.controls.fields["antsmc.beta"]
    assert field.none_box.value and field.input.disabled
    session.controls.handle("antsmc.gamma").value = 0.5
    settle(session)
    assert field.input.value == pytest.approx(2 * 0.5 / 1.5)  # Eq. (7)
    field.none_box.value = False
    session.controls.handle("antsmc.beta").value = 0.6
    settle(session)
    assert session.results["antsmc"].config.antsmc.beta == 0.6
    assert "free" in field.input.label


def test_a_preset_resets_every_widget(session):
    session.controls.handle("antsmc.g0").value = 30.0
    settle(session)
    session.files.preset.value = sims.PRESET_TITLES["paper_case_2_as_printed"]
    settle(session)
    assert session.config == sims.preset("paper_case_2_as_printed")
    assert session.controls.handle("antsmc.g0").value == 15.0
    assert session.controls.handle("case").value == "sat (Case 2)"


def test_a_diverging_run_is_reported_and_the_others_still_show(session):
    session.apply_config(
        sims.preset("paper_case_1").with_values(
            {"dt": 1e-2, "antsmc.upsilon": 1000.0, "duration": 5.0, "window_start": 1.0}
        )
    )
    settle(session)
    assert session.status.startswith("diverged: Proposed ANTSMC at t = ")
    assert session.client.notifications[-1][0] == "A run diverged"
    assert session.results["smc"].status == "ok"
    frames = session.clock.frames
    deadline = time.monotonic() + IDLE_TIMEOUT
    while session.clock.frames <= frames + 3:  # the clock renders past the divergence
        assert time.monotonic() < deadline, "the clock stopped"
        time.sleep(0.05)


def test_overlaying_the_current_run_draws_it_dashed_under_the_next_one(session):
    session.history.show_current()  # the "Overlay the current run" button
    session.controls.handle("antsmc.g0").value = 25.0
    settle(session)
    series = session.charts.handles[0].series
    overlaid = [s for s in series if s["label"].startswith("Run 1: ")]
    assert len(overlaid) == 3 and all("dash" in s for s in overlaid)
    assert not any("dash" in s for s in series if s["label"] in ("ANTSMC", "SMC", "NTSMC"))
    session.history.hide_all()
    assert not any(s["label"].startswith("Run 1: ") for s in session.charts.handles[0].series)


def test_the_log_error_view_plots_magnitudes(session):
    session.view_controls.set_view(quantity="Error", log_error=True)
    handle = session.charts.handles[1]
    assert handle.axes[1]["label"] == "log₁₀|e₂| (rad)"
    labels = [s["label"] for s in handle.series]
    antsmc = handle.data[labels.index("ANTSMC")]
    # The proposed law's error spans decades: about 1e-6 rad after it settles (Fig. 4).
    assert np.nanmax(antsmc) > -1.0 and np.nanmin(antsmc) < -5.0


def test_hiding_a_controller_removes_its_series(session):
    session.view_controls.visible["smc"].value = False
    labels = [s["label"] for s in session.charts.handles[2].series]
    assert "SMC" not in labels and "NTSMC" in labels


def test_exports_hold_every_run_and_the_exact_config(session):
    session.files.download("csv")
    session.files.download("npz")
    session.files.download("json")
    # Names end in the UTC time: "vo_kang_case1-sign_antsmc-smc-ntsmc_runs_<time>.csv".
    downloads = {
        name.rsplit("_", 1)[0] + "." + name.rsplit(".", 1)[1]: content
        for name, content in session.client.downloads.items()
    }
    text = downloads["vo_kang_case1-sign_antsmc-smc-ntsmc_runs.csv"].decode()
    rows = list(csv.reader(io.StringIO(text.split("\n", 1)[1])))
    assert rows[0][:2] == ["time (s)", "antsmc.q1 (rad)"]
    assert len(rows) - 1 == len(session.results["antsmc"].time)
    with np.load(io.BytesIO(downloads["vo_kang_case1-sign_antsmc-smc-ntsmc_runs.npz"])) as npz:
        np.testing.assert_array_equal(npz["smc/torque"], session.results["smc"].torque)
        summary = json.loads(str(npz["summary"]))
    assert summary["ntsmc"]["status"] == "ok"
    config = sims.SimulationConfig.from_json(
        downloads["vo_kang_case1-sign_antsmc-smc-ntsmc_config.json"]
    )
    assert config == session.config


def test_the_replay_download_is_the_page_of_the_runs_shown_with_their_config(session):
    session.files.download("replay")
    (name, page), *_ = (
        (n, c.decode()) for n, c in session.client.downloads.items() if "_replay_" in n
    )
    assert name.startswith("vo_kang_case1-sign_antsmc-smc-ntsmc_replay_") and name.endswith(".html")
    assert 'id="replay-panel"' in page and 'id="metrics"' in page
    link = re.search(r'id="config-download" download="config.json" href="data:application/json;'
                     r'base64,([^"]+)"', page)  # fmt: skip
    assert link is not None
    config = sims.SimulationConfig.from_json(base64.b64decode(link.group(1)))
    assert config == session.results["antsmc"].config


def test_loading_a_config_file_applies_it_and_a_bad_file_is_refused(session):
    good = sims.preset("paper_case_2").with_values({"antsmc.g0": 12.5}).to_json().encode()
    session.files.load_config(SimpleNamespace(name="mine.json", content=good))
    settle(session)
    assert session.results["antsmc"].config.antsmc.g0 == 12.5
    assert session.controls.handle("antsmc.g0").value == 12.5
    for content, message in (
        (b"{not json", "config: not valid JSON"),
        (b'{"antsmc": {"g0": -1}}', "antsmc.g0: must be"),
        (b'{"duration": 400}', "duration: must be at most"),
    ):
        session.files.load_config(SimpleNamespace(name="bad.json", content=content))
        assert session.client.notifications[-1][1].startswith(message)
    settle(session)
    assert session.config.antsmc.g0 == 12.5


def test_tabs_beyond_the_limit_get_a_notification_and_no_session():
    dashboard = Dashboard("127.0.0.1", 0, max_sessions=1, verbose=False)
    try:
        first, second = FakeClient(dashboard.server), FakeClient(dashboard.server)
        second.client_id = 1
        dashboard._connect(first)
        dashboard._connect(second)
        assert list(dashboard.sessions) == [0]
        assert second.notifications[0][0] == "Dashboard full"
        dashboard._disconnect(first)
        assert dashboard.sessions == {}
    finally:
        dashboard.close()


def test_the_server_stops_its_pools_only_once_a_tab_leaving_meanwhile_is_closed():
    # viser closes a leaving tab on its own thread (`_disconnect`); a server stopped at that
    # moment stopped its pools under the tab's panels, whose last background job then failed
    # to start (seen in CI: "cannot schedule new futures after shutdown", a traceback).
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    closing, release = threading.Event(), threading.Event()
    outcome: list = []

    class LeavingTab:
        def close(self) -> None:
            closing.set()
            release.wait(IDLE_TIMEOUT)
            try:  # what a panel's job does as it ends: a run on the background pool
                outcome.append(dashboard.background_pool.submit(lambda: "ran").result())
            except RuntimeError as error:
                outcome.append(error)

    dashboard.sessions[7] = LeavingTab()
    leaving = threading.Thread(target=dashboard._disconnect, args=(SimpleNamespace(client_id=7),))
    leaving.start()
    assert closing.wait(IDLE_TIMEOUT)
    stopping = threading.Thread(target=dashboard.close)
    stopping.start()
    stopping.join(2.0)  # long enough to stop a server that does not wait for the tab
    release.set()
    leaving.join(IDLE_TIMEOUT)
    stopping.join(IDLE_TIMEOUT)
    assert not stopping.is_alive() and not leaving.is_alive()
    assert outcome == ["ran"]


class ClosingTab:
    def close(self) -> None:
        pass


def test_a_reclaim_waits_until_no_tab_is_answered_then_collects_once(monkeypatch):
    # Under a room, the first tabs leave while the last still wait for their first results:
    # a full collection every second of that held the interpreter from them.
    collected: list[float] = []
    monkeypatch.setattr(server_module, "gc", SimpleNamespace(collect=lambda: collected.append(1)))
    monkeypatch.setattr(server_module, "RECLAIM_DELAY_S", 0.05)
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    try:
        with dashboard.turns.interactive_work():  # a tab's run or result in progress
            for client_id in (7, 8):
                dashboard.sessions[client_id] = ClosingTab()
                dashboard._disconnect(SimpleNamespace(client_id=client_id))
            time.sleep(1.0)  # twenty reclaim delays
            assert collected == []
        wait_until(lambda: collected, "the reclaim")
        time.sleep(0.2)
        assert collected == [1]  # one for the wave of two
    finally:
        dashboard.close()


def test_a_reclaim_waits_no_longer_than_its_bound_under_a_room_that_stays_busy(monkeypatch):
    collected: list[float] = []
    monkeypatch.setattr(server_module, "gc", SimpleNamespace(collect=lambda: collected.append(1)))
    monkeypatch.setattr(server_module, "RECLAIM_DELAY_S", 0.05)
    monkeypatch.setattr(server_module, "RECLAIM_MAX_WAIT_S", 0.3)
    dashboard = Dashboard("127.0.0.1", 0, verbose=False, autoplay=False)
    try:
        with dashboard.turns.interactive_work():
            dashboard.sessions[7] = ClosingTab()
            dashboard._disconnect(SimpleNamespace(client_id=7))
            wait_until(lambda: collected, "the reclaim")
            assert collected == [1]
    finally:
        dashboard.close()


def test_two_sessions_keep_their_own_settings(session, server):
    with fake_tab(server) as other:
        other.controls.handle("antsmc.g0").value = 40.0
        settle(other)
        assert other.results["antsmc"].config.antsmc.g0 == 40.0
        assert session.results["antsmc"].config.antsmc.g0 == 15.0


def test_a_first_start_compiles_the_kernel_outside_the_server_process(tmp_path):
    # An empty numba cache, as after installing: the server's own process must load the
    # kernel from the cache its child wrote, not compile it (no cache miss here).
    script = (
        "from app.server import Dashboard\n"
        "from sims import integrator\n"
        "dashboard = Dashboard(port=0, verbose=False)\n"
        "how = dashboard.wait_for_kernel(600).how\n"
        "print('kernel:', how, '/', integrator.run_steps.stats.cache_misses.total())\n"
        "dashboard.close()\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env={**os.environ, "NUMBA_CACHE_DIR": str(tmp_path)},
        timeout=900,
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert f"kernel: {IN_CHILD} / 0\n" in done.stdout
