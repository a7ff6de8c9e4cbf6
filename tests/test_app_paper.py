"""The Paper tab: driven from Python on a FakeClient (every claim's verdict once both
cases have run, equal to `sims.paper.claims` on runs made here; "waiting for Case 2" until the
other case is in; "Beyond the paper": the comparisons' verdicts on the rivals' runs,
waiting until they are in; a newer change stops the other case; a claim's button sets up the
Plots tab and the case; the paper's levels on the log |e| view), then once in headless
Chromium with a screenshot in test-output/."""

from __future__ import annotations

import html
import re
import threading
import time

import numpy as np
import pytest
from chromium import OUTPUT, WAIT_MS, dashboard_page
from fakes import IDLE_TIMEOUT, fake_tab

import sims
from app.panels import paper
from app.panels.paper import CLAIMS_BY_ID, PLOTS, claim_view
from app.session import Session
from app.views.plots import QUANTITIES
from sims.controllers import ALL_CONTROLLERS
from sims.paper.claims import (
    CLAIMS,
    COMPARISONS,
    SPANS,
    evaluate_claims,
    evaluate_comparisons,
    order_range,
    span_range,
)

VERDICT = re.compile(r'id="paper-claim-([\w-]+)" data-verdict="([\w ]+)"')
COMPARISON = re.compile(r'id="paper-comparison-([\w-]+)" data-verdict="([^"]+)"')


def open_tab(server):
    """A session on a FakeClient (no result cache: the other case always runs)."""
    return fake_tab(server, threads=8, autoplay=False)


def settle(tab: Session) -> None:
    assert tab.worker.wait_idle(IDLE_TIMEOUT)
    deadline = time.monotonic() + IDLE_TIMEOUT
    while tab.paper.busy or tab.worker.busy:  # the panel starts after the run is shown
        assert time.monotonic() < deadline, "the Paper tab never finished"
        assert tab.paper.wait_idle(IDLE_TIMEOUT) and tab.worker.wait_idle(IDLE_TIMEOUT)


def shown(tab: Session) -> dict[str, tuple[str, str]]:
    """Per claim id: (verdict attribute, card text) as the tab shows them."""
    out = {}
    for claim_id, card in tab.paper._cards.items():
        match = VERDICT.search(card.content)
        assert match and match.group(1) == claim_id
        out[claim_id] = (match.group(2), card.content)
    return out


def compared(tab: Session) -> dict[str, tuple[str, str]]:
    """Per comparison id: (verdict attribute, card text) as the tab shows them."""
    out = {}
    for comparison_id, card in tab.paper._comparisons.items():
        match = COMPARISON.search(card.content)
        assert match and match.group(1) == comparison_id
        out[comparison_id] = (match.group(2), card.content)
    return out


def click(tab: Session, claim_id: str) -> None:
    """As a click in the browser: a button's callbacks run on assignment."""
    tab.paper._buttons[claim_id].value = True


def test_every_claim_has_a_plot_a_span_and_the_error_orders_are_the_claims():
    assert {claim.series for claim in CLAIMS} <= set(PLOTS)
    assert set(PLOTS.values()) <= set(QUANTITIES)
    assert all(claim.span in SPANS for claim in CLAIMS)
    config = sims.preset("paper_case_1")
    assert span_range("initial", config) == (0.0, 0.5)
    assert span_range("window", config) == (config.window_start, config.duration)
    for claim in CLAIMS:
        if claim.orders:  # the stated orders are what the criterion tests
            low, high = order_range(*claim.orders)
            assert f"[{low:.0e}, {high:.0e})" in claim.criterion
    torque = claim_view(CLAIMS_BY_ID["c2-initial-torque"], config)
    assert (torque.case, torque.quantity, torque.time_range) == ("sat", "Torque", (0.0, 0.5))
    both = claim_view(CLAIMS_BY_ID["c2-smallest-degradation"], config)
    assert both.case == "sign" and both.log_error is True


