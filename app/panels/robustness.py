"""Robustness bands: the tab's Monte Carlo over the plant, drawn as shaded bands.

After a tab's nominal run is shown, and while the "Monte Carlo" box is ticked, the panel
runs N plants (`sims.study.sweep.monte_carlo_plants` around the current settings, the same N
plants for every controller) for each controller at BACKGROUND priority
(`app.runtime.background`). The plants spread over the tab's own link mass, inertia and payload
magnitudes, by default `sims.paper.robustness.PLANT_SPREAD` (what `python -m sims figures`
draws: ±20 % and 0-5 kg), and over the disturbance and noise of the current settings;
the tab says which (`spread_text`). On every robot: the plants are the robot's own Monte
Carlo (its sidecar's `[mismatch]` links and payload point, `sims.robots.mismatch`), and
the bands are drawn on each of its n joints' charts. The plants run on the batch kernel
(`sims.batch`: the PUMA560's closed-form one, user laws too; the n-joint one on any other
robot), in blocks of up to its LANES plants of one controller, a block a pool task
(`app.runtime.background.run_blocks`), which takes its CPU turns between chunks of steps.
The kernel keeps no samples: it reduces each plant's samples, as it goes, to the min and
max of its tracking error and applied torque per joint and time bucket (the edges of the
nominal charts, `app.views.plots.time_edges`; the buckets `app.views.envelope.envelope` puts
the scalar run's samples in, within the batch kernel's rounding: docs/batch.md), so N = 500
costs a few tens of MB, not the full series; a diverged plant's buckets after its
divergence are empty. A user law on another robot than the PUMA560, which the n-joint batch
kernel does not run, runs plant by plant on the scalar kernel (`sims.simulate`), its
samples reduced to the same buckets here (`result_extremes`). Across the plants, per
bucket, the charts get a shaded band from the 5th to the 95th percentile and a thin line
for the worst plant; the metrics get median / p95 / worst columns and the diverged share
(`sims.study.sweep_table.summary_table`, of each plant's `result_row`). The bands fill in
as blocks finish; any newer change of the settings stops the Monte Carlo (within a chunk),
and the next nominal result starts it again. 200 plants of each of the paper's three
controllers, 20 s of Case 1, are shown 2.0-2.7 s after the nominal result with the arm
playing on the shared 2-core machine (10-19 s plant by plant on the scalar kernel;
`python -m bench.bands_latency`, docs/batch.md, "The dashboard's bands").

A batch kernel not in numba's disk cache is compiled by a child process, not in the server
(whose tabs its compile would stall), by `app.runtime.background.load_batch_kernel`: a
law's PUMA560 kernel, or the n-joint kernel (one for every law and robot).

Threads: viser's callback threads tick the box or move N (`_restart`); the session's
worker thread hands over each nominal result (`on_result`); the panel's `JobRunner`
thread (`app.runtime.panel.BackgroundPanel`) runs the plants and computes the band statistics,
then publishes them under `_lock` and asks the session to redraw (which draws under its
display lock and reads the published statistics through `bands_of`).
"""

from __future__ import annotations

import html
import math
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from app.runtime.background import run_batch as run_scalar
from app.runtime.background import run_blocks
from app.runtime.panel import BackgroundPanel, PanelContext, line_html
from app.runtime.worker import RunOutcome
from app.views.envelope import envelope_columns
from app.views.overlay import Overlay
from app.views.plots import (
    COLORS,
    DRAW_ORDER,
    JointCharts,
    View,
    chart_data,
    log_magnitude,
    time_edges,
    unlisted,
)
from sims import CONTROLLER_NAMES, SimulationConfig, SimulationResult, robots
from sims.batch import runner as batch_runner
from sims.batch.kernel import LANES
from sims.batch.runner import VECTOR_WIDTH, BatchRun
from sims.metric_table import metric
from sims.paper.robustness import PLANT_SPREAD, spread_text
from sims.parameters import parameter
from sims.study.sweep import monte_carlo_plants, result_row
from sims.study.sweep_table import PERCENTILE, SUMMARY_METRICS, summary_table

