"""The run history: the bounded list, the automatic names, renaming, the settings diff and
the case labels (pure, on stand-in runs), then the History panel of a session driven from
Python on a FakeClient (overlays drawn and exported, the comparison table, a case change),
and once in headless Chromium: two runs, the first shown as an overlay through the page."""

from __future__ import annotations

import csv
import gc
import io
import queue
import threading
import time
import weakref
from concurrent.futures import ThreadPoolExecutor
from types import SimpleNamespace

import numpy as np
import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page
from fakes import IDLE_TIMEOUT, FakeClient, fake_tab

import app.panels.history
import sims
from app.panels.history import (
    CASE_LABELS,
    MAX_BYTES,
    MAX_NAME_LENGTH,
    MAX_RUNS,
    Overlay,
    RunHistory,
    auto_name,
    result_bytes,
    setting_diff,
)
from app.panels.history_panel import comparison_html, diff_html
from app.session import Session
from app.views import kept_runs
from app.views.kept_runs import in_full, keep
from app.views.plots import QUANTITIES, View, chart_data

PAPER = sims.preset("paper_case_1")
SHORT = {"duration": 1.0, "window_start": 0.2}


def stand_in_runs(config: sims.SimulationConfig, samples: int = 100) -> dict:
    """A run of each controller as far as the history looks: its config and arrays."""
    return {
        name: SimpleNamespace(
            config=config.with_values({"controller": name}),
            time=np.zeros(samples),
            q=np.zeros((samples, 3)),
        )
        for name in sims.CONTROLLERS
    }


def g0(value: float) -> sims.SimulationConfig:
    return PAPER.with_values({"antsmc.g0": value})


# --- The history, pure ---------------------------------------------------------------------


def test_a_run_is_named_after_the_settings_that_changed_or_the_preset_it_is():
    assert auto_name(1, PAPER, None) == "Run 1: paper_case_1"
    assert auto_name(1, g0(30.0), None) == "Run 1: paper_case_1, g₀ 30"
    assert auto_name(2, g0(25.9), PAPER) == "Run 2: g₀ 25.9"
    # Parameters whose symbols coincide are told apart by their controller.
    three = PAPER.with_values({"antsmc.g0": 25.9, "smc.eta": 2.0, "ntsmc.eta": 3.0})
    assert auto_name(3, three, PAPER) == "Run 3: g₀ 25.9, SMC η 2 +1 more"
    assert (
        auto_name(4, g0(30.0).with_values({"case": "sat"}), g0(30.0)) == "Run 4: case sat (Case 2)"
    )
    # Settings that are a preset's are named after it (a choice of preset, a reset).
    assert (
        auto_name(5, sims.preset("paper_case_2_as_printed"), PAPER)
        == "Run 5: paper_case_2_as_printed"
    )
    assert auto_name(6, PAPER, g0(30.0)) == "Run 6: paper_case_1"


def test_the_settings_diff_lists_each_changed_parameter_old_to_new_and_nothing_else():
    new = PAPER.with_values(
        {
            "antsmc.g0": 25.0,
            "antsmc.beta": 0.6,
            "digital": True,
            "initial_q": (0.1, 0.2, 0.3),
            "controller": "smc",
        }
    )
    changes = setting_diff(PAPER, new)
    assert [(c.name, c.old, c.new) for c in changes] == [
        ("antsmc.g0", "15", "25"),
        ("antsmc.beta", "tied to γ", "0.6"),
        ("digital", "off", "on"),
        ("initial_q", "(-0.5, -0.5, -0.5)", "(0.1, 0.2, 0.3)"),
    ]
    assert setting_diff(PAPER, PAPER.with_values({"controller": "ntsmc"})) == []
    back = setting_diff(new, PAPER)
    assert [(c.old, c.new) for c in back] == [(c.new, c.old) for c in changes]


def test_the_history_keeps_the_newest_runs_up_to_its_count_and_says_which_went():
    history = RunHistory(max_runs=3, transient_s=0.0)
    dropped_by_run = [history.add(g0(10.0 + i), stand_in_runs(g0(10.0 + i)))[1] for i in range(5)]
    assert [e.number for e in history.entries] == [3, 4, 5]
    assert [[e.number for e in d] for d in dropped_by_run] == [[], [], [], [1], [2]]
    assert history.latest.name == "Run 5: g₀ 14"


