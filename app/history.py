"""Run history: every finished run of a tab, kept to compare, like a data inspector.

`RunHistory` (pure, no GUI) keeps each run of the three controllers that reaches the tab,
newest last, up to `MAX_RUNS` runs and `MAX_BYTES` of time series; the oldest runs go
first (shown overlays after the others) and `add` says which went. Each run gets a name
from what changed since the run before it ("Run 7: g₀ 25.9"), or the preset it equals;
a name can be changed (one line, unique). A run the next one follows within `TRANSIENT_S`
(a step of a slider drag) is replaced by it, so a drag leaves its last run and does not
push the runs worth comparing out (nor hold memory for each step). Any runs can be shown
as overlays: the charts draw them dashed under the current run, each with its name in
the legend, the metrics get a comparison table (`comparison_html`), and the downloads
carry them (`app.export`).
`setting_diff` lists the parameters two runs differ in, old → new (`diff_html`).

Runs of another case than the current one are kept, because comparing the sign switch
with the saturation is one of the paper's own comparisons, but never silently: their
legend names carry the case ("Run 2: g₀ 20 (Case 1)"), and the panel says so in a
notification when the case changes while such overlays are shown.

`HistoryPanel` is the "History" tab of the plot panel and the comparison table under the
metrics. Threads: the session's worker thread hands each run over (`on_result`, under the
session's display lock); viser's callback threads select, rename and show runs, then ask
the session to redraw (`redraw` takes the display lock). `_lock` guards the history and
the panel's widgets; lock order: the session's display lock before `_lock`, never the
other way round (callbacks release `_lock` before they redraw).
"""

from __future__ import annotations

import functools
import html
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

import sims
from sims import CONTROLLERS, PARAMETERS, SimulationConfig, SimulationResult
from sims.parameters import BY_NAME, Parameter

from .links import nearest_preset
from .plots import COLORS

Runs = dict[str, SimulationResult]

MAX_RUNS = 20
# Six paper-length runs of all three controllers (10.5 MiB each), as much as the shared
# result cache: what a tab may hold beyond its current run, idle or not.
MAX_BYTES = 64 * 1024 * 1024
MAX_NAME_LENGTH = 60
# A run followed by the next one within this time was a step of a change under way (a
# slider drag): the next one replaces it. Typing a value and pressing Enter takes longer.
TRANSIENT_S = 2.0
NAMED_CHANGES = 2  # an automatic name lists this many changed settings, then "+N more"
CASE_LABELS = {"sign": "Case 1", "sat": "Case 2"}
IGNORED = ("controller",)  # every run holds all three controllers whatever this says
NONE_SHOWN = "–"


@dataclass(frozen=True)
class HistoryEntry:
    """One kept run of the three controllers.

    Attributes:
        number: 1 for the tab's first run, counting up; reused only by the run that
            replaces a passing one (see `RunHistory.add`).
        name: shown in the lists and legends.
        config: the settings in force for the run.
        results: the run of each controller.
        nbytes: memory held by the runs' time series.
        arrived: when it was kept (`time.monotonic()`).
        shown: drawn as an overlay.
        renamed: its name is the user's.
    """

    number: int
    name: str
    config: SimulationConfig
    results: Runs
    nbytes: int
    arrived: float
    shown: bool = False
    renamed: bool = False

    @property
    def key(self) -> str:
        """The prefix of its columns and arrays in the downloads: "run7"."""
        return f"run{self.number}"

    @property
    def case(self) -> str:
        return self.config.case


@dataclass(frozen=True)
class Overlay:
    """A kept run drawn with the current one: its legend label, download prefix, runs."""

    label: str
    key: str
    config: SimulationConfig
    results: Runs


@dataclass(frozen=True)
class Change:
    """One parameter two configs differ in, as text."""

    name: str
    label: str
    old: str
    new: str


def result_bytes(results: Runs) -> int:
    """Memory held by the time series of a run of every controller."""
    return sum(value.nbytes for result in results.values()
               for value in vars(result).values() if isinstance(value, np.ndarray))


def _short_names() -> dict[str, str]:
    """The paper's symbol (or the last part of the name), with its group where two
    parameters would read the same ("SMC η", "noise seed")."""
    short = {p.name: p.symbol or p.name.rsplit(".", 1)[-1] for p in PARAMETERS}
    counts: dict[str, int] = {}
    for text in short.values():
        counts[text] = counts.get(text, 0) + 1
    for name, text in short.items():
        if counts[text] > 1 and "." in name:
            group = name.split(".", 1)[0]
            short[name] = f"{group.upper() if group in CONTROLLERS else group} {text}"
    return short


SHORT_NAMES = _short_names()


