"""The tuning panel: a bounded gain-tuning job for the tab's case and settings.

"Start tuning" runs `sims.study.tune` (NSGA-II on two or three of `sims.study.tune.OBJECTIVES`: max
|e|, chattering, the initial peak torque; optionally under `sims tune`'s `--max-torque`
constraint) for one controller of the tab's set (the "Controllers" folder) or all of
them, each with the trial budget, within one time limit for the job (split evenly between
the controllers). Candidates are run in-process on the dashboard's pool at BACKGROUND
priority (`app.runtime.background`), so the tab's own reruns and other tabs go first. The Pareto
front so far is drawn live after each generation as a scatter in the plane of the first
two objectives (log10 of both, a colour per controller, the front of each joined in order
of the first; with three objectives the front is non-dominated in all three, so in the
plane some points lie behind others), with the current gains (black ring) and the
paper's (grey ring; a rival's defaults) of each controller evaluated the same way.
Choosing a front point in the list loads its gains into the sliders (`apply_config`:
validated, shown, rerun).

The panel follows the tab's set (`on_result`: the controllers of the run shown): the
"Tune" choices, the chart's series and the list are of the set's controllers, in
`sims.controllers.TABLE`'s order and each in its colour; a controller leaving the set
takes its front with it and stops a job that tunes it.

One job per tab: a new start cancels the running job, and so does closing the tab. A
job tunes the robot of the settings it started from (any robot: its candidates run on the
scalar kernel, `app.runtime.background.run_batch`).

Threads: viser's callback threads start, stop and choose (`start`, `stop`, `_choose`);
the panel's `JobRunner` thread (`app.runtime.panel.BackgroundPanel`) runs the job and writes the
chart, list and status line; the session's worker thread hands over the set
(`on_result`). `_lock` guards the points, the set and the list's choices; `_draw_lock`
keeps each write of the chart's series and data together.
"""

from __future__ import annotations

import itertools
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

import sims
from app.runtime.background import rows_table, run_batch
from app.runtime.panel import BackgroundPanel, PanelContext, QuietWrites, line_html
from app.runtime.worker import RunOutcome
from app.views.plots import COLORS
from sims import CONTROLLER_NAMES, CONTROLLERS, ConfigError, SimulationConfig
from sims.controllers import ALL_CONTROLLERS
from sims.paper.runs import PRESET_PAIRS
from sims.study.pareto import non_dominated
from sims.study.tune import (
    DEFAULT_POPULATION,
    OBJECTIVE_LABELS,
    OBJECTIVES,
    TuneSpec,
    build_space,
    evaluate_point,
    parse_max_torque,
    score,
    tune,
)

# Every choice of two or three of `sims tune`'s objectives; the first two span the chart.
OBJECTIVE_CHOICES = {
    " + ".join(OBJECTIVE_LABELS[name][0] for name in chosen): chosen
    for size in (2, 3)
    for chosen in itertools.combinations(OBJECTIVES, size)
}
DEFAULT_OBJECTIVES = ("max_abs_error", "chattering")
DEFAULT_TORQUE_BOUND = "rating"  # sims tune's --max-torque default: each joint's rated torque
PAPER_PRESETS = PRESET_PAIRS[0]
ALL = "all chosen"
NO_CHOICE = "–"
MIN_TRIALS, MAX_TRIALS, DEFAULT_TRIALS = 8, 500, 60
MIN_LIMIT_S, MAX_LIMIT_S, DEFAULT_LIMIT_S = 5, 900, 120
MIN_POPULATION = 4
SEED = 0
# Rings unlike every controller's colour (the computed-torque PD's is orange).
CURRENT_COLOR, PAPER_COLOR = "#000000", "#868e96"


@dataclass(frozen=True)
class Point:
    """One evaluated set of gains of one controller."""

    controller: str
    params: dict[str, Any]
    values: tuple[float, ...]  # of `objectives`, in their order
    number: int  # the trial's number (-1 for a marker)
    objectives: tuple[str, ...] = DEFAULT_OBJECTIVES

    @property
    def label(self) -> str:
        scores = ", ".join(
            f"{OBJECTIVE_LABELS[name][0]} {value:.3g} {OBJECTIVE_LABELS[name][1]}"
            for name, value in zip(self.objectives, self.values)
        )
        return f"{self.controller.upper()} trial {self.number}: {scores}"