def test_the_other_case_waits_then_every_claim_gets_the_verdict_of_both_runs(server, monkeypatch):
    gate, held = threading.Event(), threading.Event()
    real = paper.run_batch

    def gated(pool, turns, configs, **options):
        held.set()
        assert gate.wait(IDLE_TIMEOUT)
        return real(pool, turns, configs, **options)

    monkeypatch.setattr(paper, "run_batch", gated)
    with open_tab(server) as tab:
        assert held.wait(IDLE_TIMEOUT)
        deadline = time.monotonic() + IDLE_TIMEOUT
        while shown(tab)["c1-chattering"][0] == "waiting":  # Case 1 is published first
            assert time.monotonic() < deadline
            time.sleep(0.02)
        for claim in CLAIMS:
            verdict, text = shown(tab)[claim.id]
            if claim.case == "sign":
                assert verdict in ("reproduced", "not reproduced")
            else:
                assert verdict == "waiting" and "waiting for Case 2" in text
        assert "running in the background" in tab.paper._status.content
        assert {v for v, _ in compared(tab).values()} == {"waiting"}
        waiting = html.escape(paper.RIVALS_WAITING)
        assert all(waiting in text for _, text in compared(tab).values())
        gate.set()
        settle(tab)

        # The verdicts and numbers are those of sims.paper.claims on both cases run here.
        config = tab.config
        runs = {
            case: sims.simulate_all(config.with_values({"case": case}), ALL_CONTROLLERS)
            for case in ("sign", "sat")
        }
        expected = evaluate_claims(runs)
        cards = shown(tab)
        for outcome in expected:
            verdict, text = cards[outcome.claim.id]
            assert verdict == outcome.verdict
            assert outcome.measured.split(";")[0].replace("|", "") in text.replace("|", "")
        reproduced = sum(o.reproduced for o in expected)
        assert f"{reproduced} of {len(CLAIMS)} reproduced (0 waiting)" in tab.paper._status.content

        # Beyond the paper: the verdicts of sims.paper.claims on the rivals' runs made here.
        comparisons = evaluate_comparisons(runs)
        assert len(comparisons) == len(COMPARISONS)
        cards = compared(tab)
        for outcome in comparisons:
            verdict, text = cards[outcome.comparison.id]
            assert verdict == outcome.verdict
            assert outcome.measured.split(";")[0].replace("|", "") in text.replace("|", "")
        applicable = [o for o in comparisons if o.holds is not None]
        assert (
            f"{sum(bool(o.holds) for o in applicable)} of {len(applicable)} hold"
            in tab.paper._comparisons_status.content
        )


def test_a_newer_change_stops_the_other_case_and_it_reruns_for_the_new_settings(
    server, monkeypatch
):
    calls, real = [], paper.run_batch

    def recording(pool, turns, configs, *, stopped, **options):
        """The first call is held until the panel says stop (a long run would be)."""
        g0 = configs[0].antsmc.g0
        if not calls:
            calls.append([g0, "holding"])
            deadline = time.monotonic() + IDLE_TIMEOUT
            while not stopped() and time.monotonic() < deadline:
                time.sleep(0.01)
            calls[0][1] = "stopped" if stopped() else "never stopped"
        else:
            calls.append([g0, "ran"])
        return real(pool, turns, configs, stopped=stopped, **options)

    monkeypatch.setattr(paper, "run_batch", recording)
    with open_tab(server) as tab:
        deadline = time.monotonic() + IDLE_TIMEOUT
        while not calls:
            assert time.monotonic() < deadline
            time.sleep(0.01)
        first_g0 = calls[0][0]
        tab.controls.handle("antsmc.g0").value = 33.0
        settle(tab)
        # The new settings' other case, then their rivals' runs of both cases.
        assert calls == [[first_g0, "stopped"], [33.0, "ran"], [33.0, "ran"]]
        assert first_g0 != 33.0
        assert tab.results["antsmc"].config.antsmc.g0 == 33.0
        assert all(verdict != "waiting" for verdict, _ in shown(tab).values())
        assert all(verdict != "waiting" for verdict, _ in compared(tab).values())