def format_value(parameter: Parameter, value: Any) -> str:
    """A setting as a short text: "25.9", "(0.1, 0.2, 0.3)", "sat (Case 2)", "off"."""
    if value is None:
        return parameter.null_meaning.split(":")[0] if parameter.null_meaning else "none"
    if parameter.name == "case":
        return f"{value} ({CASE_LABELS[value]})"
    if isinstance(value, bool):
        return "on" if value else "off"
    if isinstance(value, tuple):
        return "(" + ", ".join(format_value(parameter, v) for v in value) + ")"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def setting_diff(old: SimulationConfig, new: SimulationConfig) -> list[Change]:
    """The parameters `new` changes from `old`, in the parameter table's order."""
    changes = []
    for parameter in PARAMETERS:
        if parameter.name in IGNORED:
            continue
        before, after = old.get(parameter.name), new.get(parameter.name)
        if before != after:
            changes.append(Change(parameter.name, SHORT_NAMES[parameter.name],
                                  format_value(parameter, before), format_value(parameter, after)))
    return changes


@functools.cache
def _presets() -> tuple[tuple[str, SimulationConfig], ...]:
    return tuple((name, sims.preset(name)) for name in sims.PRESET_TITLES)


def _preset_of(config: SimulationConfig) -> str | None:
    """The name of the preset `config` equals (the controller field aside), if any."""
    for name, preset in _presets():
        if replace(config, controller=preset.controller) == preset:
            return name
    return None


def auto_name(number: int, config: SimulationConfig,
              previous: SimulationConfig | None) -> str:
    """ "Run 1: paper_case_1" (the settings are a preset's, named as `--preset` takes it),
    "Run 7: g₀ 25.9, γ 0.5 +1 more" (the settings changed since the run before), or for
    a first run off every preset, "Run 1: paper_case_2, g₀ 20" (its nearest preset and
    what differs from it)."""
    preset = _preset_of(config)
    if preset is not None and (previous is None or setting_diff(previous, config)):
        return f"Run {number}: {preset}"
    if previous is None:
        base = nearest_preset(config)
        return f"Run {number}: {base}, {_changes_text(setting_diff(sims.preset(base), config))}"
    changes = setting_diff(previous, config)
    return f"Run {number}: {_changes_text(changes) if changes else 'same settings'}"


def _changes_text(changes: Sequence[Change]) -> str:
    what = ", ".join(f"{c.label} {c.new}" for c in changes[:NAMED_CHANGES])
    if len(changes) > NAMED_CHANGES:
        what += f" +{len(changes) - NAMED_CHANGES} more"
    return what


