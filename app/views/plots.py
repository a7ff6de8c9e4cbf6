"""Per-joint uPlot charts of the chosen controllers, decimated with a min/max envelope.

`envelope` is the one decimation: a pure numpy function of a sampled series and bucket
edges. Each bucket keeps its minimum and its maximum in the order they occur, so a
chattering torque still draws as a band of its true width instead of being aliased into
a thin line, and a smooth signal is drawn as itself.
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.views.envelope import bucket_times, envelope, time_edges, upper_envelope
from app.views.kept_runs import kept_form
from sims import CONTROLLERS, SimulationResult, robots
from sims.controllers import COLOURS, PROPOSED, TABLE
from sims.joints import JOINTS, MAX_JOINTS, SUBSCRIPTS
from sims.paper.claims import order_text, stated_error_orders

if TYPE_CHECKING:
    from app.views.overlay import Overlay

COLORS = COLOURS
EVERY_CONTROLLER: tuple[str, ...] = tuple(row.name for row in TABLE)  # TABLE's order
# Drawing order: every other law of the table first (the paper's baselines, then the
# rivals), the proposed law last (on top, and last in the legend); overlays of kept runs
# under the current ones.
DRAW_ORDER = (*(name for name in EVERY_CONTROLLER if name != PROPOSED), PROPOSED)
DESIRED_COLOR = "#222222"
# Overlays: dashed and dimmed, one dash pattern per overlay (the colour is the controller's).
OVERLAY_DASHES = ([8, 5], [2, 3], [12, 4, 2, 4], [5, 2], [1, 4])
REFERENCE_COLOR = "#495057"  # the paper's stated levels for several controllers
REFERENCE_STYLE = {"width": 1.0, "dash": [16, 3, 2, 3, 2, 3]}  # thin dash-dot-dot, unlike every run
CURSOR_COLOR = "#7048e8"
PRESENTER_AXIS_FONTS = {
    "font": "16px sans-serif",
    "labelFont": "bold 15px sans-serif",
    "labelSize": 24,
}
# A legend names each group of lines once (a controller's Monte Carlo band): uPlot gives
# a series' `class` to its legend row, and this style hides the rows of the group's other
# lines. The lines stay drawn.
UNLISTED = "legend-unlisted"
LEGEND_CSS = f"<style>.uplot .u-legend .{UNLISTED} {{ display: none !important; }}</style>"


def unlisted(series: dict) -> dict:
    """A series' options with its legend row hidden (see `UNLISTED`)."""
    return {**series, "class": UNLISTED}