def test_the_byte_bound_drops_runs_not_shown_first_and_never_the_new_one():
    one_run = result_bytes(stand_in_runs(PAPER))
    assert one_run == 3 * 100 * 8 * 4  # time (100,) and q (100, 3), float64, per controller
    history = RunHistory(max_runs=20, max_bytes=3 * one_run, transient_s=0.0)
    for i in range(3):
        history.add(g0(10.0 + i), stand_in_runs(g0(10.0 + i)))
    history.set_shown(1, True)
    _, dropped = history.add(g0(20.0), stand_in_runs(g0(20.0)))
    assert [e.number for e in dropped] == [2]  # run 1 is shown: the oldest unshown goes
    history.set_shown(3, True)
    history.set_shown(4, True)
    _, dropped = history.add(g0(21.0), stand_in_runs(g0(21.0)))
    assert [e.number for e in dropped] == [1]  # all shown: the oldest shown goes
    assert history.nbytes <= history.max_bytes
    # A run bigger than the whole bound is still kept, alone.
    _, dropped = history.add(g0(22.0), stand_in_runs(g0(22.0), samples=10_000))
    assert [e.number for e in history.entries] == [6]
    assert [e.number for e in dropped] == [3, 4, 5]


def test_the_same_settings_again_renew_the_newest_run_instead_of_adding_one():
    history = RunHistory(transient_s=0.0)
    history.add(PAPER, stand_in_runs(PAPER))
    again = stand_in_runs(PAPER)
    entry, dropped = history.add(PAPER, again)
    assert (entry.number, dropped, len(history.entries)) == (1, [], 1)
    assert history.latest.results is again


def test_a_passing_run_is_replaced_by_the_next_unless_shown_or_renamed():
    history = RunHistory(transient_s=2.0)
    history.add(PAPER, stand_in_runs(PAPER), now=0.0)
    history.add(g0(16.0), stand_in_runs(g0(16.0)), now=10.0)
    dragged = [
        history.add(g0(17.0 + i), stand_in_runs(g0(17.0 + i)), now=10.5 + 0.5 * i) for i in range(4)
    ]  # a drag: a run every 0.5 s
    assert [e.number for e in history.entries] == [1, 2]
    assert history.latest.name == "Run 2: g₀ 20"  # named against run 1, not the steps
    assert [dropped for _, dropped in dragged] == [[], [], [], []]  # replaced, not dropped
    history.set_shown(2, True)
    history.add(g0(21.0), stand_in_runs(g0(21.0)), now=12.5)
    history.rename(3, "mine")
    history.add(g0(22.0), stand_in_runs(g0(22.0)), now=12.6)
    history.add(g0(23.0), stand_in_runs(g0(23.0)), now=20.0)  # run 4 stood for 7.4 s
    assert [(e.number, e.name) for e in history.entries] == [
        (1, "Run 1: paper_case_1"),
        (2, "Run 2: g₀ 20"),
        (3, "mine"),
        (4, "Run 4: g₀ 22"),
        (5, "Run 5: g₀ 23"),
    ]
    # A drag back to the settings of the run before renews that run.
    history.add(g0(22.5), stand_in_runs(g0(22.5)), now=30.0)
    entry, dropped = history.add(g0(23.0), stand_in_runs(g0(23.0)), now=30.5)
    assert (entry.number, dropped, len(history.entries)) == (5, [], 5)


def test_a_drag_leaves_one_run_however_long_its_runs_take():
    """Bug 4: a 2 s drag, a change every 0.1 s, on a machine where a run takes 2.5 s: its
    runs arrive 2.5 s apart, yet they are steps of one change. The baseline, changed 3 s
    before the drag and arrived 0.95 s before the drag's first run, stays."""
    history = RunHistory(transient_s=2.0)
    history.changed(PAPER, now=0.0)
    history.add(PAPER, stand_in_runs(PAPER), now=2.5)
    values = [16.0 + i for i in range(21)]
    for i, value in enumerate(values):
        history.changed(g0(value), now=3.0 + 0.1 * i)
        if i == 4:  # the first step's run, the worker then takes the newest change
            history.add(g0(values[0]), stand_in_runs(g0(values[0])), now=3.45)
    history.add(g0(values[4]), stand_in_runs(g0(values[4])), now=5.95)
    history.add(g0(values[-1]), stand_in_runs(g0(values[-1])), now=8.45)
    assert [(e.number, e.config) for e in history.entries] == [(1, PAPER), (2, g0(36.0))]
    assert history.latest.name == "Run 2: g₀ 36"
    # Changes with pauses between them are each kept, however fast their runs.
    history.changed(g0(40.0), now=20.0)
    history.add(g0(40.0), stand_in_runs(g0(40.0)), now=20.1)
    history.changed(g0(41.0), now=23.0)
    history.add(g0(41.0), stand_in_runs(g0(41.0)), now=23.1)
    assert [e.number for e in history.entries] == [1, 2, 3, 4]