class RunHistory:
    """The kept runs, oldest first, bounded by count and bytes. Not thread-safe."""

    def __init__(self, max_runs: int = MAX_RUNS, max_bytes: int = MAX_BYTES,
                 transient_s: float = TRANSIENT_S):
        if max_runs < 1:
            raise ValueError(f"max_runs: must be at least 1, got {max_runs}")
        self.max_runs, self.max_bytes, self.transient_s = max_runs, max_bytes, transient_s
        self._entries: list[HistoryEntry] = []
        self._count = 0

    @property
    def entries(self) -> tuple[HistoryEntry, ...]:
        return tuple(self._entries)

    @property
    def latest(self) -> HistoryEntry | None:
        return self._entries[-1] if self._entries else None

    @property
    def nbytes(self) -> int:
        return sum(entry.nbytes for entry in self._entries)

    def get(self, number: int) -> HistoryEntry | None:
        return next((e for e in self._entries if e.number == number), None)

    def by_name(self, name: str) -> HistoryEntry | None:
        return next((e for e in self._entries if e.name == name), None)

    def add(self, config: SimulationConfig, results: Runs, *, now: float | None = None
            ) -> tuple[HistoryEntry, list[HistoryEntry]]:
        """Keep a finished run, named after what changed since the newest kept run.

        A passing run, one that the next run follows within `transient_s` (a step of a
        slider drag), is replaced by it under its number unless it was shown or renamed
        meanwhile: a drag leaves its last run, not every step. A run of the newest kept
        run's settings renews its runs instead (nothing to compare).

        Args:
            config: the settings of the run.
            results: its run of each controller.
            now: the time it arrived (`time.monotonic()`, the default).

        Returns:
            The new (or renewed) entry, and the entries dropped to stay within the
            bounds, oldest first: the oldest not shown, then (if still over) the oldest
            shown; never the new one.
        """
        now = time.monotonic() if now is None else now
        latest = self.latest
        passing = latest is not None and not (latest.shown or latest.renamed) and (
            now - latest.arrived < self.transient_s)
        if passing:
            self._entries.pop()
        number = latest.number if passing else self._count + 1
        latest = self.latest
        if latest is not None and latest.config == config:
            return self._replace(latest.number, results=results,
                                 nbytes=result_bytes(results)), []
        self._count = max(self._count, number)
        name = auto_name(number, config, None if latest is None else latest.config)
        while self.by_name(name) is not None:  # a user took it for an older run
            name += "′"
        entry = HistoryEntry(number, name, config, results, result_bytes(results), now)
        self._entries.append(entry)
        dropped = []
        for shown in (False, True):
            for old in list(self._entries[:-1]):
                if not self._over_bounds():
                    break
                if old.shown == shown:
                    self._entries.remove(old)
                    dropped.append(old)
        return entry, sorted(dropped, key=lambda e: e.number)

    def _over_bounds(self) -> bool:
        return len(self._entries) > self.max_runs or (
            len(self._entries) > 1 and self.nbytes > self.max_bytes)

    def rename(self, number: int, name: str) -> HistoryEntry:
        """Give a kept run a new name: one line, at most MAX_NAME_LENGTH characters, not
        another run's; raises ValueError (one line, saying why) otherwise."""
        name = " ".join(name.split())
        if not name:
            raise ValueError("name: must not be empty")
        if len(name) > MAX_NAME_LENGTH:
            raise ValueError(f"name: must be at most {MAX_NAME_LENGTH} characters, "
                             f"got {len(name)}")
        other = self.by_name(name)
        if other is not None and other.number != number:
            raise ValueError(f"name: run {other.number} is already called {name!r}")
        return self._replace(number, name=name, renamed=True)

    def set_shown(self, number: int, shown: bool) -> HistoryEntry:
        return self._replace(number, shown=shown)

    def hide_all(self) -> None:
        self._entries = [replace(e, shown=False) for e in self._entries]

    def _replace(self, number: int, **changes) -> HistoryEntry:
        index = next((i for i, e in enumerate(self._entries) if e.number == number), None)
        if index is None:
            raise ValueError(f"run: no run {number} is kept (it may have been dropped)")
        self._entries[index] = replace(self._entries[index], **changes)
        return self._entries[index]

    def overlays(self, current: Runs | None) -> list[Overlay]:
        """The shown runs but the current one (the newest, if it holds `current`), oldest
        first; a run of another case than the current one has it in its label:
        "Run 2: g₀ 20 (Case 1)"."""
        case = None if not current else next(iter(current.values())).config.case
        newest = self.current_entry(current)
        return [Overlay(overlay_label(e, case), e.key, e.config, e.results)
                for e in self._entries if e.shown and e is not newest]

    def current_entry(self, current: Runs | None) -> HistoryEntry | None:
        """The newest entry, if it holds these runs (the ones on screen)."""
        latest = self.latest
        return latest if latest is not None and latest.results is current else None


def overlay_label(entry: HistoryEntry, current_case: str | None) -> str:
    if current_case is None or entry.case == current_case:
        return entry.name
    return f"{entry.name} ({CASE_LABELS[entry.case]})"


# --- Tables ----------------------------------------------------------------------------