def log_magnitude(values: np.ndarray) -> np.ndarray:
    """log10 |values|, NaN where the value is zero (uPlot's own log axis labels small
    numbers as "0", so the log view plots decades on a linear axis)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.log10(np.abs(values))
    out[~np.isfinite(out)] = np.nan
    return out


@dataclass(frozen=True)
class Quantity:
    """One kind of plot: what to read from a result and how to label it."""

    title: str
    symbol: str
    unit: str
    read: Callable[[SimulationResult], np.ndarray | None]
    figure: str
    with_desired: bool = False
    short_title: str = ""  # presenter mode, if the title is too long for one line


QUANTITIES: dict[str, Quantity] = {
    "Angle": Quantity("angle vs desired", "θ", "rad", lambda r: r.q, "Fig. 3/6", with_desired=True),
    "Error": Quantity("tracking error", "e", "rad", lambda r: r.tracking_error, "Fig. 4/7"),
    "Torque": Quantity("torque", "τ", "N m", lambda r: r.torque, "Fig. 5/8"),
    "Sliding s": Quantity("sliding variable", "s", "", lambda r: r.sliding_variable, "Fig. 9/10"),
    "Gain Ψ̂": Quantity(
        "adaptive gain of the proposed law",
        "Ψ̂",
        "rad/s²",
        lambda r: r.adaptive_gain,
        "Fig. 11/12",
        short_title="ANTSMC adaptive gain",
    ),
}


@dataclass(frozen=True)
class View:
    """What the plot panel shows: the runs of `controllers` (the tab's chosen set, the
    ones it runs), of those the `visible` ones."""

    quantity: str = "Angle"
    log_error: bool = False
    visible: tuple[str, ...] = EVERY_CONTROLLER
    controllers: tuple[str, ...] = CONTROLLERS
    time_range: tuple[float, float] | None = None  # s; None: the whole run
    presenter: bool = False  # axis fonts for a projector (see app.views.presenter)


# Decimated series by result: every new tab shows the same first runs (shared through the
# result cache), and switching views back and forth redraws the same series. An entry
# goes when its result is collected.
_DECIMATED: dict[int, dict[tuple, np.ndarray]] = {}


def _remembered(
    result: SimulationResult, key: tuple, compute: Callable[[], np.ndarray]
) -> np.ndarray:
    table = _DECIMATED.get(id(result))
    if table is None:
        table = _DECIMATED[id(result)] = {}
        weakref.finalize(result, _DECIMATED.pop, id(result), None)
    value = table.get(key)
    if value is None:
        value = table[key] = compute()
    return value


def chart_data(
    results: dict[str, SimulationResult],
    overlays: Sequence[Overlay],
    view: View,
    joint: int,
) -> tuple[tuple[np.ndarray, ...], tuple[dict, ...]]:
    """The uPlot data arrays and series of one joint's chart; each overlay's runs are
    drawn dashed before the current ones, labelled "<overlay label> · ANTSMC" etc.

    Returns:
        (x, series values...) and the matching uPlot series options, the x series first.
    """
    quantity = QUANTITIES[view.quantity]
    log = view.quantity == "Error" and view.log_error
    longest = max(results.values(), key=lambda r: len(r.time))
    edges = time_edges(longest.config.duration, len(longest.time))

    buckets = (longest.config.duration, len(longest.time))

    def decimated(result: SimulationResult, what: str, values: np.ndarray) -> np.ndarray:
        def compute() -> np.ndarray:
            column = values[:, joint]
            if log:
                return log_magnitude(upper_envelope(result.time, np.abs(column), edges))
            kept = kept_form(result, buckets)  # the same envelope, on the same buckets
            if kept is not None:
                return (kept.q_des if what == "desired" else quantity.read(kept))[:, joint]
            return envelope(result.time, column, edges)

        return _remembered(result, (what, joint, log, len(edges), edges[-1]), compute)

    data = [bucket_times(edges)]
    series: list[dict] = [{"label": "t (s)"}]
    if quantity.with_desired:
        data.append(decimated(longest, "desired", longest.q_des))
        series.append(
            {
                "label": "desired",
                "stroke": DESIRED_COLOR,
                "width": 1.5,
                "dash": [3, 3],
                "spanGaps": True,
                "points": {"show": False},
            }
        )
    runs = [
        (
            o.results,
            o.label,
            {"dash": OVERLAY_DASHES[i % len(OVERLAY_DASHES)], "width": 1.2, "alpha": 0.6},
        )
        for i, o in enumerate(overlays)
    ]
    for runs_of, overlay, style in [*runs, (results, "", {"width": 1.2})]:
        for name in DRAW_ORDER:
            result = runs_of.get(name)
            if name not in view.visible or name not in view.controllers or result is None:
                continue
            values = quantity.read(result)
            if values is None:
                continue
            data.append(decimated(result, view.quantity, values))
            series.append(
                {
                    "label": f"{overlay} · {name.upper()}" if overlay else name.upper(),
                    "stroke": COLORS[name],
                    "spanGaps": True,
                    "points": {"show": False},
                    **style,
                }
            )
    if log and longest.config.robot == robots.DEFAULT:  # the paper's orders are its PUMA560's
        data, series = _with_references(data, series, longest.config.case, view)
    return tuple(data), tuple(series)


def _with_references(
    data: list[np.ndarray], series: list[dict], case: str, view: View
) -> tuple[list[np.ndarray], list[dict]]:
    """The log-error chart with the paper's stated error orders of `case` (sims.paper.claims) as
    thin dash-dot-dot lines at log10 = k, put first so the runs draw over them (in
    presenter mode without the unit: the title has it, and the legend needs the room)."""
    levels, styles = [], []
    unit = "" if view.presenter else " rad"
    for names, k in stated_error_orders(case):
        if not set(names) & set(view.visible) & set(view.controllers):
            continue
        who = ", ".join(name.upper() for name in names)
        levels.append(np.full(len(data[0]), float(k)))
        styles.append(
            {
                "label": f"paper: {who} ~{order_text(k)}{unit}",
                "stroke": COLORS[names[0]] if len(names) == 1 else REFERENCE_COLOR,
                "points": {"show": False},
                **REFERENCE_STYLE,
            }
        )
    return data[:1] + levels + data[1:], series[:1] + styles + series[1:]


PRESENTER_Y_TICKS = 3  # at most, on a presenter chart's 54 px of y axis at 16 px type
Y_PAD = 0.05  # of the values' span, above and below them, on a presenter chart


@dataclass(frozen=True)
class YTicks:
    """A y axis of round ticks chosen here (presenter mode: uPlot's own often labels a
    short chart's axis once): the scale's range, the tick values and their labels."""

    range: tuple[float, float]
    values: tuple[float, ...]
    labels: tuple[str, ...]


def presenter_y_ticks(series: Sequence[np.ndarray]) -> YTicks | None:
    """Two or three round ticks (1, 2 or 5 times a power of ten, or twice that) inside
    the span of the values, padded by `Y_PAD`; None when no value is finite."""
    finite = [v[np.isfinite(v)] for v in map(np.asarray, series)]
    values = np.concatenate([v for v in finite if v.size] or [np.empty(0)])
    if not values.size:
        return None
    low, high = float(values.min()), float(values.max())
    if high - low <= 1e-12 * max(abs(low), abs(high), 1e-300):
        half = abs(high) * 0.1 or 1.0
        low, high = low - half, high + half
    pad = Y_PAD * (high - low)
    low, high = low - pad, high + pad
    exponent = math.floor(math.log10(high - low))
    for step in (m * 10.0**e for e in range(exponent, exponent - 3, -1) for m in (5, 2, 1)):
        first, last = math.ceil(low / step), math.floor(high / step)
        if last - first + 1 >= 2:
            break
    ticks = [k * step for k in range(first, last + 1)]
    if len(ticks) > PRESENTER_Y_TICKS:  # four or five: every other, twice the step
        ticks = [k * step for k in range(first, last + 1) if k % 2 == 0]
        step *= 2
    return YTicks((low, high), tuple(ticks), tuple(_tick_label(t, step) for t in ticks))


def _tick_label(value: float, step: float) -> str:
    """A tick's label with the digits its step needs: "0.25", "-5", "2e-5"."""
    if value == 0:
        return "0"
    if 1e-3 <= step < 1e5:
        digits = max(0, -math.floor(math.log10(step) + 1e-9))
        return f"{value:.{digits}f}"
    digits = max(0, math.floor(math.log10(abs(value))) - math.floor(math.log10(step) + 1e-9))
    mantissa, exponent = f"{value:.{digits}e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def chart_options(
    view: View,
    joint: int,
    cursor_time: float | None,
    duration: float,
    data: Sequence[np.ndarray],
    *,
    time_label: bool = False,
) -> dict[str, object]:
    """A chart's title, scales and axes for its data (x first, then every series): in
    presenter mode its y axis carries `presenter_y_ticks` of the data; `time_label`: the
    lowest chart, whose x axis is labelled."""
    ticks = presenter_y_ticks(data[1:]) if view.presenter else None
    return {
        "title": chart_title(view, joint),
        "scales": chart_scales(duration, view.time_range, None if ticks is None else ticks.range),
        "axes": chart_axes(view, joint, cursor_time, ticks, time_label=time_label),
    }