MIN_PLANTS, MAX_PLANTS, DEFAULT_PLANTS = 10, 500, 50
# The spread's sliders: (parameter, label, factor from the parameter to the slider, step).
SPREAD_SLIDERS = (
    ("mismatch.mass_error", "Link masses ± (%)", 100.0, 1.0),
    ("mismatch.inertia_error", "Link inertias ± (%)", 100.0, 1.0),
    ("mismatch.payload", "Payload up to (kg)", 1.0, 0.1),
)
BAND_LOW, BAND_HIGH = 0.05, 0.95  # the shaded band: these quantiles over the plants
REDRAW_S = 1.0  # the bands are redrawn at most this often while plants finish
MONTE_CARLO_SEED = 0
BANDED = ("Error", "Torque")  # the quantities that get bands
METRIC_LABELS = {name: metric(name).titled for name in SUMMARY_METRICS}


def plant_extremes(run: BatchRun) -> dict[str, np.ndarray]:
    """One plant's error and torque per bucket, (n joints, buckets, [min, max]) as float32
    (what the bands keep of it)."""
    extremes = run.extremes
    if extremes is None:
        raise ValueError("the plant's run has no bucket extremes (run it with bucket_edges)")
    return {
        "Error": extremes.error.astype(np.float32),
        "Torque": extremes.torque.astype(np.float32),
    }


def result_extremes(result: SimulationResult, edges: np.ndarray) -> dict[str, np.ndarray]:
    """`plant_extremes` of a plant run on the scalar kernel: its recorded error and torque
    samples per bucket of `edges` (`app.views.envelope.envelope_columns`), (n joints,
    buckets, [min, max]) as float32; NaN for a bucket without a sample."""
    out = {}
    for quantity, values in (("Error", result.tracking_error), ("Torque", result.torque)):
        pairs = envelope_columns(result.time, values, edges).reshape(len(edges) - 1, 2, -1)
        low, high = np.fmin(pairs[:, 0], pairs[:, 1]), np.fmax(pairs[:, 0], pairs[:, 1])
        out[quantity] = np.stack([low.T, high.T], axis=-1).astype(np.float32)
    return out


def plant_row(config: SimulationConfig, run: BatchRun) -> dict:
    """The plant's row for the summary table: the columns of `result_row` (it reads the
    status, `diverged_at` and `metrics`, which a batch run reports as a result does)."""
    return result_row(config, run)  # type: ignore[arg-type]


def block_size(n: int) -> int:
    """Plants of one controller per batch block: n split into the fewest blocks of at most
    LANES, as evenly as whole vector widths allow (200 -> 56, 56, 56 and 32: a block of 50
    costs as much as one of 56, `sims.batch.runner.VECTOR_WIDTH`)."""
    even = math.ceil(n / math.ceil(n / LANES))
    return min(n, math.ceil(even / VECTOR_WIDTH) * VECTOR_WIDTH)


@dataclass(frozen=True)
class Band:
    """Per joint and bucket (n, B): the band's edges and the worst plant's envelope
    (`worst_low` is None for a magnitude, which has only an upper worst)."""

    low: np.ndarray
    high: np.ndarray
    worst_high: np.ndarray
    worst_low: np.ndarray | None


def nan_quantile(values: np.ndarray, q: float) -> np.ndarray:
    """`np.nanquantile(values, q, axis=0)` (linear interpolation), vectorised: numpy's
    goes column by column, a second for a few hundred plants."""
    ordered = np.sort(values, axis=0)  # NaN last
    count = np.sum(~np.isnan(values), axis=0)
    position = q * np.maximum(count - 1, 0)
    below = np.floor(position).astype(int)
    above = np.minimum(below + 1, np.maximum(count - 1, 0))
    low = np.take_along_axis(ordered, below[None], axis=0)[0]
    high = np.take_along_axis(ordered, above[None], axis=0)[0]
    out = low + (position - below) * (high - low)
    return np.where(count > 0, out, np.nan)