def test_a_kept_run_draws_as_its_full_run_and_reruns_to_it_in_full():
    current = sims.simulate_all(PAPER)  # a paper-length run: Case 1, 20 s, dt 1e-3
    other_config = g0(25.0)
    other = sims.simulate_all(other_config)
    kept = keep(other)
    assert result_bytes(kept) * MAX_RUNS <= MAX_BYTES < result_bytes(other) * MAX_RUNS
    full_overlay = Overlay("Run 2: g₀ 25", "run2", other_config, other)
    kept_overlay = Overlay("Run 2: g₀ 25", "run2", other_config, kept)
    views = [View(quantity=q) for q in QUANTITIES] + [View(quantity="Error", log_error=True)]
    for view in views:
        for joint in range(3):
            full_data, full_series = chart_data(current, [full_overlay], view, joint)
            kept_data, kept_series = chart_data(current, [kept_overlay], view, joint)
            assert kept_series == full_series
            assert len(kept_data) == len(full_data)
            for full_values, kept_values in zip(full_data, kept_data):
                np.testing.assert_array_equal(kept_values, full_values)
    # The comparison table reads the same metrics.
    assert comparison_html("now", current, [kept_overlay]) == comparison_html(
        "now", current, [full_overlay]
    )
    # The downloads' full runs: run again, the very same.
    again = kept_overlay.in_full().results
    assert list(again) == list(other)
    for name, result in other.items():
        assert again[name].config == result.config
        for key, values in result.to_arrays().items():
            np.testing.assert_array_equal(again[name].to_arrays()[key], values)
    assert in_full(current) == current  # full runs are left as they are


def test_a_run_can_be_renamed_to_one_unique_line():
    history = RunHistory(transient_s=0.0)
    for i in range(3):
        history.add(g0(10.0 + i), stand_in_runs(g0(10.0 + i)))
    assert history.rename(2, "  good\n gains ").name == "good gains"
    assert history.by_name("good gains").number == 2
    with pytest.raises(ValueError, match="^name: run 2 is already called 'good gains'$"):
        history.rename(3, "good gains")
    with pytest.raises(ValueError, match="^name: must not be empty$"):
        history.rename(3, " \t")
    with pytest.raises(ValueError, match=f"^name: must be at most {MAX_NAME_LENGTH} "):
        history.rename(3, "x" * (MAX_NAME_LENGTH + 1))
    with pytest.raises(ValueError, match="^run: no run 9 is kept"):
        history.rename(9, "gone")
    # An automatic name a user already took for another run is made unique.
    history.rename(1, "Run 4: g₀ 13")
    assert history.add(g0(13.0), stand_in_runs(g0(13.0)))[0].name == "Run 4: g₀ 13′"


def test_overlays_are_the_shown_runs_but_the_current_one_and_carry_another_case():
    history = RunHistory(transient_s=0.0)
    sign = stand_in_runs(PAPER)
    history.add(PAPER, sign)
    history.set_shown(1, True)
    assert history.overlays(sign) == []  # the run on screen is not drawn twice
    sat_config = PAPER.with_values({"case": "sat"})
    sat = stand_in_runs(sat_config)
    history.add(sat_config, sat)
    history.set_shown(2, True)
    (overlay,) = history.overlays(sat)
    assert (overlay.key, overlay.results) == ("run1", sign)
    assert overlay.label == f"{history.get(1).name} ({CASE_LABELS['sign']})"
    # Back in Case 1, the same-case run keeps its bare name, the other is labelled.
    back = stand_in_runs(g0(16.0))
    history.add(g0(16.0), back)
    labels = [o.label for o in history.overlays(back)]
    assert labels == [history.get(1).name, f"{history.get(2).name} (Case 2)"]
    history.hide_all()
    assert history.overlays(back) == []