def chart_axes(
    view: View,
    joint: int,
    cursor_time: float | None,
    y_ticks: YTicks | None = None,
    *,
    time_label: bool = False,
) -> tuple[dict, ...]:
    """x axis (labelled "t (s)" when `time_label`: the lowest chart), y axis with the unit
    (and with `y_ticks` when given), and a third axis whose only grid line is the playback
    cursor (None: no cursor). Axes are options: changing them makes the browser rebuild the
    chart, so the cursor is only placed while the playback is paused."""
    quantity = QUANTITIES[view.quantity]
    log = view.quantity == "Error" and view.log_error
    unit = f" ({quantity.unit})" if quantity.unit else ""
    symbol = f"log₁₀|e{SUBSCRIPTS[joint]}|" if log else quantity.symbol + SUBSCRIPTS[joint]
    # A presenter chart is too short for a rotated label with its unit: the title has it.
    y_label = symbol if view.presenter else symbol + unit
    ticks = (
        {} if y_ticks is None else {"splits": list(y_ticks.values), "values": list(y_ticks.labels)}
    )
    # uPlot draws axis text on its canvas: page CSS cannot enlarge it, these options do.
    fonts = PRESENTER_AXIS_FONTS if view.presenter else {}
    if view.presenter:
        x_size, y_size = 32, 84
    else:
        x_size, y_size = (36 if time_label else 28), 64
    return (
        {"label": "t (s)" if time_label else None, "size": x_size, **fonts},
        {"label": y_label, "size": y_size, **fonts, **ticks},
        cursor_axis(cursor_time),
    )


def cursor_axis(cursor_time: float | None) -> dict:
    """The axis whose only grid line is the playback cursor (None: no line)."""
    return {
        "scale": "x",
        "side": 0,
        "splits": [] if cursor_time is None else [cursor_time],
        "size": 2,
        "ticks": {"show": False},
        "stroke": "rgba(0,0,0,0)",
        "grid": {"show": True, "stroke": CURSOR_COLOR, "width": 1.5},
    }