def test_a_claim_sets_up_its_case_plot_log_view_and_time_span(server):
    with open_tab(server) as tab:
        settle(tab)
        assert tab.config.case == "sign"

        # A Case 2 claim about the first 0.5 s of torque, from Case 1.
        click(tab, "c2-initial-torque")
        settle(tab)
        assert tab.config.case == "sat" and tab.results["antsmc"].config.case == "sat"
        assert tab.view.quantity == "Torque" and tab.view.time_range == (0.0, 0.5)
        handle = tab.charts.handles[0]
        assert handle.scales["x"]["range"] == [0.0, 0.5]
        assert handle.title.endswith("0–0.5 s")
        assert "Case 2 · Torque · 0–0.5 s" in tab.paper._shown.content

        # A Case 1 error order: log |e| over the metric window, the paper's levels drawn.
        click(tab, "c1-proposed-error-order")
        settle(tab)
        assert tab.config.case == "sign"
        assert tab.view.quantity == "Error" and tab.view.log_error
        assert tab.view_controls.log_box.value
        window = (tab.config.window_start, tab.config.duration)
        assert tab.view.time_range == window
        assert handle.scales["x"]["range"] == list(window)
        levels = {
            s["label"]: np.unique(d).tolist()
            for s, d in zip(handle.series, handle.data)
            if s["label"].startswith("paper:")
        }
        assert levels == {
            "paper: ANTSMC ~10^-6 rad": [-6.0],
            "paper: SMC, NTSMC ~10^-4 rad": [-4.0],
            "paper: SMC, NTSMC ~10^-5 rad": [-5.0],
        }
        assert all("dash" in s for s in handle.series if s["label"].startswith("paper:"))
        # A hidden controller's level goes with it.
        tab.view_controls.visible["antsmc"].value = False
        assert [s["label"] for s in handle.series if s["label"].startswith("paper:")] == [
            "paper: SMC, NTSMC ~10^-4 rad",
            "paper: SMC, NTSMC ~10^-5 rad",
        ]
        tab.view_controls.visible["antsmc"].value = True

        # A claim of both cases keeps the case: no new run is asked for.
        requests = tab.worker.requests
        click(tab, "c2-smallest-degradation")
        settle(tab)
        assert tab.worker.requests == requests and tab.config.case == "sign"

        # The levels are the log view's only; Case 2 has its own.
        tab.view_controls.log_box.value = False
        assert not any(s["label"].startswith("paper:") for s in handle.series)
        tab.view_controls.log_box.value = True
        assert tab.apply_config(tab.config.with_values({"case": "sat"}))
        settle(tab)
        labels = {s["label"] for s in handle.series if s["label"].startswith("paper:")}
        assert labels == {"paper: ANTSMC ~10^-6 rad", "paper: SMC, NTSMC ~10^-3 rad"}

        tab.paper._whole.value = True
        assert tab.view.time_range is None
        assert handle.scales["x"]["range"] == [0.0, tab.config.duration]


# --- In headless Chromium -----------------------------------------------------------


@pytest.mark.browser
@pytest.mark.filterwarnings("ignore:Queued a .* on a closed connection:UserWarning")
def test_the_paper_tab_in_the_browser():
    OUTPUT.mkdir(exist_ok=True)
    with dashboard_page(autoplay=False) as (page, session, _):
        # force: a plain click would wait for the busy page (software WebGL) to hold still.
        page.get_by_role("tab", name="Paper").click(force=True)
        page.wait_for_function(
            "document.querySelector('#paper-status')?.textContent.includes('(0 waiting)')",
            timeout=WAIT_MS,
        )
        verdicts = page.eval_on_selector_all(
            "[id^=paper-claim-]", "cards => cards.map(c => c.dataset.verdict)"
        )
        assert len(verdicts) == len(CLAIMS) and "waiting" not in verdicts
        page.wait_for_function(
            "document.querySelector('#paper-comparisons-status')?.textContent.includes('hold')",
            timeout=WAIT_MS,
        )
        page.screenshot(path=OUTPUT / "paper_tab.png")
        page.locator("#paper-comparisons-status").scroll_into_view_if_needed()
        page.screenshot(path=OUTPUT / "paper_beyond.png")

        page.get_by_role("button", name="Show: Case 2 · Torque · 0–0.5 s").dispatch_event("click")
        page.wait_for_function(
            "document.querySelector('#paper-shown')?.textContent.includes('Torque')",
            timeout=WAIT_MS,
        )
        page.get_by_role("tab", name="Plots").click(force=True)
        page.wait_for_function(
            "[...document.querySelectorAll('.u-title')].some(t => "
            "t.textContent.includes('torque') && t.textContent.includes('0–0.5 s'))",
            timeout=WAIT_MS,
        )
        assert session.worker.wait_idle(WAIT_MS / 1000)
        assert session.results["antsmc"].config.case == "sat"
        page.wait_for_function(  # the status line says Case 2's run is shown
            "Number(document.querySelector('#sim-status')?.dataset.runs) >= 2",
            timeout=WAIT_MS,
            polling="raf",
        )
        page.screenshot(path=OUTPUT / "paper_initial_torque.png")

        page.get_by_role("tab", name="Paper").click(force=True)
        page.get_by_role(
            "button", name=re.compile(r"^Show: Case 1 · log \|e\|")
        ).first.dispatch_event("click")
        page.get_by_role("tab", name="Plots").click(force=True)
        page.wait_for_function(
            "[...document.querySelectorAll('.u-legend')].some(l => "
            "l.textContent.includes('paper: ANTSMC'))",
            timeout=WAIT_MS,
        )
        page.screenshot(path=OUTPUT / "paper_error_orders.png")


def test_a_tab_is_idle_once_its_run_and_the_other_case_are_done(server):
    with open_tab(server) as session:
        assert session.apply_config(
            session.config.with_values({"duration": 1.0, "window_start": 0.2, "antsmc.g0": 17.0})
        )
        assert session.wait_idle(IDLE_TIMEOUT)
        assert not session.worker.busy and not session.paper.busy
        assert session.results["antsmc"].config.antsmc.g0 == 17.0