def test_the_tables_show_the_diff_and_each_overlays_worst_joint_metrics():
    short = PAPER.with_values(SHORT)
    current = sims.simulate_all(short)
    kept_config = short.with_values({"antsmc.g0": 25.0})
    kept = sims.simulate_all(kept_config)
    history = RunHistory(transient_s=0.0)
    old, _ = history.add(kept_config, kept)
    new, _ = history.add(short, current)
    history.set_shown(old.number, True)
    page = diff_html(old, new)
    assert "1 setting differs" in page and "g₀ (rad^(1-γ)/s²)" in page
    assert ">25</td><td>→</td>" in page and ">15</td></tr>" in page
    table = comparison_html(new.name, current, history.overlays(current))
    assert table.count("<th ") == 2 and "g₀: 15 → 25" in table  # the overlay's tooltip
    worst = max(kept["antsmc"].metrics.max_abs_error)
    row = next(
        r
        for r in table.split("<tr>")
        if r.startswith(
            '<td style="padding:1px 6px">max |e| (rad) <span style="color:#d62728">ANTSMC'
        )
    )
    assert f">{worst:.2e}</td>" in row or f">{worst:.3g}</td>" in row
    current_cell, kept_cell = row.split("<td ")[2:]
    lowest = [current_cell, kept_cell][
        int(np.argmin([max(current["antsmc"].metrics.max_abs_error), worst]))
    ]
    assert [c for c in (current_cell, kept_cell) if "background" in c] == [lowest]
    assert comparison_html(new.name, current, []) == ""


# --- The panel of a session, driven from Python --------------------------------------------


@pytest.fixture
def tab(server):
    with fake_tab(server, autoplay=False) as session:
        session.history.history.transient_s = 0.0  # every run is kept, however fast
        yield session


def run(tab: Session, **values) -> None:
    assert tab.apply_config(tab.config.with_values({**SHORT, **values}))
    assert tab.worker.wait_idle(IDLE_TIMEOUT)


def legend(tab: Session, joint: int = 0) -> list[str]:
    return [s["label"] for s in tab.charts.handles[joint].series]


def test_every_run_is_kept_named_and_listed_newest_first(tab):
    run(tab)
    run(tab, **{"antsmc.g0": 25.0})
    names = [e.name for e in tab.history.history.entries]
    assert names == ["Run 1: paper_case_1", "Run 2: duration 1, window_start 0.2", "Run 3: g₀ 25"]
    assert tab.history.run.options == tuple(reversed(names))
    assert tab.history.run.value == "Run 3: g₀ 25"  # the list follows the newest run
    assert tab.history.history.current_entry(tab.results) is tab.history.history.latest


def test_a_run_chosen_in_the_list_is_drawn_dashed_with_its_name_and_exported(tab):
    run(tab)
    first = tab.history.history.latest
    run(tab, **{"antsmc.g0": 25.0})
    tab.history.run.value = first.name  # as a user choosing it in the list
    tab.history.shown.value = True
    labels = legend(tab)
    overlaid = [s for s in tab.charts.handles[0].series if s["label"].startswith(first.name)]
    assert [s["label"] for s in overlaid] == [
        f"{first.name} · {n}" for n in ("SMC", "NTSMC", "ANTSMC")
    ]
    assert all("dash" in s and s["alpha"] < 1 for s in overlaid)
    assert labels.index(overlaid[-1]["label"]) < labels.index("SMC")  # under the current
    data = tab.charts.handles[0].data[labels.index(f"{first.name} · ANTSMC")]
    assert np.nanmax(data) == pytest.approx(np.max(first.results["antsmc"].q[:, 0]), abs=1e-9)
    # The metrics get the comparison table, a column per run.
    assert 'id="history-comparison"' in tab.history._table.content
    assert tab.history._table.content.count("<th ") == 2

    tab.files.download("csv")
    tab.files.download("metrics")
    text = next(c for n, c in tab.client.downloads.items() if "_runs_" in n).decode()
    assert f"# {first.key} config ({first.name}): " in text
    header = next(csv.reader(io.StringIO(text.split("\n", 2)[2])))
    assert f"{first.key}.antsmc.q1 (rad)" in header and "antsmc.q1 (rad)" in header
    metrics = next(c for n, c in tab.client.downloads.items() if "_metrics_" in n).decode()
    assert metrics.splitlines()[0].endswith(
        f"ntsmc,{first.key}.antsmc,{first.key}.smc,{first.key}.ntsmc"
    )

    tab.history.shown.value = False
    assert not any(label.startswith(first.name) for label in legend(tab))
    assert tab.history._table.content == ""


