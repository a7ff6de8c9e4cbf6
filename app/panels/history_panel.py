"""The "History" tab of the plot panel and the comparison table under the metrics: the
runs of `app.panels.history.RunHistory` listed, renamed, shown as overlays and compared.

Threads: viser's callback threads say each change of the settings (`on_change`, under
the session's config lock); the session's worker thread hands each run over (`on_result`,
under the session's display lock); viser's callback threads select, rename and show runs,
then ask the session to redraw (`redraw` takes the display lock). `_lock` guards the history and
the panel's widgets; lock order: the session's display lock before `_lock`, never the
other way round (callbacks release `_lock` before they redraw); likewise the config lock
before `_lock`.
"""

from __future__ import annotations

import html
import math
import threading
from collections.abc import Callable, Sequence

import numpy as np

from app.panels.history import (
    CASE_LABELS,
    NONE_SHOWN,
    Change,
    HistoryEntry,
    Overlay,
    RunHistory,
    Runs,
    setting_diff,
)
from app.runtime.panel import QuietWrites
from app.views.kept_runs import keep
from app.views.plots import COLORS, EVERY_CONTROLLER
from sims import SimulationConfig, SimulationResult
from sims.metric_table import metric
from sims.parameters import BY_NAME, Parameter

# --- Tables ----------------------------------------------------------------------------

CELL = "text-align:right;padding:1px 6px"
BEST = ";background:#d3f9d8;font-weight:600"  # as in the metrics table
# (row label, metric attribute): worst joint for the per-joint ones.
COMPARED = tuple(
    (metric(name).titled, name)
    for name in ("max_abs_error", "rms_error", "chattering", "peak_torque_initial")
)


def _worst(result: SimulationResult | None, attribute: str) -> float | None:
    if result is None:
        return None
    value = getattr(result.metrics, attribute)
    if value is None:
        return None
    value = float(np.max(value)) if isinstance(value, (tuple, list, np.ndarray)) else float(value)
    return value if math.isfinite(value) else None


def _number(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}" if 1e-2 <= abs(value) < 1e4 or value == 0 else f"{value:.2e}"


def comparison_html(current_name: str, current: Runs, overlays: Sequence[Overlay]) -> str:
    """Main metrics (worst joint) of the current run and each overlay, one column each,
    the lowest of each row highlighted; a column's tooltip lists the settings it differs
    in from the current run. Empty without overlays."""
    if not overlays or not current:
        return ""
    config = next(iter(current.values())).config
    columns = [(current_name + " (current)", current, "")] + [
        (o.label, o.results, diff_text(setting_diff(config, o.config))) for o in overlays
    ]
    head = "".join(
        f'<th style="{CELL}" title="{html.escape(tip)}">{html.escape(name)}</th>'
        for name, _, tip in columns
    )
    rows = []
    for label, attribute in COMPARED:
        for controller in (name for name in EVERY_CONTROLLER if name in current):
            values = [_worst(runs.get(controller), attribute) for _, runs, _ in columns]
            present = [v for v in values if v is not None]
            best = min(present) if len(present) > 1 else None  # lower is better, each row
            cells = "".join(
                f'<td style="{CELL}{BEST if v is not None and v == best else ""}">{_number(v)}</td>'
                for v in values
            )
            rows.append(
                f'<tr><td style="padding:1px 6px">{html.escape(label)} '
                f'<span style="color:{COLORS[controller]}">{controller.upper()}</span>'
                f"</td>{cells}</tr>"
            )
    return (
        '<div style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
        "<div>Compared with the overlays: worst joint, lowest per row highlighted; "
        "hover a run for its settings."
        '</div><table id="history-comparison" style="border-collapse:collapse;width:100%">'
        f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div>"
    )


def diff_text(changes: Sequence[Change]) -> str:
    """The changes on one line each: "g₀: 15 → 25.9" (the tooltip of a compared run)."""
    if not changes:
        return "the same settings as the current run"
    return "\n".join(f"{c.label}: {c.old} → {c.new}" for c in changes)