def chart_scales(
    duration: float,
    time_range: tuple[float, float] | None = None,
    y_range: tuple[float, float] | None = None,
) -> dict:
    """A fixed x range, the whole run or the part of `time_range` inside it: viser then
    keeps a user's zoom across data updates (with an automatic x range it re-derives the
    zoom from stale bounds and can show [0, 1]). The y range is uPlot's own, or
    `y_range` (that of `presenter_y_ticks`)."""
    start, end = 0.0, duration
    if time_range is not None and time_range[0] < duration:
        start, end = time_range[0], min(time_range[1], duration)
    y = {"auto": True} if y_range is None else {"auto": False, "range": list(y_range)}
    return {"x": {"time": False, "range": [start, end]}, "y": y}


def chart_title(view: View, joint: int) -> str:
    quantity = QUANTITIES[view.quantity]
    what = (
        "log₁₀ |tracking error|, bucket max"
        if (view.quantity == "Error" and view.log_error)
        else quantity.title
    )
    if view.presenter:  # a title of one line at the presenter's font (app.views.presenter)
        what = (
            "log₁₀ |error|, bucket max"
            if what.startswith("log")
            else (quantity.short_title or what)
        )
    if view.presenter and quantity.unit:  # its y label has no room for the unit
        what += f", {quantity.unit}"
    span = "" if view.time_range is None else (f", {view.time_range[0]:g}–{view.time_range[1]:g} s")
    return f"Joint {joint + 1}: {what} ({quantity.figure}){span}"


def _duration(results: dict[str, SimulationResult]) -> float:
    return max(r.config.duration for r in results.values())


NORMAL_CHART_HEIGHT = 175  # px: a chart's canvas when the robot has at most three joints
MANY_JOINTS_CHART_HEIGHT = 120  # px: each of more joints' charts (the panel scrolls)
# Presenter mode at 1280x720 shows at most three joints' charts at once (the others are a
# click away, `joint_pages`): their canvas heights fit the window with a legend of four
# lines, shown once under the first chart; the lowest holds the time axis label.
PRESENTER_CHART_HEIGHTS = (96, 96, 120)  # three joints: the PUMA560's
PRESENTER_PAGE_HEIGHTS = {1: (320,), 2: (172, 196), 3: PRESENTER_CHART_HEIGHTS}
PAGE_JOINTS = 3  # the most joints' charts presenter mode shows at once


