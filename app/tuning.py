"""The tuning panel: a bounded gain-tuning job for the tab's case and settings.

"Start tuning" runs `sims.tune` (NSGA-II on max |e| and chattering) for the chosen
controller or all three, each with the trial budget, within one time limit for the job
(split evenly between the controllers). Candidates are run in-process on the
dashboard's pool at BACKGROUND priority (`app.background`), so the tab's own reruns and
other tabs go first. The Pareto front so far is drawn live after each generation as a
scatter in the error-chattering plane (log10 of both, a colour per controller, the front
of each joined in order of error), with the current gains (black ring) and the paper's
(orange ring) of each controller evaluated the same way. Choosing a front point in the
list loads its gains into the sliders (`apply_config`: validated, shown, rerun).

One job per tab: a new start cancels the running job, and so does closing the tab.

Threads: viser's callback threads start, stop and choose (`start`, `stop`, `_choose`);
the panel's `JobRunner` thread runs the job and writes the chart, list and status line;
`_lock` guards the points and the list's choices.
"""

from __future__ import annotations

import html
import math
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass
from typing import Any

import numpy as np

import sims
from sims import CONTROLLER_NAMES, CONTROLLERS, ConfigError, SimulationConfig
from sims.pareto import non_dominated
from sims.tune import (
    DEFAULT_POPULATION,
    TuneSpec,
    build_space,
    evaluate_point,
    run_objectives,
    tune,
)

from .background import JobRunner, rows_table, run_batch
from .fair_share import Turns
from .plots import COLORS

OBJECTIVES = ("max_abs_error", "chattering")  # the plane the front is drawn in
PAPER_PRESETS = {"sign": "paper_case_1", "sat": "paper_case_2"}
ALL = "all three"
NO_CHOICE = "–"
MIN_TRIALS, MAX_TRIALS, DEFAULT_TRIALS = 8, 500, 60
MIN_LIMIT_S, MAX_LIMIT_S, DEFAULT_LIMIT_S = 5, 900, 120
MIN_POPULATION = 4
SEED = 0
CURRENT_COLOR, PAPER_COLOR = "#000000", "#f08c00"


@dataclass(frozen=True)
class Point:
    """One evaluated set of gains of one controller."""

    controller: str
    params: dict[str, Any]
    error: float  # max |e| over the window, worst joint (rad)
    chattering: float
    number: int  # the trial's number (-1 for a marker)

    @property
    def label(self) -> str:
        return (f"{self.controller.upper()} trial {self.number}: max |e| {self.error:.3g} rad, "
                f"chattering {self.chattering:.3g}")


