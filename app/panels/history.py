"""Run history: every finished run of a tab, kept to compare, like a data inspector.

`RunHistory` (pure, no GUI) keeps each run of the tab's controllers that reaches it,
newest last, up to `MAX_RUNS` runs and `MAX_BYTES` of time series; the oldest runs go
first (shown overlays after the others) and `add` says which went. The tab keeps a run
in the compact form of `app.views.kept_runs` (what the charts and tables read), so twenty
paper-length runs fit. Each run gets a name from what changed since the run before it
("Run 7: g₀ 25.9"), or the preset it equals; a name can be changed (one line, unique).
The run of a setting the user changed again within `TRANSIENT_S` (a step of a slider
drag) is replaced by the next run, so a drag leaves its last run and does not push the
runs worth comparing out: the rule is on when the user changed the settings
(`RunHistory.changed`), not on when runs finish, which a loaded machine delays. Any runs
can be shown as overlays (`Overlay`): the charts draw them dashed under the current run,
each with its name in the legend, and the downloads carry them in full (`app.sharing.export`,
`Overlay.in_full`). `setting_diff` lists the parameters two runs differ in, old → new.
The History tab is `app.panels.history_panel`.

Runs of another case than the current one are kept, because comparing the sign switch
with the saturation is one of the paper's own comparisons, but never silently: their
legend names carry the case ("Run 2: g₀ 20 (Case 1)"), and the panel says so in a
notification when the case changes while such overlays are shown. Runs of another robot
are kept too, but drawn only over runs of their own robot (their joints are not the
current one's); a switch of robot is named as one change ("Run 4: robot planar2"), not
as the per-joint values that come with it.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any

import sims
from app.runtime.result_cache import result_bytes as run_bytes
from app.sharing.links import nearest_preset, preset_on
from app.views.overlay import Overlay
from sims import PARAMETERS, SimulationConfig, SimulationResult
from sims.controllers import ALL_CONTROLLERS, CASES
from sims.parameters import Parameter

Runs = dict[str, SimulationResult]

MAX_RUNS = 20
# What a tab may hold beyond its current run, idle or not, as much as the shared result
# cache: MAX_RUNS paper-length runs as kept (0.8 MiB each; 10.5 MiB in full) and more.
MAX_BYTES = 64 * 1024 * 1024
MAX_NAME_LENGTH = 60
# Settings changed again within this time were a step of a change under way (a slider
# drag): the next run replaces theirs. Typing a value and pressing Enter takes longer.
TRANSIENT_S = 2.0
# Changes remembered while no run arrives (every one failing): the oldest are forgotten.
MAX_NOTED_CHANGES = 1000
NAMED_CHANGES = 2  # an automatic name lists this many changed settings, then "+N more"
CASE_LABELS = {case.name: f"Case {case.number}" for case in CASES}
IGNORED = ("controller",)  # every run holds the tab's set of controllers whatever this says
NONE_SHOWN = "–"


@dataclass(frozen=True)
class HistoryEntry:
    """One kept run of the tab's set of controllers (the keys of `results`).

    Attributes:
        number: 1 for the tab's first run, counting up; reused only by the run that
            replaces a passing one (see `RunHistory.add`).
        name: shown in the lists and legends.
        config: the settings in force for the run.
        results: the run of each controller, as kept (`app.views.kept_runs`, in the tab).
        nbytes: memory held by the runs' time series.
        changed_at: when its settings came into force (`time.monotonic()`; when it
            arrived if that change was not noted).
        shown: drawn as an overlay.
        renamed: its name is the user's.
    """

    number: int
    name: str
    config: SimulationConfig
    results: Runs
    nbytes: int
    changed_at: float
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
class Change:
    """One parameter two configs differ in, as text."""

    name: str
    label: str
    old: str
    new: str


def result_bytes(results: Runs) -> int:
    """Memory held by the time series of a run of every controller."""
    return sum(map(run_bytes, results.values()))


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
            short[name] = f"{group.upper() if group in ALL_CONTROLLERS else group} {text}"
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
    """The parameters `new` changes from `old`, in the parameter table's order; for
    another robot, the robot and what differs from `old` moved to it (the new robot's
    defaults for what depends on it are not changes of their own)."""
    changes = []
    if old.robot != new.robot:
        names = (old.robot_model.name, new.robot_model.name)
        changes.append(Change("robot", SHORT_NAMES["robot"], *names))
        old = old.with_values({"robot": new.robot})
    for parameter in PARAMETERS:
        if parameter.name in IGNORED:
            continue
        before, after = old.get(parameter.name), new.get(parameter.name)
        if before != after:
            changes.append(
                Change(
                    parameter.name,
                    SHORT_NAMES[parameter.name],
                    format_value(parameter, before),
                    format_value(parameter, after),
                )
            )
    return changes


def _preset_of(config: SimulationConfig) -> str | None:
    """The name of the preset `config` equals on its robot (the controller field aside),
    if any."""
    for name in sims.PRESET_TITLES:
        preset = preset_on(name, config.robot)
        # Field by field: a config with the preset's controller would be validated anew.
        if all(
            getattr(config, f.name) == getattr(preset, f.name)
            for f in fields(config)
            if f.name != "controller"
        ):
            return name
    return None


def auto_name(number: int, config: SimulationConfig, previous: SimulationConfig | None) -> str:
    """ "Run 1: paper_case_1" (the settings are a preset's, named as `--preset` takes it),
    "Run 7: g₀ 25.9, γ 0.5 +1 more" (the settings changed since the run before), or for
    a first run off every preset, "Run 1: paper_case_2, g₀ 20" (its nearest preset and
    what differs from it)."""
    preset = _preset_of(config)
    robot = "" if config.robot == sims.robots.DEFAULT else f" on {config.robot_model.name}"
    if preset is not None and (previous is None or setting_diff(previous, config)):
        return f"Run {number}: {preset}{robot}"
    if previous is None:
        base = nearest_preset(config)
        changes = _changes_text(setting_diff(preset_on(base, config.robot), config))
        return f"Run {number}: {base}{robot}, {changes}"
    changes = setting_diff(previous, config)
    return f"Run {number}: {_changes_text(changes) if changes else 'same settings'}"


def _changes_text(changes: Sequence[Change]) -> str:
    what = ", ".join(f"{c.label} {c.new}" for c in changes[:NAMED_CHANGES])
    if len(changes) > NAMED_CHANGES:
        what += f" +{len(changes) - NAMED_CHANGES} more"
    return what


class RunHistory:
    """The kept runs, oldest first, bounded by count and bytes. Not thread-safe."""

    def __init__(
        self, max_runs: int = MAX_RUNS, max_bytes: int = MAX_BYTES, transient_s: float = TRANSIENT_S
    ):
        if max_runs < 1:
            raise ValueError(f"max_runs: must be at least 1, got {max_runs}")
        self.max_runs, self.max_bytes, self.transient_s = max_runs, max_bytes, transient_s
        self._entries: list[HistoryEntry] = []
        self._count = 0
        # (time, settings) of each change since the newest entry's, oldest first.
        self._changes: deque[tuple[float, SimulationConfig]] = deque(maxlen=MAX_NOTED_CHANGES)
        self._on_screen: Runs | None = None  # the runs last added, as given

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

    def changed(self, config: SimulationConfig, *, now: float | None = None) -> None:
        """The user put `config` in force at `now` (`time.monotonic()`, the default): its
        run, when it arrives, dates from then, and the run before it was passing if this
        came within `transient_s` of that run's change."""
        self._changes.append((time.monotonic() if now is None else now, config))

    def add(
        self,
        config: SimulationConfig,
        results: Runs,
        *,
        now: float | None = None,
        kept: Runs | None = None,
    ) -> tuple[HistoryEntry, list[HistoryEntry]]:
        """Keep a finished run, named after what changed since the newest kept run.

        A passing run, one whose settings the user changed again within `transient_s`
        (a step of a slider drag; see `changed`), is replaced by the next run under its
        number unless it was shown or renamed meanwhile: a drag leaves its last run, not
        every step, however long the runs take. A run of the newest kept run's settings
        renews its runs instead (nothing to compare).

        Args:
            config: the settings of the run.
            results: its run of each controller, as shown.
            now: the time it arrived (`time.monotonic()`, the default): when its settings
                came into force unless `changed` said so.
            kept: what to keep of `results` (default: `results` themselves).

        Returns:
            The new (or renewed) entry, and the entries dropped to stay within the
            bounds, oldest first: the oldest not shown, then (if still over) the oldest
            shown; never the new one.
        """
        now = time.monotonic() if now is None else now
        changed_at = next((t for t, c in reversed(self._changes) if c == config and t <= now), now)
        kept = results if kept is None else kept
        self._on_screen = results
        latest = self.latest
        passing = (
            latest is not None
            and not (latest.shown or latest.renamed)
            and (
                self._next_change(latest.changed_at, changed_at) - latest.changed_at
                < self.transient_s
            )
        )
        if passing:
            self._entries.pop()
        number = latest.number if passing else self._count + 1
        latest = self.latest
        if latest is not None and latest.config == config:
            return self._replace(latest.number, results=kept, nbytes=result_bytes(kept)), []
        self._count = max(self._count, number)
        name = auto_name(number, config, None if latest is None else latest.config)
        while self.by_name(name) is not None:  # a user took it for an older run
            name += "′"
        entry = HistoryEntry(number, name, config, kept, result_bytes(kept), changed_at)
        self._entries.append(entry)
        while self._changes and self._changes[0][0] < changed_at:
            self._changes.popleft()
        dropped = []
        for shown in (False, True):
            for old in list(self._entries[:-1]):
                if not self._over_bounds():
                    break
                if old.shown == shown:
                    self._entries.remove(old)
                    dropped.append(old)
        return entry, sorted(dropped, key=lambda e: e.number)

    def _next_change(self, since: float, default: float) -> float:
        """When the settings first changed after `since`: a noted change, else `default`."""
        return next((t for t, _ in self._changes if t > since), default)

    def _over_bounds(self) -> bool:
        return len(self._entries) > self.max_runs or (
            len(self._entries) > 1 and self.nbytes > self.max_bytes
        )

    def rename(self, number: int, name: str) -> HistoryEntry:
        """Give a kept run a new name: one line, at most MAX_NAME_LENGTH characters, not
        another run's; raises ValueError (one line, saying why) otherwise."""
        name = " ".join(name.split())
        if not name:
            raise ValueError("name: must not be empty")
        if len(name) > MAX_NAME_LENGTH:
            raise ValueError(f"name: must be at most {MAX_NAME_LENGTH} characters, got {len(name)}")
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
        first, each with the runs of the controllers `current` has (the tab's set; a run
        with none of them is left out) and of its robot (a run of another robot is left
        out too); a run of another case than the current one has it in its label: "Run 2:
        g₀ 20 (Case 1)"."""
        shown = None if not current else next(iter(current.values())).config
        case = None if shown is None else shown.case
        newest = self.current_entry(current)
        overlays = []
        for e in self._entries:
            runs = (
                e.results
                if not current
                else {name: run for name, run in e.results.items() if name in current}
            )
            same_robot = shown is None or e.config.robot == shown.robot
            if e.shown and e is not newest and runs and same_robot:
                overlays.append(Overlay(overlay_label(e, case), e.key, e.config, runs))
        return overlays

    def current_entry(self, current: Runs | None) -> HistoryEntry | None:
        """The newest entry, if these runs (the ones on screen) are the ones last added."""
        latest = self.latest
        on_screen = current is not None and current is self._on_screen
        return latest if latest is not None and on_screen else None


def overlay_label(entry: HistoryEntry, current_case: str | None) -> str:
    if current_case is None or entry.case == current_case:
        return entry.name
    return f"{entry.name} ({CASE_LABELS[entry.case]})"