def test_renaming_the_chosen_run_renames_its_overlay_and_a_taken_name_is_refused(tab):
    run(tab)
    first = tab.history.history.latest
    tab.history.show_current()
    run(tab, **{"antsmc.g0": 25.0})
    tab.history.run.value = first.name
    tab.history.name.value = "paper gains"
    tab.history._rename.value = True  # a click: buttons always fire
    assert tab.history.run.value == "paper gains"
    assert "paper gains · ANTSMC" in legend(tab)
    tab.history.run.value = tab.history.history.latest.name
    tab.history.name.value = "paper gains"
    tab.history._rename.value = True
    assert tab.client.notifications[-1][:2] == (
        "Name refused",
        f"name: run {first.number} is already called 'paper gains'",
    )
    assert tab.history.name.value == tab.history.history.latest.name  # shown as it is


def test_the_settings_diff_compares_the_two_chosen_runs(tab):
    run(tab)
    first = tab.history.history.latest
    run(tab, **{"antsmc.g0": 25.0, "eps": 0.2})
    assert tab.history.other.value == tab.history.history.latest.name
    tab.history.run.value = first.name
    diff = tab.history._diff.content
    assert "2 settings differ" in diff and "ε*" in diff and "g₀" in diff
    assert ">15</td><td>→</td>" in diff and ">25</td></tr>" in diff


def test_a_case_change_labels_the_overlays_of_the_other_case_and_says_so(tab):
    run(tab)
    first = tab.history.history.latest
    tab.history.show_current()
    seen = len(tab.client.notifications)
    run(tab, case="sat")
    assert f"{first.name} (Case 1) · ANTSMC" in legend(tab)
    title, body, _ = tab.client.notifications[seen]
    assert title == "Now Case 2 (sat)" and f"{first.name} (Case 1)" in body
    # Back in Case 1 the label goes, and no notification (nothing of the other case shown).
    seen = len(tab.client.notifications)
    run(tab, case="sign", **{"antsmc.g0": 20.0})
    assert f"{first.name} · ANTSMC" in legend(tab)
    assert not any(n[0].startswith("Now Case") for n in tab.client.notifications[seen:])


def test_the_steps_of_a_change_under_way_leave_one_run(tab):
    tab.history.history.transient_s = 3600.0  # every run passes: the next replaces it
    tab.history.show_current()  # but a shown one stays
    for value in (20.0, 22.0, 25.0):
        run(tab, **{"antsmc.g0": value})
    assert tab.runs_shown == 4  # each was shown, one is kept
    (first, last) = tab.history.history.entries
    assert (first.number, last.number) == (1, 2) and last.config == tab.config
    assert tab.history.history.current_entry(tab.results) is last
    assert tab.history.run.options == (last.name, first.name)


def test_twenty_paper_length_runs_stay_in_a_tabs_history(tab):
    paper = tab.results  # the tab's first run: the paper's Case 1, 20 s, dt 1e-3
    assert paper["antsmc"].config.duration == 20.0 and len(paper["antsmc"].time) == 20001
    history = tab.history.history
    assert history.max_bytes == MAX_BYTES and history.max_runs == MAX_RUNS
    for i in range(MAX_RUNS):
        config = PAPER.with_values({"antsmc.g0": 20.0 + i})
        tab.history.on_result(config, paper)
    # All twenty stay (the tab's first run went: the history keeps MAX_RUNS runs).
    assert [e.config.antsmc.g0 for e in history.entries] == [20.0 + i for i in range(20)]
    assert history.nbytes <= MAX_BYTES


class FakeClock:
    """`time` as `app.panels.history` reads it, at a time the test sets."""

    def __init__(self, now: float):
        self.now = now

    def monotonic(self) -> float:
        return self.now