def population(trials: int) -> int:
    """Candidates per generation: a quarter of the budget (several generations even for a
    tiny budget), at most the library's default."""
    return max(MIN_POPULATION, min(DEFAULT_POPULATION, trials // 4))


def front_of(points: list[Point]) -> list[Point]:
    """The mutually non-dominated points, in order of error."""
    if not points:
        return []
    keep = non_dominated(np.array([(p.error, p.chattering) for p in points]))
    return sorted((p for p, k in zip(points, keep) if k), key=lambda p: (p.error, p.chattering))


def scatter_data(fronts: dict[str, list[Point]], current: dict[str, Point],
                 paper: dict[str, Point]) -> tuple[np.ndarray, ...]:
    """Aligned uPlot data: log10 error as x; log10 chattering of each controller's front,
    then of the current gains, then of the paper's (NaN where a series has no point)."""
    groups = [fronts.get(name, []) for name in CONTROLLERS]
    groups += [list(current.values()), list(paper.values())]
    xs = sorted({math.log10(p.error) for group in groups for p in group})
    if not xs:
        return (np.array([0.0, 1.0]), *(np.full(2, np.nan) for _ in groups))
    column = {x: i for i, x in enumerate(xs)}
    data = [np.array(xs)]
    for group in groups:
        ys = np.full(len(xs), np.nan)
        for p in group:
            ys[column[math.log10(p.error)]] = math.log10(p.chattering)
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


def scatter_series() -> tuple[dict, ...]:
    ring = {"stroke": "rgba(0,0,0,0)", "spanGaps": False}
    return (
        {"label": "log₁₀ max |e|"},
        *({"label": f"{name.upper()} front", "stroke": COLORS[name], "width": 1,
           "spanGaps": True, "points": {"show": True, "size": 7, "fill": COLORS[name]}}
          for name in CONTROLLERS),
        {"label": "current gains", **ring,
         "points": {"show": True, "size": 12, "width": 2, "stroke": CURRENT_COLOR,
                    "fill": "#fff0"}},
        {"label": "paper's gains", **ring,
         "points": {"show": True, "size": 16, "width": 2, "stroke": PAPER_COLOR,
                    "fill": "#fff0"}},
    )


def _point(controller: str, params: dict[str, Any], values: tuple[float, ...],
           number: int) -> Point | None:
    error, chattering = values
    if not (math.isfinite(error) and math.isfinite(chattering) and error > 0 and chattering > 0):
        return None  # infeasible, or nothing to draw on log axes
    return Point(controller, params, error, chattering, number)


class TuningPanel:
    """The "Tuning" tab of the plot panel.

    Args:
        gui: the tab's GUI API.
        panel: the plot panel (its tabs).
        pool, turns: the dashboard's shared executor and CPU turns.
        current_config: the settings the tab runs now.
        apply_config: validates, shows and reruns a config (False if refused).
    """

    def __init__(self, gui, panel, pool: Executor, turns: Turns, *,
                 current_config: Callable[[], SimulationConfig],
                 apply_config: Callable[[SimulationConfig], bool]):
        self._pool, self._turns = pool, turns
        self._current_config, self._apply_config = current_config, apply_config
        self._lock = threading.Lock()
        self._fronts: dict[str, list[Point]] = {}
        self._current: dict[str, Point] = {}
        self._paper: dict[str, Point] = {}
        self._choices: dict[str, Point] = {}
        self._quiet = threading.local()  # set while we write the list ourselves
        with panel.add_tab("Tuning"):
            gui.add_markdown(
                "**Gain tuning** (NSGA-II) for the current case and settings: the Pareto "
                "front of max |e| and chattering, live. Pick a point to load its gains.")
            self.controller = gui.add_dropdown(
                "Tune", (ALL, *(CONTROLLER_NAMES[n] for n in CONTROLLERS)), initial_value=ALL)
            self.trials = gui.add_slider("Trials each", MIN_TRIALS, MAX_TRIALS, 4, DEFAULT_TRIALS)
            self.limit = gui.add_slider("Time limit (s)", MIN_LIMIT_S, MAX_LIMIT_S, 5,
                                        DEFAULT_LIMIT_S, hint="For the whole job.")
            start = gui.add_button("Start tuning", hint="Cancels a job already running.")
            start.on_click(lambda _: self.start())
            stop = gui.add_button("Stop")
            stop.on_click(lambda _: self.stop())
            self._status = gui.add_html(self._status_html("no job yet"))
            self.chart = gui.add_uplot(
                data=scatter_data({}, {}, {}), series=scatter_series(),
                title="Pareto front: log₁₀ chattering vs log₁₀ max |e|",
                scales=scatter_scales(scatter_data({}, {}, {})),
                axes=({"label": "log₁₀ max |e| (rad), window, worst joint", "size": 36},
                      {"label": "log₁₀ chattering", "size": 48}),
                height=320, padding=(10, 24, 0, 0))
            self.choice = gui.add_dropdown("Load front point", (NO_CHOICE,),
                                           hint="Loads the point's gains; the tab reruns.")
            self.choice.on_update(self._choose)
        self._runner = JobRunner("tuning-job", on_error=self._failed)

    # Any thread.
    @property
    def busy(self) -> bool:
        return self._runner.busy

    def wait_idle(self, timeout: float | None = None) -> bool:
        return self._runner.wait_idle(timeout)

    def fronts(self) -> dict[str, list[Point]]:
        with self._lock:
            return {name: list(points) for name, points in self._fronts.items()}

    def start(self) -> None:
        """Start a job for the current settings with the budget in the widgets."""
        config = self._current_config()
        chosen = self.controller.value
        controllers = CONTROLLERS if chosen == ALL else tuple(
            n for n in CONTROLLERS if CONTROLLER_NAMES[n] == chosen)
        trials, limit_s = int(self.trials.value), float(self.limit.value)
        with self._lock:
            self._fronts, self._current, self._paper = {}, {}, {}
        self._status.content = self._status_html("starting")
        self._runner.start(lambda stopped: self._run(config, controllers, trials, limit_s,
                                                     stopped))

    def stop(self) -> None:
        if self._runner.busy:
            self._runner.cancel()
            self._status.content = self._status_html("stopped")

    def close(self) -> None:
        self._runner.close()

    # viser's callback threads.
    def _choose(self, _event) -> None:
        if getattr(self._quiet, "active", False):  # our own write of the list
            return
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
    def _run(self, config: SimulationConfig, controllers: tuple[str, ...], trials: int,
             limit_s: float, stopped: Callable[[], bool]) -> None:
        started = time.monotonic()
        for k, name in enumerate(controllers):
            deadline = started + limit_s * (k + 1) / len(controllers)
            self._tune_one(config.with_values({"controller": name}), trials, stopped,
                           lambda deadline=deadline: stopped() or time.monotonic() > deadline)
            if stopped():
                return
        self._publish(f"done in {time.monotonic() - started:.1f} s: " + ", ".join(
            f"{n.upper()} front of {len(self._fronts.get(n, []))}" for n in controllers))

    def _tune_one(self, base: SimulationConfig, trials: int, cancelled: Callable[[], bool],
                  stop: Callable[[], bool]) -> None:
        """Mark the current and the paper's gains of `base`'s controller, then tune it
        until `stop()` (the time limit, or `cancelled()`: then nothing more is shown)."""
        name = base.controller
        spec = TuneSpec(base=base, space=build_space(name), objectives=OBJECTIVES,
                        population=population(trials))

        def evaluate(configs):
            results = run_batch(self._pool, self._turns, configs, stopped=stop,
                                in_flight=self._turns.slots)
            return rows_table(configs, results)

        current = {d.name: base.get(d.name) for d in spec.space}
        paper = sims.preset(PAPER_PRESETS[base.case])
        for markers, params in ((self._current, current),
                                (self._paper, {d: paper.get(d) for d in current})):
            point = _point(name, params, evaluate_point(spec, params, evaluate).values, -1)
            if point is not None and not cancelled():
                with self._lock:
                    markers[name] = point
        live: list[Point] = []

        def evaluate_live(configs):
            """Evaluate a generation and add its feasible runs to the live front."""
            rows = evaluate(configs)
            values = run_objectives(rows)[:, :len(OBJECTIVES)]
            for config, ok, pair in zip(configs, rows["status"] == "ok", values):
                params = {d.name: config.get(d.name) for d in spec.space}
                point = _point(name, params, tuple(pair), len(live)) if ok else None
                if point is not None:
                    live.append(point)
            with self._lock:
                self._fronts[name] = front_of(live)
            return rows

        result = tune(spec, trials=trials, seed=SEED, evaluate=evaluate_live, should_stop=stop,
                      on_progress=lambda state: cancelled() or self._publish(
                          f"{name.upper()}: {state.done} of {state.total} trials, "
                          f"front of {state.front_size}"))
        if cancelled():
            return
        points = [_point(name, t.params, t.values, t.number) for t in result.front]
        with self._lock:
            self._fronts[name] = front_of([p for p in points if p is not None])
        self._publish(f"{name.upper()}: {len(result.trials)} trials in "
                      f"{result.wall_time_s:.1f} s, front of {len(result.front)}")

    def _publish(self, text: str) -> None:
        with self._lock:
            data = scatter_data(self._fronts, self._current, self._paper)
            points = [p for name in CONTROLLERS for p in self._fronts.get(name, [])]
            self._choices = {p.label: p for p in points}
            options = (NO_CHOICE, *self._choices)
        scales = scatter_scales(data)
        if self.chart.scales != scales:
            self.chart.scales = scales
        self.chart.data = data
        if tuple(self.choice.options) != options:
            self._quiet.active = True
            try:
                self.choice.options = options
            finally:
                self._quiet.active = False
        self._status.content = self._status_html(text)

    def _failed(self, error: BaseException) -> None:
        self._status.content = self._status_html(f"failed: {error}")

    @staticmethod
    def _status_html(text: str) -> str:
        return f'<div id="tuning-status" style="font-size:0.8em">{html.escape(text)}</div>'