def band_of(extremes: list[np.ndarray] | np.ndarray, magnitude: bool) -> Band:
    """The band over plants of one controller and quantity.

    Args:
        extremes: per plant, (n joints, B, 2) bucket minima and maxima (a list, or
            stacked).
        magnitude: the band of the bucket max |value| (the log view), else of the signed
            value (the 5th percentile of the bucket minima to the 95th of the maxima).
    """
    stacked = np.asarray(extremes, dtype=float)  # (N, n, B, 2)
    low, high = stacked[..., 0], stacked[..., 1]
    # fmax / fmin skip NaN (a bucket a plant did not reach), and a bucket no plant reached
    # stays NaN, as on the charts: nanmax's result without its copies and warnings.
    if magnitude:
        peak = np.fmax(np.abs(low), np.abs(high))
        return Band(
            nan_quantile(peak, BAND_LOW),
            nan_quantile(peak, BAND_HIGH),
            np.fmax.reduce(peak, axis=0),
            None,
        )
    return Band(
        nan_quantile(low, BAND_LOW),
        nan_quantile(high, BAND_HIGH),
        np.fmax.reduce(high, axis=0),
        np.fmin.reduce(low, axis=0),
    )


class BandCache:
    """The bands of each controller, recomputed only for those with new plants since (the
    quantiles over every plant are what a redraw costs; blocks finish one controller at a
    time). Used on one thread."""

    def __init__(self) -> None:
        self._bands: dict[str, tuple[int, dict[tuple[str, str], Band]]] = {}

    def of(
        self, extremes: dict[str, list[dict[str, np.ndarray]]], stale: Callable[[], bool]
    ) -> dict[tuple[str, str], Band] | None:
        """Every band of the controllers with plants; None if `stale()` turned True."""
        out: dict[tuple[str, str], Band] = {}
        for name, per_plant in extremes.items():
            if not per_plant:
                continue
            count, cached = self._bands.get(name, (0, {}))
            if count != len(per_plant):
                if stale():
                    return None
                error = np.stack([p["Error"] for p in per_plant]).astype(float)
                cached = {
                    (name, "Error"): band_of(error, False),
                    (name, "Error log"): band_of(error, True),
                    (name, "Torque"): band_of([p["Torque"] for p in per_plant], False),
                }
                self._bands[name] = (len(per_plant), cached)
            out.update(cached)
        return out


@dataclass(frozen=True)
class BandSet:
    """The published bands of one nominal config: `bands[(controller, view key)]`, where
    the view key is "Error", "Error log" or "Torque"; `plants` per controller so far."""

    config: SimulationConfig
    bands: dict[tuple[str, str], Band]
    plants: dict[str, int]


def view_key(view: View) -> str | None:
    """Which band a view draws, None for a quantity without bands."""
    if view.quantity not in BANDED:
        return None
    return "Error log" if view.quantity == "Error" and view.log_error else view.quantity


def with_bands(
    data: tuple[np.ndarray, ...],
    series: tuple[dict, ...],
    band_set: BandSet | None,
    view: View,
    joint: int,
) -> tuple[tuple[np.ndarray, ...], tuple[dict, ...], tuple[dict, ...] | None]:
    """A chart's data and series with the bands of the visible controllers appended.

    Returns:
        (data, series, the uPlot `bands` option or None).
    """
    key = view_key(view)
    if band_set is None or key is None:
        return data, series, None
    log = key == "Error log"
    data, series, fills = list(data), list(series), []
    for name in DRAW_ORDER:
        band = band_set.bands.get((name, key))
        if band is None or name not in view.visible:
            continue
        color, label = COLORS[name], name.upper()
        lines = [
            (band.high, f"{label} p{100 * BAND_HIGH:g}", {"width": 0.6, "alpha": 0.5}),
            (band.low, f"{label} p{100 * BAND_LOW:g}", {"width": 0.6, "alpha": 0.5}),
            (band.worst_high, f"{label} worst", {"width": 0.8, "dash": [2, 3]}),
        ]
        if band.worst_low is not None:
            lines.append((band.worst_low, f"{label} worst", {"width": 0.8, "dash": [2, 3]}))
        fills.append({"series": (len(series), len(series) + 1), "fill": color + "2e"})
        for i, (values, text, style) in enumerate(lines):
            column = np.repeat(values[joint], 2)  # both points of each bucket
            data.append(log_magnitude(column) if log else column)
            line = {
                "label": text,
                "stroke": color,
                "spanGaps": True,
                "points": {"show": False},
                **style,
            }
            # One legend entry per band: its first line names them all.
            series.append(
                {**line, "label": f"{label} p{100 * BAND_LOW:g}-p{100 * BAND_HIGH:g}"}
                if i == 0
                else unlisted(line)
            )
    return tuple(data), tuple(series), tuple(fills) or None


