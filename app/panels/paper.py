"""The "Paper" tab: every claim of the paper's Section IV-V checked on the tab's runs.

The claims (`sims.paper.claims`) need both cases. The tab's own case is its nominal run
(`on_result`: of the paper's three controllers, whatever set the tab runs; those not in
its set run here too); the other one, the same settings with `case` switched (one run of
the three controllers), runs at BACKGROUND priority on the shared pool (`app.runtime.background`),
or comes from the shared result cache when some tab already ran it. Any newer change of
the settings stops it; until it is in, its claims say "waiting for Case N". Each claim
shows its verdict, what the paper says and the numbers measured, and has a button that
sets up the Plots tab to show it: the claim's case (applied through `apply_config`,
only if different), the plot quantity, the log |e| view for the error orders, and the
span of time the claim is about (`sims.paper.claims.span_range`).

Below them, "Beyond the paper": the paper's comparisons applied to the proposed law against
each rival (`sims.paper.claims.COMPARISONS`). The rivals' runs of both cases (those not in
the tab's own run) run after the other case's, the same way; until they are in, the
section says "waiting for the rivals' runs".

The claims are the paper's, on its 3-DOF PUMA560: when the tab runs another robot, the
tab says so (each claim "waiting for the PUMA560") and runs nothing.

Threads: the session's worker thread hands over each nominal result (`on_result`); the
panel's `JobRunner` thread (`app.runtime.panel.BackgroundPanel`) evaluates the claims, runs the
other case and writes the claims' text; viser's callback threads run the buttons
(`show`, `show_whole_run`). `_lock` guards `_nominal` and `_complete`.
"""

from __future__ import annotations

import html
import threading
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from app.runtime.background import run_batch
from app.runtime.panel import BackgroundPanel, PanelContext, line_html
from app.runtime.worker import RunOutcome
from sims import CONTROLLERS, SimulationConfig, SimulationResult, robots
from sims.controllers import CASES, CONTROLLER_NAMES, RIVALS
from sims.paper.claims import (
    CASE_NAMES,
    CLAIMS,
    COMPARISONS,
    Claim,
    ClaimOutcome,
    ComparisonOutcome,
    evaluate_claims,
    evaluate_comparisons,
    span_range,
)

CASE_NUMBERS = {case.name: case.number for case in CASES}
OTHER_CASE = {a.name: b.name for a, b in zip(CASES, reversed(CASES), strict=True)}  # two cases
# The plot (a key of app.views.plots.QUANTITIES) that shows each series a claim is about.
PLOTS = {
    "tracking_error": "Error",
    "torque": "Torque",
    "sliding_variable": "Sliding s",
    "adaptive_gain": "Gain Ψ̂",
}
# The status line's addition when the tab runs another set than the paper's three.
OWN_RUNS_NOTE = " (the claims are on the paper's three controllers, run here for them)"
GROUPS = (*CASE_NUMBERS, "both")  # one folder per claim case, in this order
COLORS = {"reproduced": "#2b8a3e", "not reproduced": "#c92a2a", "waiting": "#868e96"}
MARKS = {"reproduced": "✓", "not reproduced": "✗", "waiting": "…"}
CLAIMS_BY_ID = {claim.id: claim for claim in CLAIMS}
RIVALS_WAITING = "waiting for the rivals' runs"
PUMA = "the PUMA560"  # what every claim waits for on another robot
PUMA_ONLY = (
    "The paper's claims are on its 3-DOF PUMA560; this tab runs the {title}. "
    "Choose the PUMA560 (3-DOF) as the Robot to check them."
)
# A comparison's verdict -> the colour and mark of the claims' verdict it reads like.
COMPARISON_VERDICTS = {"holds": "reproduced", "does not hold": "not reproduced"}


@dataclass(frozen=True)
class ClaimView:
    """What the Plots tab shows for a claim: the case to run, the plot, the log |e| view
    (None: left as it is, the plot is not the error) and the time range (None: all)."""

    case: str
    quantity: str
    log_error: bool | None
    time_range: tuple[float, float] | None

    def text(self) -> str:
        """E.g. "Case 2 · Torque · 0–0.5 s"."""
        plot = "log |e|" if self.quantity == "Error" and self.log_error else self.quantity
        span = (
            "whole run"
            if self.time_range is None
            else f"{self.time_range[0]:g}–{self.time_range[1]:g} s"
        )
        return f"Case {CASE_NUMBERS[self.case]} · {plot} · {span}"


def claim_view(claim: Claim, config: SimulationConfig) -> ClaimView:
    """The view that shows `claim` under `config` (a claim of both cases keeps its case)."""
    quantity = PLOTS[claim.series]
    return ClaimView(
        claim.case if claim.case in OTHER_CASE else config.case,
        quantity,
        claim.log_scale if quantity == "Error" else None,
        span_range(claim.span, config),
    )