def diff_html(old: HistoryEntry | None, new: HistoryEntry | None) -> str:
    """The settings two runs differ in, one row per parameter: name, old → new."""
    if old is None or new is None:
        return '<div id="history-diff" style="font-size:0.8em">Choose two kept runs.</div>'
    changes = setting_diff(old.config, new.config)
    caption = (
        f"{html.escape(old.name)} → {html.escape(new.name)}: "
        f"{len(changes)} setting{'s' if len(changes) != 1 else ''} differ"
        f"{'s' if len(changes) == 1 else ''}"
    )
    rows = "".join(
        f'<tr><td style="padding:1px 6px" title="{html.escape(c.name)}">'
        f"{html.escape(c.label)}{_unit(BY_NAME[c.name])}</td>"
        f'<td style="{CELL}">{html.escape(c.old)}</td><td>→</td>'
        f'<td style="{CELL}">{html.escape(c.new)}</td></tr>'
        for c in changes
    )
    return (
        f'<div id="history-diff" style="font-size:0.8em"><div>{caption}</div>'
        f'<table style="border-collapse:collapse">{rows}</table></div>'
    )


def _unit(parameter: Parameter) -> str:
    return f" ({html.escape(parameter.unit)})" if parameter.unit else ""


# --- The panel ---------------------------------------------------------------------------