class HeldRuns:
    """Each run the tab's worker delivers waits at the history's door until the test lets
    it in, at a time of the test's choosing on `clock`: runs that take that long."""

    def __init__(self, panel, clock: FakeClock):
        self._deliver, self._clock = panel.on_result, clock
        self._waiting: queue.Queue = queue.Queue()
        panel.on_result = self._hold

    def _hold(self, config, results) -> None:
        arrival: queue.Queue = queue.Queue()
        done = threading.Event()
        self._waiting.put((config, arrival, done))
        self._clock.now = arrival.get(timeout=IDLE_TIMEOUT)
        self._deliver(config, results)
        done.set()

    def let_in(self, at: float) -> sims.SimulationConfig:
        """The next run at the door arrives at `at`; its settings."""
        config, arrival, done = self._waiting.get(timeout=IDLE_TIMEOUT)
        arrival.put(at)
        assert done.wait(IDLE_TIMEOUT)
        return config


def test_a_two_second_drag_with_slow_runs_leaves_one_run(tab, monkeypatch):
    """Bug 4 as reported: a 2 s drag left 3 runs. Runs take 2.5 s (a loaded machine),
    the drag changes g₀ every 0.1 s; the baseline was set 3 s before the drag."""
    tab.history.history.transient_s = app.panels.history.TRANSIENT_S
    start = time.monotonic() + 1000.0  # after the tab's first run
    clock = FakeClock(start)
    monkeypatch.setattr(app.panels.history, "time", clock)
    held = HeldRuns(tab.history, clock)
    baseline = tab.config.with_values(SHORT)
    assert tab.apply_config(baseline)
    held.let_in(start + 2.5)
    final = baseline
    for i in range(21):
        clock.now = start + 3.0 + 0.1 * i
        final = baseline.with_values({"antsmc.g0": 16.0 + i})
        assert tab.apply_config(final)
        if i == 4:
            held.let_in(start + 3.45)  # a step's run; the worker takes the newest next
    if held.let_in(start + 5.95) != final:
        held.let_in(start + 8.45)  # the last value's own run
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    entries = tab.history.history.entries
    assert [e.config for e in entries] == [PAPER, baseline, final]
    assert tab.history.history.current_entry(tab.results) is entries[-1]


def test_a_dropped_overlay_is_said_in_a_notification(tab):
    tab.history.history.max_runs = 1
    run(tab)
    tab.history.show_current()
    first = tab.history.history.latest
    run(tab, **{"antsmc.g0": 20.0})  # one run kept: the shown one goes
    title, body, _ = tab.client.notifications[-1]
    assert title == "Overlay dropped" and body.startswith(first.name)
    assert first.number not in [e.number for e in tab.history.history.entries]
    assert "dropped run" in tab.history._status.content
    assert not any(label.startswith(first.name) for label in legend(tab))


def test_overlays_shown_while_runs_arrive_never_break_a_redraw(tab):
    """Callback threads toggling an overlay while the worker thread delivers runs: every
    redraw finds a consistent history (no exception, the last state drawn)."""
    run(tab)
    errors: list[BaseException] = []
    stop = threading.Event()

    def toggle() -> None:
        try:
            while not stop.is_set():
                latest = tab.history.history.latest
                tab.history.show_run(latest.number, True)
                tab.history.hide_all()
        except BaseException as error:  # noqa: BLE001 - reported below
            errors.append(error)

    thread = threading.Thread(target=toggle)
    thread.start()
    try:
        for value in (20.0, 21.0, 22.0):
            run(tab, **{"antsmc.g0": value})
    finally:
        stop.set()
        thread.join()
    assert errors == []
    tab.history.hide_all()
    assert not any(label.startswith("Run ") for label in legend(tab))


def test_a_closed_tab_frees_every_run_its_history_kept(server):
    executor = ThreadPoolExecutor(max_workers=3)
    session = Session(FakeClient(server), executor, autoplay=False)
    session.history.history.transient_s = 0.0
    try:
        assert session.worker.wait_idle(IDLE_TIMEOUT)
        run(session)
        session.history.show_current()
        run(session, **{"antsmc.g0": 25.0})
        kept = [weakref.ref(r) for e in session.history.history.entries for r in e.results.values()]
        assert len(kept) == 9  # three runs of three controllers
    finally:
        session.close()
        executor.shutdown(wait=True)
        server.gui.reset()
    del session
    gc.collect()
    assert [ref for ref in kept if ref() is not None] == []


