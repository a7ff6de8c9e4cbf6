"""Presenter mode: the dashboard for a projector, one checkbox per tab.

What viser 1.1.1 offers, and what this uses of it:
- `gui.configure_theme` has no font size, only `control_width` ("small", "medium",
  "large" = 16, 20, 24 em); a panel's width is `set_width(px)`, also for the main panel.
- `add_html` puts its content into the page with `innerHTML`: a `<style>` element in it
  styles the whole tab, and hiding the element (`visible = False`) removes it. The
  chart titles and legends (`.u-title`, `.u-legend`), the metrics table and the status
  line are page text, so that CSS enlarges them.
- uPlot draws axis values and labels on its canvas: CSS cannot reach them. Their fonts
  and the room they get are axis options (`font`, `labelFont`, `size`), set by
  `app.plots.chart_axes` when `View.presenter` is on; chart heights and legends are
  props of each chart handle.

At a 1280x720 window the three joints' charts fill the plot panel, and the metrics
table moves next to the status line at the top of the main panel (a copy of the table
shown while the mode is on), so both are in view without scrolling; the arm in the
middle gets what is left, 320 px: enough for the three arms side by side. A chart's
title is kept to one line (`app.plots.chart_title`) and its legend names an overlay once
(`app.plots.chart_data`), so no view grows past the window. The Paper tab's text
(class `paper-text`) is enlarged too.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from .plots import JointCharts

NORMAL_MAIN_PANEL_WIDTH = 384  # px: viser's "large" control width, 24 em of 16 px
# px: 1280 - 520 - 440 leaves the 3D view 320 px, room for the three side-by-side arms
# and their labels in `app.scene`'s camera framing (tests/test_app_fit.py checks both).
PRESENTER_PLOT_PANEL_WIDTH = 520
PRESENTER_MAIN_PANEL_WIDTH = 440  # px: the metrics table at 15 px, row names on one line
# Canvas heights (px) of joints 1-3 that fit a 720 px window with a legend of four lines
# (the log-error view with its reference levels, an overlay and bands): it is shown once,
# under the first chart (the series are the same), the third chart holds the time axis
# label, and the y axes are labelled without their unit (the titles carry it).
PRESENTER_CHART_HEIGHTS = (96, 96, 120)
PRESENTER_CSS = """<style id="presenter-style">
.uplot .u-title { font-size: 17px !important; padding: 2px 0 0 0 !important;
                  white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
.uplot .u-legend { font-size: 14px !important; margin: -0.4em 0 0 0 !important;
                   line-height: 1.25; }
.uplot .u-legend th, .uplot .u-legend td { padding: 0 2px !important; }
.metrics-block { font-size: 15px !important; }
#metrics-table td, #metrics-table th { padding: 0 5px !important; line-height: 1.25; }
#metrics-table td:first-child, #metrics-table td.number { white-space: nowrap; }
/* Four or five controllers: smaller, closer cells, so that the table keeps to the panel. */
.metrics-block:has(#metrics-table th:nth-child(5)) { font-size: 13px !important; }
.metrics-block:has(#metrics-table th:nth-child(6)) { font-size: 11.5px !important; }
#metrics-table:has(th:nth-child(5)) :is(td, th) { padding: 0 2px !important; }
#metrics-table:has(th:nth-child(6)) :is(td, th) { padding: 0 1px !important; }
#sim-status { font-size: 17px !important; }
.paper-text { font-size: 15px !important; }
</style>"""


class PresenterMode:
    """The checkbox, and what it switches: fonts, chart heights, panel widths and where
    the metrics table is shown.

    Construct it in the main panel where the checkbox and the metrics copy go (under
    the status line). Every change happens under `lock` (the session's display lock).

    Args:
        gui: the client's GUI API, at the main panel's current position.
        charts: the plot panel's per-joint charts.
        plot_panel: the panel holding the charts (its width changes).
        plot_panel_width: that panel's width (px) when the mode is off.
        metrics: the metrics table of the plot panel (hidden while the mode is on).
        set_presenter: redraws the charts with `View.presenter` set to its argument.
        lock: the lock that guards the display handles.
    """

    def __init__(self, gui, *, charts: JointCharts, plot_panel, plot_panel_width: int,
                 metrics, set_presenter: Callable[[bool], None], lock: threading.RLock):
        self._gui = gui
        self._charts = charts
        self._normal_heights = tuple(handle.height for handle in charts.handles)
        self._plot_panel = plot_panel
        self._plot_panel_width = plot_panel_width
        self._plot_metrics = metrics
        self._set_presenter = set_presenter
        self._lock = lock
        self.checkbox = gui.add_checkbox(
            "Presenter mode", False,
            hint="For a projector: larger text in the plots, the metrics and the status; "
                 "the metrics move up here, so at 1280x720 everything fits the window.")
        self._style = gui.add_html(PRESENTER_CSS, visible=False)
        self._metrics = gui.add_html("", visible=False)
        self.checkbox.on_update(lambda _: self.apply(self.checkbox.value))

    @property
    def on(self) -> bool:
        return self._style.visible

    def apply(self, on: bool) -> None:
        """Switch the mode on or off (the checkbox's callback; tests call it too)."""
        with self._lock:
            if on == self.on:
                return
            self._style.visible = on
            heights = PRESENTER_CHART_HEIGHTS if on else self._normal_heights
            for joint, (handle, height) in enumerate(zip(self._charts.handles, heights,
                                                         strict=True)):
                handle.height = height
                # Once, without the cursor's values: one line of series names.
                handle.legend = {"show": joint == 0, "live": False} if on else None
            self._metrics.content = self._plot_metrics.content if on else ""
            self._metrics.visible = on
            self._plot_metrics.visible = not on
            self._plot_panel.set_width(PRESENTER_PLOT_PANEL_WIDTH if on
                                       else self._plot_panel_width)
            self._gui.main_panel.set_width(PRESENTER_MAIN_PANEL_WIDTH if on
                                           else NORMAL_MAIN_PANEL_WIDTH)
            self._set_presenter(on)

    def metrics_changed(self) -> None:
        """The plot panel's metrics table has new content: the copy follows it."""
        with self._lock:
            if self.on:
                self._metrics.content = self._plot_metrics.content