def waiting_for(claim: Claim, have: Sequence[str]) -> str | None:
    """The case a claim still needs ("Case 2"), None when `have` holds every case it needs."""
    needed = tuple(OTHER_CASE) if claim.case == "both" else (claim.case,)
    missing = [case for case in needed if case not in have]
    return f"Case {CASE_NUMBERS[missing[0]]}" if missing else None


@dataclass(frozen=True)
class ClaimState:
    """One claim as the tab shows it: an outcome, or what it waits for."""

    claim: Claim
    outcome: ClaimOutcome | None
    waiting: str | None  # "Case 2", "the first run"

    @property
    def verdict(self) -> str:
        return "waiting" if self.outcome is None else self.outcome.verdict


def claim_states(results: dict[str, dict[str, SimulationResult]]) -> list[ClaimState]:
    """Every claim's state for the cases in `results` (case -> controller -> result):
    evaluated when its cases are all there, else waiting for the missing one."""
    ready = [c for c in CLAIMS if waiting_for(c, tuple(results)) is None]
    outcomes = {o.claim.id: o for o in evaluate_claims(results, ready)}
    return [ClaimState(c, outcomes.get(c.id), waiting_for(c, tuple(results))) for c in CLAIMS]


def card_html(state: ClaimState) -> str:
    """A claim's verdict, what the paper says, the numbers measured and the criterion."""
    claim, verdict = state.claim, state.verdict
    color = COLORS[verdict]
    headline = f"waiting for {state.waiting}" if state.outcome is None else verdict
    measured = "–" if state.outcome is None else html.escape(state.outcome.measured)
    return (
        f'<div id="paper-claim-{claim.id}" data-verdict="{verdict}" class="paper-text" '
        f'style="font-size:0.78em;border-left:3px solid {color};padding:1px 0 1px 6px">'
        f'<div><b style="color:{color}">{MARKS[verdict]} {html.escape(headline)}</b> · '
        f"{html.escape(claim.source)}</div>"
        f"<div><i>paper</i>: {html.escape(claim.text)}</div>"
        f"<div><i>measured</i>: {measured}</div>"
        f'<div style="color:#868e96"><i>test</i>: {html.escape(claim.criterion)}</div>'
        "</div>"
    )


def comparison_html(comparison_id: str, outcome: ComparisonOutcome | None) -> str:
    """A comparison's verdict (or "waiting for the rivals' runs"), its rival, the paper's
    claim it applies and the numbers measured."""
    comparison = next(c for c in COMPARISONS if c.id == comparison_id)
    verdict = "waiting" if outcome is None else outcome.verdict
    look = COMPARISON_VERDICTS.get(verdict, "waiting")  # "not applicable: ..." is grey
    headline = RIVALS_WAITING if outcome is None else verdict
    measured = "–" if outcome is None else html.escape(outcome.measured)
    criterion = "–" if comparison.claim is None else html.escape(comparison.claim.criterion)
    return (
        f'<div id="paper-comparison-{comparison.id}" data-verdict="{html.escape(verdict)}" '
        f'class="paper-text" style="font-size:0.78em;border-left:3px solid '
        f'{COLORS[look]};padding:1px 0 1px 6px">'
        f'<div><b style="color:{COLORS[look]}">{MARKS[look]} {html.escape(headline)}</b> · '
        f"vs {html.escape(CONTROLLER_NAMES[comparison.rival])} · "
        f"{html.escape(CASE_NAMES[comparison.case])} · <i>{comparison.paper_claim}</i></div>"
        f"<div><i>measured</i>: {measured}</div>"
        f'<div style="color:#868e96"><i>test</i>: {criterion}</div>'
        "</div>"
    )


def comparisons_status(outcomes: Sequence[ComparisonOutcome]) -> str:
    """E.g. "9 of 15 hold (1 not applicable)"."""
    applicable = [o for o in outcomes if o.holds is not None]
    return (
        f"{sum(bool(o.holds) for o in applicable)} of {len(applicable)} hold "
        f"({len(outcomes) - len(applicable)} not applicable)"
    )


def status_text(states: Sequence[ClaimState], config: SimulationConfig) -> str:
    """E.g. "13 of 18 reproduced (0 waiting) · Case 1 from this tab's run, Case 2 run in
    the background"."""
    done = [s for s in states if s.outcome is not None]
    reproduced = sum(s.outcome.reproduced for s in done)
    other = CASE_NUMBERS[OTHER_CASE[config.case]]
    state = "run" if len(done) == len(states) else "running"
    return (
        f"{reproduced} of {len(done)} reproduced ({len(states) - len(done)} waiting) · "
        f"Case {CASE_NUMBERS[config.case]} from this tab's run, Case {other} {state} in "
        "the background"
    )