def nominal_edges(results: dict[str, SimulationResult]) -> np.ndarray:
    """The bucket edges of the nominal charts (as `app.views.plots.chart_data` takes them)."""
    longest = max(results.values(), key=lambda r: len(r.time))
    return time_edges(longest.config.duration, len(longest.time))


class BandedCharts(JointCharts):
    """The per-joint charts, with the robustness bands of `bands_of(results)` drawn on
    the error and torque views. Not thread-safe: called under the session's display lock."""

    def __init__(self, gui, **options):
        super().__init__(gui, **options)
        self.bands_of: Callable[[dict[str, SimulationResult]], BandSet | None] = lambda results: (
            None
        )
        self._band_set: BandSet | None = None

    def show(
        self,
        results: dict[str, SimulationResult],
        overlays: Sequence[Overlay],
        view: View,
        cursor_time: float | None,
    ) -> None:
        self._band_set = self.bands_of(results)
        super().show(results, overlays, view, cursor_time)

    def chart(
        self,
        results: dict[str, SimulationResult],
        overlays: Sequence[Overlay],
        view: View,
        joint: int,
    ) -> tuple[tuple[np.ndarray, ...], tuple[dict, ...], tuple[dict, ...] | None]:
        data, series = chart_data(results, overlays, view, joint)
        return with_bands(data, series, self._band_set, view, joint)


def summary_html(table: pd.DataFrame, plants: int, total: int) -> str:
    """Median / p95 / worst of each summary metric per controller, and the diverged share."""
    labels = ("median", f"p{PERCENTILE}", "worst")
    head = "".join(
        f'<th colspan="3" style="color:{COLORS[row.controller]}">'
        f"{CONTROLLER_NAMES[row.controller]}</th>"
        for row in table.itertuples()
    )
    sub = "".join(
        f'<th style="text-align:right;padding:0 4px">{label}</th>'
        for _ in table.itertuples()
        for label in labels
    )
    rows = []
    for name in SUMMARY_METRICS:
        cells = "".join(
            f'<td style="text-align:right;padding:0 4px">'
            f"{_number(getattr(row, f'{name}_{label}'))}</td>"
            for row in table.itertuples()
            for label in labels
        )
        rows.append(f"<tr><td>{html.escape(METRIC_LABELS[name])}</td>{cells}</tr>")
    diverged = "".join(
        f'<td colspan="3" style="text-align:center">{100 * row.diverged_share:.0f} %'
        f" of {row.runs}</td>"
        for row in table.itertuples()
    )
    rows.append(f"<tr><td>diverged</td>{diverged}</tr>")
    return (
        '<div style="font-size:0.75em;overflow-x:auto;padding-right:12px">'
        f"<div>Monte Carlo: {plants} of {total} plant runs; worst joint per run.</div>"
        '<table id="robustness-table" style="border-collapse:collapse;width:100%">'
        f"<tr><th></th>{head}</tr><tr><th></th>{sub}</tr>{''.join(rows)}</table></div>"
    )


def _number(value: float) -> str:
    if not np.isfinite(value):
        return "–"
    return f"{value:.3g}" if 1e-2 <= abs(value) < 1e4 or value == 0 else f"{value:.2e}"