class HistoryPanel:
    """The "History" tab and the comparison table under the metrics.

    Construct it inside the plot panel's "Plots" tab, after the metrics: the comparison
    table goes there, the list and the settings diff into a tab of their own.

    Args:
        gui: the tab's GUI API.
        panel: the plot panel (its tabs).
        redraw: redraws the charts (takes the session's display lock).
        notify: shows a notification (title, body).
        history: the runs to keep (default: an empty `RunHistory()`).
    """

    def __init__(
        self,
        gui,
        panel,
        *,
        redraw: Callable[[], None],
        notify: Callable[[str, str], None],
        history: RunHistory | None = None,
    ):
        self._redraw, self._notify = redraw, notify
        self._lock = threading.RLock()
        self._quiet = QuietWrites()  # our own writes of the lists and the box
        self.history = history or RunHistory()
        self._current: Runs | None = None
        # The runs chosen in the two lists, by number: names change, numbers do not.
        self._chosen: int | None = None
        self._compared: int | None = None
        self._table = gui.add_html("")
        with panel.add_tab("History"):
            gui.add_markdown(
                "**Run history**: each run is kept (the newest "
                f"{self.history.max_runs}, at most {self.history.max_bytes >> 20} MiB; a run "
                f"whose settings were changed again within {self.history.transient_s:g} s, "
                "a step of a slider drag, gives way to the next). Show any of them dashed "
                "under the current run; the metrics get a column each, the downloads "
                "carry them."
            )
            self._status = gui.add_html(self._status_html(""))
            self.run = gui.add_dropdown("Run", (NONE_SHOWN,))
            self.name = gui.add_text("Name", "", hint="Press Rename to apply.")
            self._rename = gui.add_button("Rename")
            self.shown = gui.add_checkbox(
                "Overlay on the plots", False, hint="Drawn dashed, its name in the legend."
            )
            self._hide = gui.add_button("Hide all overlays")
            self.other = gui.add_dropdown("Compare settings with", (NONE_SHOWN,))
            self._diff = gui.add_html(diff_html(None, None))
        self.run.on_update(self._quiet.unless_writing(lambda: self.choose(self.run.value)))
        self._rename.on_click(lambda _: self.rename(self.name.value))
        self.shown.on_update(
            self._quiet.unless_writing(lambda: self.show_run(self._chosen, self.shown.value))
        )
        self._hide.on_click(lambda _: self.hide_all())
        self.other.on_update(
            self._quiet.unless_writing(lambda: self.compare_with(self.other.value))
        )

    # viser's callback threads, under the session's config lock.
    def on_change(self, config: SimulationConfig) -> None:
        """The settings in force changed (a user's change): see `RunHistory.changed`."""
        with self._lock:
            self.history.changed(config)

    # The session's worker thread, under its display lock.
    def on_result(self, config: SimulationConfig, results: Runs) -> None:
        """A run is shown: keep it, choose it in both lists (unless the user chose an
        older one there), and say what was dropped, or which overlays are of the other
        case when the case changed."""
        kept = keep(results)  # a few hundredths of a second for a paper-length run
        with self._lock:
            previous, latest = self._current, self.history.latest
            entry, dropped = self.history.add(config, results, kept=kept)
            self._current = results
            if latest is None or self._chosen in (None, latest.number):
                self._chosen = entry.number
            if latest is None or self._compared in (None, latest.number):
                self._compared = entry.number
            self._write_widgets()
            text = (
                (f"dropped {', '.join(f'run {e.number}' for e in dropped)} (history full)")
                if dropped
                else ""
            )
            self._status.content = self._status_html(text)
            lost = [e for e in dropped if e.shown]
            others = [o for o in self.history.overlays(results) if o.config.case != config.case]
            case_changed = (
                previous is not None and next(iter(previous.values())).config.case != config.case
            )
        if lost:
            self._notify(
                "Overlay dropped",
                f"{', '.join(e.name for e in lost)}: the history "
                f"keeps {self.history.max_runs} runs and "
                f"{self.history.max_bytes >> 20} MiB; the oldest went.",
            )
        if case_changed and others:
            self._notify(
                f"Now {CASE_LABELS[config.case]} ({config.case})",
                "Overlays kept from the other case, labelled so: "
                f"{', '.join(o.label for o in others)}.",
            )

    # Any thread (the charts and downloads read these under the session's display lock).
    def overlays(self, current: Runs | None) -> list[Overlay]:
        with self._lock:
            return self.history.overlays(current)

    def refresh_table(self, current: Runs | None) -> None:
        """Write the comparison table of the current run and the overlays."""
        with self._lock:
            if current is None:
                self._table.content = ""
                return
            entry = self.history.current_entry(current)
            name = entry.name if entry is not None else "current run"
            self._table.content = comparison_html(name, current, self.history.overlays(current))

    # viser's callback threads (and tests): change under `_lock`, then redraw without it.
    def choose(self, name: str) -> None:
        """Choose a kept run by name in the first list (to rename, show, compare)."""
        with self._lock:
            entry = self.history.by_name(name)
            if entry is not None:
                self._chosen = entry.number
            self._write_widgets()

    def compare_with(self, name: str) -> None:
        """Choose the run the chosen one's settings are compared with."""
        with self._lock:
            entry = self.history.by_name(name)
            if entry is not None:
                self._compared = entry.number
            self._write_widgets()

    def show_run(self, number: int | None, shown: bool) -> None:
        """Show a kept run as an overlay, or stop showing it."""
        if number is None:
            return
        with self._lock:
            try:
                self.history.set_shown(number, shown)
            except ValueError as error:
                self._notify("Run not kept", str(error))
                return
            self._write_widgets()
            self._status.content = self._status_html("")
        self._redraw()

    def show_current(self) -> None:
        """Keep the current run on the plots: it is drawn dashed under the next runs."""
        with self._lock:
            latest = self.history.latest
        if latest is not None:
            self.show_run(latest.number, True)

    def rename(self, name: str) -> None:
        """Rename the chosen run; a refused name is said in a notification."""
        with self._lock:
            if self._chosen is None:
                return
            try:
                entry = self.history.rename(self._chosen, name)
            except ValueError as error:
                self._notify("Name refused", str(error))
                self._write_widgets()
                return
            self._write_widgets()
        if entry.shown:
            self._redraw()

    def hide_all(self) -> None:
        with self._lock:
            self.history.hide_all()
            self._write_widgets()
            self._status.content = self._status_html("")
        self._redraw()

    # Under `_lock`.
    def _write_widgets(self) -> None:
        """The lists, the chosen run's name and overlay box, and the settings diff."""
        with self._quiet.writing():
            entries = self.history.entries[::-1]  # newest first
            options = tuple(e.name for e in entries) or (NONE_SHOWN,)
            chosen = self.history.get(self._chosen) if self._chosen else None
            compared = self.history.get(self._compared) if self._compared else None
            for handle, entry in ((self.run, chosen), (self.other, compared)):
                if handle.options != options:
                    handle.options = options
                value = entry.name if entry is not None else options[0]
                if handle.value != value:
                    handle.value = value
            self.name.value = chosen.name if chosen is not None else ""
            self.shown.value = bool(chosen is not None and chosen.shown)
            self._diff.content = diff_html(chosen, compared)

    def _status_html(self, text: str) -> str:
        entries = self.history.entries
        if not entries:
            line = "no runs yet"
        else:
            line = (
                f"{len(entries)} run{'s' if len(entries) != 1 else ''} kept, "
                f"{self.history.nbytes / 2**20:.0f} MiB, "
                f"{sum(e.shown for e in entries)} shown"
            )
        line = " · ".join(t for t in (line, text) if t)
        return f'<div id="history-status" style="font-size:0.8em">{html.escape(line)}</div>'