# --- In the browser --------------------------------------------------------------------------


@pytest.fixture(scope="module")
def page():
    with dashboard_page(autoplay=False, wait_for_run=False) as (tab, _, dashboard):
        yield tab, dashboard


def wait_for_runs(page, at_least: int) -> None:
    page.wait_for_function(
        f"Number(document.querySelector('#sim-status')?.dataset.runs) >= {at_least}",
        timeout=WAIT_MS,
        polling="raf",
    )


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_two_runs_and_the_first_shown_as_an_overlay_in_the_browser(page):
    page, dashboard = page
    wait_for_runs(page, 1)
    deadline = time.monotonic() + WAIT_MS / 1000
    while not any(s is not None for s in dashboard.sessions.values()):
        assert time.monotonic() < deadline, "no session"
        time.sleep(0.05)
    session = next(s for s in dashboard.sessions.values() if s is not None)
    session.history.history.transient_s = 0.0  # the test changes g₀ faster than a user
    first = session.history.history.latest.name
    assert session.apply_config(session.config.with_values({"antsmc.g0": 25.0}))
    wait_for_runs(page, 2)

    page.get_by_role("tab", name="History").click()
    page.get_by_label("Run", exact=True).click()
    page.get_by_role("option", name=first).click()
    page.get_by_text("Overlay on the plots").click()
    page.wait_for_function(
        "name => [...document.querySelectorAll('.u-legend .u-series')]"
        ".some(s => s.textContent.includes(name + ' · ANTSMC'))",
        arg=first,
        timeout=WAIT_MS,
    )
    OUTPUT.mkdir(exist_ok=True)
    page.screenshot(path=OUTPUT / "history_01_tab.png")
    page.get_by_role("tab", name="Plots").click()
    page.wait_for_selector("#history-comparison", timeout=WAIT_MS)
    legend_texts = page.locator(".u-legend").first.inner_text()
    for name in ("SMC", "NTSMC", "ANTSMC"):
        assert f"{first} · {name}" in legend_texts
    page.screenshot(path=OUTPUT / "history_02_overlay.png")
    assert page.locator("#history-comparison th[title]").count() == 2  # current, overlay
    # The paper's Fig. 4 view: g₀ = 15 (dashed) against 25.
    page.get_by_role("button", name="Error").click()
    page.get_by_text("log |e|").click()
    page.wait_for_function(
        "[...document.querySelectorAll('.u-title')].some(t => t.textContent.includes('log₁₀'))",
        timeout=WAIT_MS,
    )
    page.locator(".uplot").first.screenshot(path=OUTPUT / "history_03_log_error.png")
    page.locator("#history-comparison").scroll_into_view_if_needed()
    page.locator("#history-comparison").screenshot(path=OUTPUT / "history_04_table.png")


def test_the_tabs_histories_share_one_budget():
    from app.panels.history import MAX_BYTES
    from app.server import HISTORY_BUDGET_BYTES, Dashboard

    dashboard = Dashboard("127.0.0.1", 0, max_sessions=128, verbose=False)
    try:
        assert dashboard.history_bytes == HISTORY_BUDGET_BYTES // 128 < MAX_BYTES
        client = FakeClient(dashboard.server)
        dashboard._connect(client)  # the session is built on the dashboard's opening pool
        deadline = time.monotonic() + 60.0
        while (session := dashboard.sessions[client.client_id]) is None:
            assert time.monotonic() < deadline, "the session was not built"
            time.sleep(0.01)
        assert session.history.history.max_bytes == dashboard.history_bytes
        dashboard._disconnect(client)
    finally:
        dashboard.close()


def test_a_run_many_tabs_share_is_made_compact_once_and_freed_with_it():
    # The result cache hands the first run of a preset to every tab: its kept form is
    # made once and goes when the run goes.
    results = sims.simulate_all(sims.SimulationConfig(duration=0.5, window_start=0.0))
    first, again = kept_runs.keep(results), kept_runs.keep(dict(results))
    assert all(first[name] is again[name] for name in results)
    kept = weakref.ref(first["antsmc"])
    del first, again, results
    gc.collect()
    assert kept() is None