class RobustnessPanel(BackgroundPanel):
    """The "Robustness" tab, the table under the metrics, and the Monte Carlo behind them.

    Construct it inside the plot panel's "Plots" tab, after the metrics: the summary
    table goes there, the controls into a tab of their own. The context's charts (a
    `BandedCharts`) draw the bands (their `bands_of` is set here); its `set_view()`
    redraws them; the settings in force stop the bands.
    """

    def __init__(self, context: PanelContext):
        super().__init__(context, "robustness-bands")
        gui, panel, charts = context.gui, context.tabs, context.charts
        self._redraw = context.set_view
        self._lock = threading.Lock()  # guards _nominal, _published and _enabled_n
        self._nominal: RunOutcome | None = None
        self._published: BandSet | None = None
        self._table = gui.add_html("")
        with panel.add_tab("Robustness"):
            gui.add_markdown(
                "**Monte Carlo bands**: after each run, the same N random plants for every "
                "controller, drawn on the Error and Torque plots as a 5-95 % band and the "
                "worst plant; summary under the metrics. Each plant draws its link masses, "
                "inertias and payload from the spread below (by default that of "
                "`python -m sims figures`), its disturbance scale from 0 to twice the "
                "current one, and fresh sensor noise at the current level."
            )
            self.enabled = gui.add_checkbox(
                "Monte Carlo", False, hint="Runs below every tab's interactive reruns."
            )
            self.plants = gui.add_slider("Plants N", MIN_PLANTS, MAX_PLANTS, 10, DEFAULT_PLANTS)
            self.spread = {
                name: gui.add_slider(
                    label,
                    0.0,
                    parameter(name).high * factor,
                    step,
                    PLANT_SPREAD[name] * factor,
                    hint=f"{parameter(name).label}: each plant draws "
                    "within this. Not the nominal run's plant.",
                )
                for name, label, factor, step in SPREAD_SLIDERS
            }
            self._spread_text = gui.add_html("")
            self._status = gui.add_html(self._status_html("off"))
        self._settings = (False, DEFAULT_PLANTS, self._spread_values())
        self._show_spread(context.current_config())
        self.enabled.on_update(lambda _: self._restart())
        self.plants.on_update(lambda _: self._restart())
        for slider in self.spread.values():
            slider.on_update(lambda _: self._restart())
        charts.bands_of = self.bands_of

    # Any thread.
    def bands_of(self, results: dict[str, SimulationResult]) -> BandSet | None:
        """The published bands, if they belong to these results' settings."""
        with self._lock:
            if self._nominal is None or self._nominal.results is not results:
                return None
            return self._published

    def plant_base(self, config: SimulationConfig) -> SimulationConfig:
        """The config the plants are drawn around: `config` with the tab's spread."""
        return config.with_values(self._spread_values())

    def _spread_values(self) -> dict[str, float]:
        return {
            name: float(self.spread[name].value) / factor for name, _, factor, _ in SPREAD_SLIDERS
        }

    def _show_spread(self, config: SimulationConfig) -> None:
        self._spread_text.content = (
            '<div id="robustness-spread" style="font-size:0.8em">Drawn: '
            f"{html.escape(spread_text(self.plant_base(config)))}</div>"
        )

    def on_result(self, outcome: RunOutcome) -> None:
        """A nominal result is shown: start its Monte Carlo (if the box is ticked)."""
        with self._lock:
            previous, self._nominal = self._nominal, outcome
            kept = (
                previous is not None
                and previous.config == outcome.config
                and tuple(previous.results) == tuple(outcome.results)  # the same set
                and self._settings
                == (self.enabled.value, int(self.plants.value), self._spread_values())
                and (self._published is not None or self._runner.busy)
            )
        if not kept:
            self._restart()  # writes the spread line of the new config
            return
        self._show_spread(outcome.config)
        if self._published is not None:
            self._redraw()  # the same settings again: the bands still hold

    # The callback threads and the worker thread.
    def _restart(self) -> None:
        enabled, n, spread = self.enabled.value, int(self.plants.value), self._spread_values()
        with self._lock:
            outcome, had_bands = self._nominal, self._published is not None
            self._published, self._settings = None, (enabled, n, spread)
        if outcome is not None:
            self._show_spread(outcome.config)
        if enabled and outcome is not None:
            self._runner.start(lambda stopped: self._run(outcome, n, spread, stopped))
        else:
            self._runner.cancel()
            self._status.content = self._status_html(
                "off" if not enabled else "waiting for the run"
            )
            self._table.content = ""
        if had_bands:
            self._redraw()

    # The runner's thread.
    def _run(
        self, outcome: RunOutcome, n: int, spread: dict[str, float], stopped: Callable[[], bool]
    ) -> None:
        config, chosen = outcome.config, tuple(outcome.results)  # the tab's set
        edges = nominal_edges(outcome.results)
        base = config.with_values(spread)
        plants = {
            name: monte_carlo_plants(base.with_values({"controller": name}), n, MONTE_CARLO_SEED)
            for name in chosen
        }
        # The laws a batch kernel runs go in blocks; a user law on another robot than the
        # PUMA560 (`runs_on_batch`) plant by plant on the scalar kernel, after them.
        batched = [name for name in chosen if batch_runner.runs_on_batch(plants[name][0])]
        size = block_size(n)
        # Every controller's first block, then the second...: the bands of all fill in.
        blocks = [
            plants[name][start : start + size] for start in range(0, n, size) for name in batched
        ]
        singles = [plants[name][i] for i in range(n) for name in chosen if name not in batched]
        extremes: dict[str, list[dict[str, np.ndarray]]] = {name: [] for name in chosen}
        rows: list[dict] = []
        bands = BandCache()
        next_draw = time.monotonic() + REDRAW_S
        stale = self._stale_check(config, stopped)

        def add(plant: SimulationConfig, reduced: dict[str, np.ndarray], row: dict) -> None:
            nonlocal next_draw
            extremes[plant.controller].append(reduced)
            rows.append(row)
            if time.monotonic() >= next_draw:
                self._publish(outcome, extremes, bands, rows, n, stale, kernels_text(blocks))
                next_draw = time.monotonic() + REDRAW_S

        def finished(index: int, runs: list[BatchRun]) -> None:
            for plant, run in zip(blocks[index], runs):
                add(plant, plant_extremes(run), plant_row(plant, run))

        def finished_single(index: int, result: SimulationResult) -> None:
            plant = singles[index]
            add(plant, result_extremes(result, edges), result_row(plant, result))

        self._status.content = self._status_html(
            f"0 of {n} plants per controller" + kernels_text(blocks)
        )
        if blocks:
            run_blocks(
                self._pool,
                self._turns,
                blocks,
                stopped=stale,
                bucket_edges=edges,
                on_block=finished,
                in_flight=self._turns.slots,
            )
        if singles and not stale():
            run_scalar(
                self._pool,
                self._turns,
                singles,
                stopped=stale,
                on_result=finished_single,
                in_flight=self._turns.slots,
            )
        self._publish(outcome, extremes, bands, rows, n, stale)

    def _publish(
        self,
        outcome: RunOutcome,
        extremes: dict[str, list[dict[str, np.ndarray]]],
        cache: BandCache,
        rows: list[dict],
        n: int,
        stale: Callable[[], bool],
        waiting: str = "",
    ) -> None:
        """Show the bands and the table of the plants finished so far; `waiting` (while
        some run) says what their blocks still wait for (`kernels_text`)."""
        if not rows or stale():
            return
        bands = cache.of(extremes, stale)
        if bands is None:
            return
        plants = {name: len(per_plant) for name, per_plant in extremes.items()}
        table = summary_table(pd.DataFrame(rows))
        with self._lock:
            if self._nominal is not outcome or stale():
                return
            self._published = BandSet(outcome.config, bands, plants)
        done = min(plants.values())
        state = "done" if done == n else "running"
        self._status.content = self._status_html(
            f"{state}: {done} of {n} plants per controller" + (waiting if done < n else "")
        )
        self._table.content = summary_html(table, len(rows), n * len(outcome.results))
        self._redraw()

    @staticmethod
    def _status_html(text: str) -> str:
        return line_html("robustness-status", text)