class PaperPanel(BackgroundPanel):
    """The "Paper" tab of the plot panel (it uses the context's cache, `apply_config`,
    `set_view` and `log_box`; the settings in force stop the other case's run)."""

    def __init__(self, context: PanelContext):
        super().__init__(context, "paper-claims", on_error=self._failed)
        gui, panel, self._cache = context.gui, context.tabs, context.cache
        self._apply_config = context.apply_config
        self._set_view, self._log_box = context.set_view, context.log_box
        self._lock = threading.Lock()
        self._nominal: RunOutcome | None = None
        self._complete: SimulationConfig | None = None  # both cases shown for this config
        self._cards, self._buttons, self._comparisons = {}, {}, {}
        with panel.add_tab("Paper"):
            # HTML, not markdown: presenter mode enlarges the `paper-text` class.
            gui.add_html(
                '<div class="paper-text" style="font-size:0.875em"><b>The paper\'s claims</b> '
                "(Sec. IV-V), each checked on this tab's runs at the current settings; the "
                "other case runs in the background. <i>Show</i> sets up the <b>Plots</b> tab "
                "to show the claim (its case, plot and time span).</div>"
            )
            self._status = gui.add_html(self._status_html("waiting for the first run"))
            self._shown = gui.add_html(self._shown_html(None))
            self._whole = gui.add_button(
                "Show the whole run", hint="The Plots tab's full time range."
            )
            self._whole.on_click(lambda _: self.show_whole_run())
            config = context.current_config()
            for group in GROUPS:
                with gui.add_folder(CASE_NAMES[group]):
                    for claim in CLAIMS:
                        if claim.case != group:
                            continue
                        state = ClaimState(claim, None, "the first run")
                        self._cards[claim.id] = gui.add_html(card_html(state))
                        button = gui.add_button(self._button_label(claim, config))
                        button.on_click(lambda _, claim_id=claim.id: self.show(claim_id))
                        self._buttons[claim.id] = button
            with gui.add_folder("Beyond the paper"):
                gui.add_html(
                    '<div class="paper-text" style="font-size:0.78em">The paper\'s '
                    "comparisons applied to the proposed law against each rival, on the "
                    "rivals' runs of both cases: not claims of the paper.</div>"
                )
                self._comparisons_status = gui.add_html(
                    self._comparisons_status_html(RIVALS_WAITING)
                )
                for comparison in COMPARISONS:
                    self._comparisons[comparison.id] = gui.add_html(
                        comparison_html(comparison.id, None)
                    )

    # The session's worker thread.
    def on_result(self, outcome: RunOutcome) -> None:
        """A nominal result is shown: evaluate its claims and run the other case (on the
        PUMA560; on another robot, say that the claims are the PUMA560's)."""
        if outcome.config.robot != robots.DEFAULT:
            with self._lock:
                self._nominal, self._complete = outcome, None
            self._runner.cancel()
            self._show_puma_only(outcome.config)
            return
        with self._lock:
            previous, self._nominal = self._nominal, outcome
            kept = (
                previous is not None
                and previous.config == outcome.config
                and tuple(previous.results) == tuple(outcome.results)  # its note holds
                and (self._complete == outcome.config or self._runner.busy)
            )
            if not kept:
                self._complete = None
        if not kept:
            self._runner.start(lambda stopped: self._run(outcome, stopped))

    # viser's callback threads.
    def show(self, claim_id: str) -> None:
        """Set up the Plots tab to show a claim: its case, plot, log view and time span."""
        config = self._current_config()
        view = claim_view(CLAIMS_BY_ID[claim_id], config)
        if view.case != config.case and not self._apply_config(
            config.with_values({"case": view.case})
        ):
            return
        changes = {"quantity": view.quantity, "time_range": view.time_range}
        if view.log_error is not None:
            changes["log_error"] = view.log_error
        self._set_view(**changes)
        if view.log_error is not None and self._log_box.value != view.log_error:
            self._log_box.value = view.log_error  # the box shows the view (and redraws it)
        self._shown.content = self._shown_html(view)

    def show_whole_run(self) -> None:
        self._set_view(time_range=None)
        self._shown.content = self._shown_html(None)

    # The runner's thread.
    def _run(self, outcome: RunOutcome, stopped: Callable[[], bool]) -> None:
        config = outcome.config
        stale = self._stale_check(config, stopped)
        # The claims are on the paper's three, whatever set the tab runs.
        note = "" if tuple(outcome.results) == CONTROLLERS else OWN_RUNS_NOTE
        self._publish_comparisons(None, stale)
        own = {config.case: outcome.results}
        results: dict[str, dict[str, SimulationResult]] = {}
        for case in (config.case, OTHER_CASE[config.case]):
            runs = self._runs([config.with_values({"case": case})], CONTROLLERS, own, stale)
            if runs is None:
                return  # stopped: a newer nominal result starts again
            results[case] = runs[case]
            if len(results) == 1:  # this case's claims at once, the others' after their runs
                self._publish(config, results, stale, note)
        if not self._publish(config, results, stale, note):
            return
        # The rivals' runs of both cases, in one batch.
        rival_runs = self._runs(
            [config.with_values({"case": case}) for case in results], RIVALS, own, stale
        )
        if rival_runs is None:
            return
        for case, runs in rival_runs.items():
            results[case] = {**results[case], **runs}
        if self._publish_comparisons(evaluate_comparisons(results), stale):
            with self._lock:
                if self._nominal is outcome:
                    self._complete = config

    def _runs(
        self,
        configs: Sequence[SimulationConfig],
        names: Sequence[str],
        have: dict[str, dict[str, SimulationResult]],
        stale: Callable[[], bool],
    ) -> dict[str, dict[str, SimulationResult]] | None:
        """The runs of the controllers `names` under each of `configs`, as case ->
        controller -> result: those in `have` (the same shape), the cached ones, the others
        run here in one batch; None if stopped."""
        runs: dict[str, dict[str, SimulationResult | None]] = {}
        missing = []
        for config in configs:
            had = have.get(config.case, {})
            case_runs = runs.setdefault(config.case, {})
            for name in names:
                run_config = config.with_values({"controller": name})
                case_runs[name] = had.get(name) or (
                    self._cache.get(run_config) if self._cache is not None else None
                )
                if case_runs[name] is None:
                    missing.append(run_config)
        if missing:
            for result in run_batch(
                self._pool, self._turns, missing, stopped=stale, in_flight=self._turns.slots
            ):
                if result is None:
                    return None
                runs[result.config.case][result.config.controller] = result
                if self._cache is not None:
                    self._cache.put(result)
        return None if stale() else runs

    def _publish(
        self,
        config: SimulationConfig,
        results: dict[str, dict[str, SimulationResult]],
        stale: Callable[[], bool],
        note: str = "",
    ) -> bool:
        """Show the claims' states for `results`; False (nothing shown) if stale."""
        states = claim_states(results)
        if stale():
            return False
        for state in states:
            card, button = self._cards[state.claim.id], self._buttons[state.claim.id]
            content, label = card_html(state), self._button_label(state.claim, config)
            if card.content != content:
                card.content = content
            if button.label != label:
                button.label = label
        self._status.content = self._status_html(status_text(states, config) + note)
        return True

    def _publish_comparisons(
        self, outcomes: Sequence[ComparisonOutcome] | None, stale: Callable[[], bool]
    ) -> bool:
        """Show the comparisons' verdicts (None: waiting for the rivals' runs); False
        (nothing shown) if stale."""
        by_id = {} if outcomes is None else {o.comparison.id: o for o in outcomes}
        if stale():
            return False
        for comparison_id, card in self._comparisons.items():
            content = comparison_html(comparison_id, by_id.get(comparison_id))
            if card.content != content:
                card.content = content
        status = RIVALS_WAITING if outcomes is None else comparisons_status(outcomes)
        self._comparisons_status.content = self._comparisons_status_html(status)
        return True

    def _show_puma_only(self, config: SimulationConfig) -> None:
        """Every claim and comparison waits for the PUMA560, and the status says why."""
        for claim in CLAIMS:
            card = self._cards[claim.id]
            content = card_html(ClaimState(claim, None, PUMA))
            if card.content != content:
                card.content = content
        for comparison_id, card in self._comparisons.items():
            card.content = comparison_html(comparison_id, None)
        title = config.robot_model.title
        self._status.content = self._status_html(PUMA_ONLY.format(title=title))
        self._comparisons_status.content = self._comparisons_status_html(
            f"waiting for {PUMA}: the comparisons are on it too"
        )

    def _failed(self, error: BaseException) -> None:
        self._status.content = self._status_html(f"failed: {error}")

    @staticmethod
    def _button_label(claim: Claim, config: SimulationConfig) -> str:
        return f"Show: {claim_view(claim, config).text()}"

    @staticmethod
    def _status_html(text: str) -> str:
        return line_html("paper-status", text, "paper-text")

    @staticmethod
    def _comparisons_status_html(text: str) -> str:
        return line_html("paper-comparisons-status", text, "paper-text")

    @staticmethod
    def _shown_html(view: ClaimView | None) -> str:
        return line_html(
            "paper-shown", "" if view is None else f"Plots tab set to {view.text()}", "paper-text"
        )