def joint_pages(n: int) -> tuple[range, ...]:
    """The joints (from 0) presenter mode shows together: all of up to three, else the
    fewest groups of at most three, as even as can be (6: 1-3, 4-6; 7: 1-3, 4-5, 6-7)."""
    count = -(-n // PAGE_JOINTS)
    sizes = [n // count + (1 if k < n % count else 0) for k in range(count)]
    starts = np.cumsum([0, *sizes])
    return tuple(range(int(a), int(b)) for a, b in zip(starts[:-1], starts[1:]))


def page_title(joints: range) -> str:
    """ "Joints 1-3", "Joint 7"."""
    first, last = joints.start + 1, joints.stop
    return f"Joint {first}" if first == last else f"Joints {first}–{last}"


class JointCharts:
    """The per-joint charts of the plot panel: one per joint of the robot of the runs
    shown (2 to 7; they are added and removed as the robot changes), all shown or, in
    presenter mode, one page of `joint_pages` at a time (`arrange`).

    Not thread-safe: the session calls it under its display lock only.

    Args:
        gui: the tab's GUI API, at the panel where the charts go.
        height: a chart's canvas height (px) for up to three joints.
        container: where charts added later go (the panel they are built in; None: the
            GUI's current container).
    """

    def __init__(self, gui, *, height: int = NORMAL_CHART_HEIGHT, container=None):
        self._gui, self._container, self._height = gui, container, height
        self.handles = [self._add_chart(joint) for joint in range(len(JOINTS))]
        self._orders = [handle.order for handle in self.handles]
        self._legend_style = gui.add_html(LEGEND_CSS)
        self._view: View | None = None
        self._cursor_time: float | None = None
        self._presenter_page: range | None = None  # presenter mode's joints; None: off

    def _add_chart(self, joint: int, order: float | None = None):
        blank = (np.array([0.0, 1.0]), np.array([np.nan, np.nan]))
        return self._gui.add_uplot(
            data=blank,
            series=({"label": "t (s)"}, {"label": "waiting for the first run"}),
            title=f"Joint {joint + 1}",
            scales={"x": {"time": False}},
            cursor={"sync": {"key": "joints"}},
            height=self.normal_height(max(joint + 1, len(JOINTS))),
            padding=(10, 24, 0, 0),
            order=order,
        )

    def normal_height(self, joints: int | None = None) -> int:
        """A chart's canvas height (px) outside presenter mode for `joints` charts (default:
        those there are)."""
        count = len(self.handles) if joints is None else joints
        return self._height if count <= len(JOINTS) else min(self._height, MANY_JOINTS_CHART_HEIGHT)

    @property
    def shown(self) -> range:
        """The joints whose charts are shown."""
        return self._presenter_page or range(len(self.handles))

    def set_joints(self, n: int) -> bool:
        """One chart per joint of an n-joint robot (charts added after the last, or
        removed); True if their number changed (then `arrange` them again)."""
        if n == len(self.handles):
            return False
        while len(self.handles) > n:
            self.handles.pop().remove()
        while len(self.handles) < n:
            joint = len(self.handles)
            order = (
                self._orders[joint]
                if joint < len(self._orders)
                else self._orders[-1] + (joint - len(self._orders) + 1) / MAX_JOINTS
            )
            if self._container is None:
                self.handles.append(self._add_chart(joint, order))
            else:
                with self._container:
                    self.handles.append(self._add_chart(joint, order))
        self.arrange(None if self._presenter_page is None else joint_pages(n)[0])
        return True

    def arrange(self, presenter_page: range | None) -> None:
        """Show every chart at its normal height (None), or, for presenter mode, the
        charts of `presenter_page` only, at `PRESENTER_PAGE_HEIGHTS`, the legend once
        under the first (without the cursor's values: one line of series names)."""
        self._presenter_page = presenter_page
        heights = PRESENTER_PAGE_HEIGHTS[len(presenter_page)] if presenter_page is not None else ()
        for joint, handle in enumerate(self.handles):
            shown = presenter_page is None or joint in presenter_page
            if presenter_page is None:
                height, legend = self.normal_height(), None
            elif shown:
                height = heights[joint - presenter_page.start]
                legend = {"show": joint == presenter_page.start, "live": False}
            else:
                height, legend = handle.height, handle.legend
            # Each a prop of its own: sent only when it changes (the chart is rebuilt).
            for name, value in (("visible", shown), ("height", height), ("legend", legend)):
                if getattr(handle, name) != value:
                    setattr(handle, name, value)
        if self._view is not None:
            self._redraw_axes()

    def _redraw_axes(self) -> None:
        """The x axis label on the lowest chart shown (after a page change)."""
        lowest = self.shown[-1]
        for joint, handle in enumerate(self.handles):
            if handle.axes is None:  # not drawn yet: `show` gives it its axes
                continue
            if (handle.axes[0].get("label") is not None) != (joint == lowest):
                axes = chart_axes(self._view, joint, self._cursor_time, time_label=joint == lowest)
                handle.axes = (axes[0], *handle.axes[1:])

    def chart(
        self,
        results: dict[str, SimulationResult],
        overlays: Sequence[Overlay],
        view: View,
        joint: int,
    ) -> tuple[tuple[np.ndarray, ...], tuple[dict, ...], tuple[dict, ...] | None]:
        """One joint's chart: its data, series and uPlot `bands` (None here)."""
        data, series = chart_data(results, overlays, view, joint)
        return data, series, None

    def show(
        self,
        results: dict[str, SimulationResult],
        overlays: Sequence[Overlay],
        view: View,
        cursor_time: float | None,
    ) -> None:
        """Redraw every chart for these results, the overlays (kept runs drawn dashed)
        and this view (cursor: see chart_axes). The results' robot must have as many
        joints as there are charts (`set_joints`)."""
        self._view, self._cursor_time = view, cursor_time
        lowest = self.shown[-1]
        duration = _duration(results)
        for joint, handle in enumerate(self.handles):
            data, series, bands = self.chart(results, overlays, view, joint)
            options = chart_options(
                view, joint, cursor_time, duration, data, time_label=joint == lowest
            )
            # Options are sent only when they change: a new option object makes the
            # browser rebuild the chart, new data only redraws it.
            for name, value in (*options.items(), ("series", series), ("bands", bands)):
                if getattr(handle, name) != value:
                    setattr(handle, name, value)
            handle.data = data

    def move_cursor(self, cursor_time: float | None) -> None:
        """Move the playback cursor line, or remove it (None): an axes update, not the
        data; the browser rebuilds the chart for it, so never call it per frame."""
        if self._view is None or cursor_time == self._cursor_time:
            return
        self._cursor_time = cursor_time
        for handle in self.handles:
            handle.axes = (*handle.axes[:2], cursor_axis(cursor_time))