def kernels_text(blocks: Sequence[Sequence[SimulationConfig]]) -> str:
    """What the blocks wait for while their batch kernel is not loaded in this process:
    its compile (on the first Monte Carlo after an install: 20-45 s a built-in law's on the
    PUMA560, and of a user law or a new set of them; 30-45 s the n-joint kernel, once for
    every law and robot), else its load from numba's disk cache (~0.7 s)."""
    if blocks and blocks[0][0].robot != robots.DEFAULT:  # one robot, one n-joint kernel
        first = blocks[0][0]
        if batch_runner.kernel_loaded(first):
            return ""
        if batch_runner.kernel_cached(first):
            return " · loading the n-joint batch kernel"
        return " · compiling the n-joint batch kernel (once per install, every law, 30-45 s)"
    waiting = {
        block[0].controller: block[0]
        for block in blocks
        if not batch_runner.kernel_loaded(block[0])
    }
    cached = {name: batch_runner.kernel_cached(config) for name, config in waiting.items()}
    compiling = [CONTROLLER_NAMES[name] for name in waiting if not cached[name]]
    loading = [CONTROLLER_NAMES[name] for name in waiting if cached[name]]
    text = ""
    if compiling:
        each = " each" if len(compiling) > 1 else ""
        text += (
            f" · compiling the batch kernel of {', '.join(compiling)} (once per install "
            f"or law, 20-45 s{each})"
        )
    if loading:
        text += f" · loading the batch kernel of {', '.join(loading)}"
    return text