def population(trials: int) -> int:
    """Candidates per generation: a quarter of the budget (several generations even for a
    tiny budget), at most the library's default."""
    return max(MIN_POPULATION, min(DEFAULT_POPULATION, trials // 4))


def front_of(points: list[Point]) -> list[Point]:
    """The mutually non-dominated points (in every objective), in order of the first."""
    if not points:
        return []
    keep = non_dominated(np.array([p.values for p in points]))
    return sorted((p for p, k in zip(points, keep) if k), key=lambda p: p.values)


def tune_choices(controllers: tuple[str, ...]) -> tuple[str, ...]:
    """The "Tune" dropdown's options for a set of controllers."""
    return (ALL, *(CONTROLLER_NAMES[name] for name in controllers))


def scatter_data(
    fronts: dict[str, list[Point]],
    current: dict[str, Point],
    paper: dict[str, Point],
    controllers: tuple[str, ...] = CONTROLLERS,
) -> tuple[np.ndarray, ...]:
    """Aligned uPlot data: log10 of the first objective as x; log10 of the second for the
    front of each of `controllers`, then the current gains, then the paper's (NaN where a
    series has no point)."""
    groups = [fronts.get(name, []) for name in controllers]
    current = {name: p for name, p in current.items() if name in controllers}
    paper = {name: p for name, p in paper.items() if name in controllers}
    groups += [list(current.values()), list(paper.values())]
    xs = sorted({math.log10(p.values[0]) for group in groups for p in group})
    if not xs:
        return (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in groups))
    column = {x: i for i, x in enumerate(xs)}
    data = [np.array(xs)]
    for group in groups:
        ys = np.full(len(xs), np.nan)
        for p in group:
            ys[column[math.log10(p.values[0])]] = math.log10(p.values[1])
        data.append(ys)
    return tuple(data)


def scatter_scales(data: tuple[np.ndarray, ...]) -> dict:
    """Fixed ranges around the points (viser keeps a stale automatic range across data
    updates, which can leave every point outside the plot)."""
    ranges = []
    for values in (data[0], np.concatenate(data[1:])):
        finite = values[np.isfinite(values)]
        low, high = (float(finite.min()), float(finite.max())) if finite.size else (0.0, 1.0)
        pad = max(0.1, 0.05 * (high - low))
        ranges.append([low - pad, high + pad])
    return {"x": {"time": False, "range": ranges[0]}, "y": {"range": ranges[1]}}


def scatter_series(
    objectives: tuple[str, ...] = DEFAULT_OBJECTIVES, controllers: tuple[str, ...] = CONTROLLERS
) -> tuple[dict, ...]:
    """The chart's series: x, a front per controller of `controllers` in its colour, then
    the two rings (as `scatter_data` orders them)."""
    ring = {"stroke": "rgba(0,0,0,0)", "spanGaps": False}
    paper_label = (
        "paper's gains"
        if set(controllers) <= set(CONTROLLERS)
        else "paper's gains (a rival's: its defaults)"
    )
    return (
        {"label": f"log₁₀ {OBJECTIVE_LABELS[objectives[0]][0]}"},
        *(
            {
                "label": f"{name.upper()} front",
                "stroke": COLORS[name],
                "width": 1,
                "spanGaps": True,
                "points": {"show": True, "size": 7, "fill": COLORS[name]},
            }
            for name in controllers
        ),
        {
            "label": "current gains",
            **ring,
            "points": {
                "show": True,
                "size": 12,
                "width": 2,
                "stroke": CURRENT_COLOR,
                "fill": "#fff0",
            },
        },
        {
            "label": paper_label,
            **ring,
            "points": {
                "show": True,
                "size": 16,
                "width": 2,
                "stroke": PAPER_COLOR,
                "fill": "#fff0",
            },
        },
    )


def scatter_title(objectives: tuple[str, ...]) -> str:
    x, y = (OBJECTIVE_LABELS[name][0] for name in objectives[:2])
    rest = "".join(f", front also in {OBJECTIVE_LABELS[name][0]}" for name in objectives[2:])
    return f"Pareto front: log₁₀ {y} vs log₁₀ {x}{rest}"


def scatter_axes(objectives: tuple[str, ...]) -> tuple[dict, dict]:
    (x, x_unit), (y, y_unit) = (OBJECTIVE_LABELS[name] for name in objectives[:2])
    return (
        {"label": f"log₁₀ {x} ({x_unit}), worst joint", "size": 36},
        {"label": f"log₁₀ {y} ({y_unit})", "size": 48},
    )


def _point(
    controller: str,
    params: dict[str, Any],
    values: tuple[float, ...],
    number: int,
    objectives: tuple[str, ...],
) -> Point | None:
    if not all(math.isfinite(v) and v > 0 for v in values):
        return None  # infeasible, or nothing to draw on log axes
    return Point(controller, params, tuple(values), number, objectives)


class TuningPanel(BackgroundPanel):
    """The "Tuning" tab of the plot panel: it tunes the context's current settings and
    loads a front point through its `apply_config`."""

    def __init__(self, context: PanelContext):
        super().__init__(context, "tuning-job", on_error=self._failed)
        gui, panel, self._apply_config = context.gui, context.tabs, context.apply_config
        self._lock = threading.Lock()
        self._fronts: dict[str, list[Point]] = {}
        self._current: dict[str, Point] = {}
        self._paper: dict[str, Point] = {}
        self._choices: dict[str, Point] = {}
        self._shown: tuple[str, ...] = CONTROLLERS  # the tab's set, until its first run
        self._objectives: tuple[str, ...] = DEFAULT_OBJECTIVES  # the chart's
        self._job: tuple[str, ...] = ()  # the controllers the job started last tunes
        self._draw_lock = threading.Lock()
        self._quiet = QuietWrites()  # our own writes of the list
        with panel.add_tab("Tuning"):
            gui.add_markdown(
                "**Gain tuning** (NSGA-II, as `python -m sims tune`) for the current case and "
                "settings: the Pareto front of the objectives, live. Pick a point to load "
                "its gains."
            )
            self.controller = gui.add_dropdown(
                "Tune",
                tune_choices(self._shown),
                initial_value=ALL,
                hint="One of the controllers the tab shows (the Controllers folder), or all.",
            )
            self.objectives = gui.add_dropdown(
                "Objectives",
                tuple(OBJECTIVE_CHOICES),
                initial_value=next(
                    label
                    for label, chosen in OBJECTIVE_CHOICES.items()
                    if chosen == DEFAULT_OBJECTIVES
                ),
                hint="Minimised together; the chart shows the first two. Peak |τ| is over "
                "the first 0.5 s, worst joint.",
            )
            self.max_torque = gui.add_text(
                "Max peak |τ| (N m)",
                DEFAULT_TORQUE_BOUND,
                hint="Constraint (sims tune --max-torque): peak |τ| over the whole run. rating: "
                "each joint within the robot's rated torque (the PUMA560's 97.6 / 186.4 / "
                "89.4 N m); a number: every joint at most this; none: no bound.",
            )
            self.trials = gui.add_slider("Trials each", MIN_TRIALS, MAX_TRIALS, 4, DEFAULT_TRIALS)
            self.limit = gui.add_slider(
                "Time limit (s)",
                MIN_LIMIT_S,
                MAX_LIMIT_S,
                5,
                DEFAULT_LIMIT_S,
                hint="For the whole job.",
            )
            start = gui.add_button("Start tuning", hint="Cancels a job already running.")
            start.on_click(lambda _: self.start())
            stop = gui.add_button("Stop")
            stop.on_click(lambda _: self.stop())
            self._status = gui.add_html(self._status_html("no job yet"))
            self.chart = gui.add_uplot(
                data=scatter_data({}, {}, {}),
                series=scatter_series(),
                title=scatter_title(DEFAULT_OBJECTIVES),
                scales=scatter_scales(scatter_data({}, {}, {})),
                axes=scatter_axes(DEFAULT_OBJECTIVES),
                height=320,
                padding=(10, 24, 0, 0),
            )
            self.choice = gui.add_dropdown(
                "Load front point", (NO_CHOICE,), hint="Loads the point's gains; the tab reruns."
            )
            self.choice.on_update(self._quiet.unless_writing(self._choose))

    # Any thread.
    @property
    def controllers(self) -> tuple[str, ...]:
        """The set the panel shows and tunes: the tab's."""
        with self._lock:
            return self._shown

    def on_result(self, outcome: RunOutcome) -> None:
        """A nominal run is shown: follow its set of controllers."""
        self.show_controllers(tuple(outcome.results))

    def show_controllers(self, chosen: tuple[str, ...]) -> None:
        """Show and tune `chosen` (in TABLE's order) from now on: the "Tune" choices, the
        chart's series and the list; a running job that tunes a controller no longer in
        the set stops."""
        chosen = tuple(name for name in ALL_CONTROLLERS if name in chosen)
        with self._lock:
            if chosen == self._shown:
                return
            self._shown = chosen
            for markers in (self._fronts, self._current, self._paper):
                for name in set(markers) - set(chosen):
                    del markers[name]
            gone = [name for name in self._job if name not in chosen]
        options = tune_choices(chosen)
        if tuple(self.controller.options) != options:
            value = self.controller.value
            self.controller.options = options
            self.controller.value = value if value in options else ALL
        if gone and self._runner.busy:
            self._runner.cancel()
            self._status.content = self._status_html(
                f"stopped: {', '.join(CONTROLLER_NAMES[n] for n in gone)} no longer chosen"
            )
        self._draw()

    def fronts(self) -> dict[str, list[Point]]:
        with self._lock:
            return {name: list(points) for name, points in self._fronts.items()}

    def start(self) -> None:
        """Start a job for the current settings with the budget in the widgets."""
        config = self._current_config()
        chosen, shown = self.controller.value, self.controllers
        controllers = (
            shown if chosen == ALL else tuple(n for n in shown if CONTROLLER_NAMES[n] == chosen)
        )
        if not controllers:  # a choice the set has just left
            self._status.content = self._status_html(f"cannot start: {chosen} is not chosen")
            return
        trials, limit_s = int(self.trials.value), float(self.limit.value)
        objectives = OBJECTIVE_CHOICES[self.objectives.value]
        try:  # the bound as sims tune checks it
            max_torque = parse_max_torque(str(self.max_torque.value))
            TuneSpec(
                base=config,
                space=build_space(config.controller),
                objectives=objectives,
                max_torque=max_torque,
            )
        except ConfigError as error:
            self._status.content = self._status_html(f"cannot start: {error}")
            return
        with self._lock:
            self._fronts, self._current, self._paper = {}, {}, {}
            self._objectives, self._job = objectives, controllers
        for name, value in (
            ("title", scatter_title(objectives)),
            ("axes", scatter_axes(objectives)),
        ):
            if getattr(self.chart, name) != value:
                setattr(self.chart, name, value)
        self._draw()
        self._status.content = self._status_html("starting")
        self._runner.start(
            lambda stopped: self._run(
                config, controllers, trials, limit_s, objectives, max_torque, stopped
            )
        )

    def stop(self) -> None:
        if self._runner.busy:
            self._runner.cancel()
            self._status.content = self._status_html("stopped")

    # viser's callback threads.
    def _choose(self) -> None:
        with self._lock:
            point = self._choices.get(self.choice.value)
        if point is None:
            return
        try:
            config = self._current_config().with_values(point.params)
        except ConfigError as error:
            self._status.content = self._status_html(f"cannot load: {error}")
            return
        self._apply_config(config)

    # The runner's thread.
    def _run(
        self,
        config: SimulationConfig,
        controllers: tuple[str, ...],
        trials: int,
        limit_s: float,
        objectives: tuple[str, ...],
        max_torque: float | tuple[float, ...] | None,
        stopped: Callable[[], bool],
    ) -> None:
        started = time.monotonic()
        for k, name in enumerate(controllers):
            deadline = started + limit_s * (k + 1) / len(controllers)
            base = config.with_values({"controller": name})
            spec = TuneSpec(
                base=base,
                space=build_space(name),
                objectives=objectives,
                max_torque=max_torque,
                population=population(trials),
            )
            self._tune_one(
                spec,
                trials,
                stopped,
                lambda deadline=deadline: stopped() or time.monotonic() > deadline,
            )
            if stopped():
                return
        self._publish(
            f"done in {time.monotonic() - started:.1f} s: "
            + ", ".join(
                f"{CONTROLLER_NAMES[n]} front of {len(self._fronts.get(n, []))}"
                for n in controllers
            )
        )

    def _tune_one(
        self, spec: TuneSpec, trials: int, cancelled: Callable[[], bool], stop: Callable[[], bool]
    ) -> None:
        """Mark the current and the paper's gains of the spec's controller, then tune it
        until `stop()` (the time limit, or `cancelled()`: then nothing more is shown)."""
        base, name, objectives = spec.base, spec.controller, spec.objectives

        def evaluate(configs):
            results = run_batch(
                self._pool, self._turns, configs, stopped=stop, in_flight=self._turns.slots
            )
            return rows_table(configs, results)

        current = {d.name: base.get(d.name) for d in spec.space}
        paper = sims.preset(PAPER_PRESETS[base.case])
        for markers, params in (
            (self._current, current),
            (self._paper, {d: paper.get(d) for d in current}),
        ):
            point = _point(
                name, params, evaluate_point(spec, params, evaluate).values, -1, objectives
            )
            if point is not None and not cancelled():
                self._keep(markers, name, point)
        live: list[Point] = []

        def evaluate_live(configs):
            """Evaluate a generation and add its feasible runs (as `sims.study.tune.score` judges
            them: completed, within the torque bound) to the live front."""
            rows = evaluate(configs)
            for k, config in enumerate(configs):
                scored = score(spec, rows.iloc[[k]])  # one plant per candidate
                params = {d.name: config.get(d.name) for d in spec.space}
                point = (
                    _point(name, params, scored.values, len(live), objectives)
                    if scored.feasible
                    else None
                )
                if point is not None:
                    live.append(point)
            self._keep(self._fronts, name, front_of(live))
            return rows

        result = tune(
            spec,
            trials=trials,
            seed=SEED,
            evaluate=evaluate_live,
            should_stop=stop,
            on_progress=lambda state: (
                cancelled()
                or self._publish(
                    f"{CONTROLLER_NAMES[name]}: {state.done} of {state.total} trials, "
                    f"front of {state.front_size}"
                )
            ),
        )
        if cancelled():
            return
        points = [_point(name, t.params, t.values, t.number, objectives) for t in result.front]
        self._keep(self._fronts, name, front_of([p for p in points if p is not None]))
        self._publish(
            f"{CONTROLLER_NAMES[name]}: {len(result.trials)} trials in "
            f"{result.wall_time_s:.1f} s, front of {len(result.front)}"
        )

    def _keep(self, points: dict[str, Any], name: str, value: Any) -> None:
        """Store a controller's front or marker, unless it has left the set (its job is
        being stopped)."""
        with self._lock:
            if name in self._shown:
                points[name] = value

    def _publish(self, text: str) -> None:
        self._draw()
        self._status.content = self._status_html(text)

    # Any thread.
    def _draw(self) -> None:
        """The chart and the list from the points of the set's controllers."""
        with self._draw_lock:
            with self._lock:
                shown = self._shown
                data = scatter_data(self._fronts, self._current, self._paper, shown)
                series = scatter_series(self._objectives, shown)
                points = [p for name in shown for p in self._fronts.get(name, [])]
                self._choices = {p.label: p for p in points}
                options = (NO_CHOICE, *self._choices)
            scales = scatter_scales(data)
            if self.chart.series != series:
                self.chart.series = series
            if self.chart.scales != scales:
                self.chart.scales = scales
            self.chart.data = data
            if tuple(self.choice.options) != options:
                with self._quiet.writing():
                    self.choice.options = options

    def _failed(self, error: BaseException) -> None:
        self._status.content = self._status_html(f"failed: {error}")

    @staticmethod
    def _status_html(text: str) -> str:
        return line_html("tuning-status", text)