CELL = "text-align:right;padding:1px 6px"
BEST = ";background:#d3f9d8;font-weight:600"  # as in the metrics table
# (row label, metric attribute): worst joint for the per-joint ones.
COMPARED = (("max |e| (rad)", "max_abs_error"), ("RMS e (rad)", "rms_error"),
            ("chattering (N m/s)", "chattering"), ("peak |τ| 0-0.5 s (N m)",
                                                   "peak_torque_initial"))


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
        (o.label, o.results, diff_text(setting_diff(config, o.config))) for o in overlays]
    head = "".join(f'<th style="{CELL}" title="{html.escape(tip)}">{html.escape(name)}</th>'
                   for name, _, tip in columns)
    rows = []
    for label, attribute in COMPARED:
        for controller in CONTROLLERS:
            values = [_worst(runs.get(controller), attribute) for _, runs, _ in columns]
            present = [v for v in values if v is not None]
            best = min(present) if len(present) > 1 else None  # lower is better, each row
            cells = "".join(f'<td style="{CELL}{BEST if v is not None and v == best else ""}">'
                            f"{_number(v)}</td>" for v in values)
            rows.append(f'<tr><td style="padding:1px 6px">{html.escape(label)} '
                        f'<span style="color:{COLORS[controller]}">{controller.upper()}</span>'
                        f"</td>{cells}</tr>")
    return ('<div style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
            "<div>Compared with the overlays: worst joint, lowest per row highlighted; "
            "hover a run for its settings."
            '</div><table id="history-comparison" style="border-collapse:collapse;width:100%">'
            f"<tr><th></th>{head}</tr>{''.join(rows)}</table></div>")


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
    caption = (f"{html.escape(old.name)} → {html.escape(new.name)}: "
               f"{len(changes)} setting{'s' if len(changes) != 1 else ''} differ"
               f"{'s' if len(changes) == 1 else ''}")
    rows = "".join(
        f'<tr><td style="padding:1px 6px" title="{html.escape(c.name)}">'
        f"{html.escape(c.label)}{_unit(BY_NAME[c.name])}</td>"
        f'<td style="{CELL}">{html.escape(c.old)}</td><td>→</td>'
        f'<td style="{CELL}">{html.escape(c.new)}</td></tr>' for c in changes)
    return (f'<div id="history-diff" style="font-size:0.8em"><div>{caption}</div>'
            f'<table style="border-collapse:collapse">{rows}</table></div>')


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

    def __init__(self, gui, panel, *, redraw: Callable[[], None],
                 notify: Callable[[str, str], None], history: RunHistory | None = None):
        self._redraw, self._notify = redraw, notify
        self._lock = threading.RLock()
        self._quiet = threading.local()  # set while we write our own widgets
        self.history = history or RunHistory()
        self._current: Runs | None = None
        # The runs chosen in the two lists, by number: names change, numbers do not.
        self._chosen: int | None = None
        self._compared: int | None = None
        self._table = gui.add_html("")
        with panel.add_tab("History"):
            gui.add_markdown(
                "**Run history**: each run is kept (the newest "
                f"{self.history.max_runs}, at most {self.history.max_bytes >> 20} MiB; "
                f"one followed by the next within {self.history.transient_s:g} s, a step "
                "of a slider drag, gives way to it). Show any of them dashed under the "
                "current run; the metrics get a column each, the downloads carry them.")
            self._status = gui.add_html(self._status_html(""))
            self.run = gui.add_dropdown("Run", (NONE_SHOWN,))
            self.name = gui.add_text("Name", "", hint="Press Rename to apply.")
            self._rename = gui.add_button("Rename")
            self.shown = gui.add_checkbox("Overlay on the plots", False,
                                          hint="Drawn dashed, its name in the legend.")
            self._hide = gui.add_button("Hide all overlays")
            self.other = gui.add_dropdown("Compare settings with", (NONE_SHOWN,))
            self._diff = gui.add_html(diff_html(None, None))
        self.run.on_update(lambda _: self._unless_quiet(lambda: self.choose(self.run.value)))
        self._rename.on_click(lambda _: self.rename(self.name.value))
        self.shown.on_update(lambda _: self._unless_quiet(
            lambda: self.show_run(self._chosen, self.shown.value)))
        self._hide.on_click(lambda _: self.hide_all())
        self.other.on_update(lambda _: self._unless_quiet(
            lambda: self.compare_with(self.other.value)))

    # The session's worker thread, under its display lock.
    def on_result(self, config: SimulationConfig, results: Runs) -> None:
        """A run is shown: keep it, choose it in both lists (unless the user chose an
        older one there), and say what was dropped, or which overlays are of the other
        case when the case changed."""
        with self._lock:
            previous, latest = self._current, self.history.latest
            entry, dropped = self.history.add(config, results)
            self._current = results
            if latest is None or self._chosen in (None, latest.number):
                self._chosen = entry.number
            if latest is None or self._compared in (None, latest.number):
                self._compared = entry.number
            self._write_widgets()
            text = (f"dropped {', '.join(f'run {e.number}' for e in dropped)} "
                    "(history full)") if dropped else ""
            self._status.content = self._status_html(text)
            lost = [e for e in dropped if e.shown]
            others = [o for o in self.history.overlays(results) if o.config.case != config.case]
            case_changed = previous is not None and next(
                iter(previous.values())).config.case != config.case
        if lost:
            self._notify("Overlay dropped", f"{', '.join(e.name for e in lost)}: the history "
                         f"keeps {self.history.max_runs} runs and "
                         f"{self.history.max_bytes >> 20} MiB; the oldest went.")
        if case_changed and others:
            self._notify(f"Now {CASE_LABELS[config.case]} ({config.case})",
                         "Overlays kept from the other case, labelled so: "
                         f"{', '.join(o.label for o in others)}.")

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
            self._table.content = comparison_html(name, current,
                                                  self.history.overlays(current))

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

    def _unless_quiet(self, action: Callable[[], None]) -> None:
        if not getattr(self._quiet, "active", False):
            action()

    # Under `_lock`.
    def _write_widgets(self) -> None:
        """The lists, the chosen run's name and overlay box, and the settings diff."""
        self._quiet.active = True
        try:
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
        finally:
            self._quiet.active = False

    def _status_html(self, text: str) -> str:
        entries = self.history.entries
        if not entries:
            line = "no runs yet"
        else:
            line = (f"{len(entries)} run{'s' if len(entries) != 1 else ''} kept, "
                    f"{self.history.nbytes / 2**20:.0f} MiB, "
                    f"{sum(e.shown for e in entries)} shown")
        line = " · ".join(t for t in (line, text) if t)
        return f'<div id="history-status" style="font-size:0.8em">{html.escape(line)}</div>'
