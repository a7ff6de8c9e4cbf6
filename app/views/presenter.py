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
  `app.views.plots.chart_axes` when `View.presenter` is on; chart heights and legends are
  props of each chart handle.

At a 1280x720 window three joints' charts fill the plot panel (a robot with more joints
shows three at a time, `app.views.plots.joint_pages`, chosen with the "Charts of" buttons
beside the metrics), and the metrics table moves next to the status line at the top of
the main panel, so both are in view without scrolling; the arm in the middle gets what
is left, 380 px: enough for five arms
side by side (`app.views.scene` frames them for a view at least half as wide as high). That
table is the presenter's own: the worst joint's metrics by default, or one joint's, or
every joint's ("Metrics of"), under the controllers' short names, so that five
controllers' columns keep to the panel at 14 px (15 px for up to four). A chart's title
is kept to one line
(`app.views.plots.chart_title`), its legend names a band once (`app.panels.robustness`) and
each y axis carries two or three labelled ticks (`app.views.plots.presenter_y_ticks`), so no
view grows past the window. The Paper tab's text (class `paper-text`) is enlarged too.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Sequence

from app.runtime.viser_compat import element_id
from app.views.plots import PRESENTER_CHART_HEIGHTS, JointCharts, joint_pages, page_title
from app.views.summary import WORST_JOINT, joint_choices, metrics_html
from sims import SimulationResult

__all__ = ["PRESENTER_CHART_HEIGHTS", "PresenterMode", "checkbox_cells_css"]

NORMAL_MAIN_PANEL_WIDTH = 384  # px: viser's "large" control width, 24 em of 16 px
# px: 1280 - 480 - 420 leaves the 3D view 380 px (372 inside the panels' scrollbars),
# wider than half its height, as `app.views.scene` frames the side-by-side arms for
# (tests/test_app_fit.py checks both).
PRESENTER_PLOT_PANEL_WIDTH = 480
PRESENTER_MAIN_PANEL_WIDTH = 420  # px: one joint's metrics of five controllers at 14 px
# The charts' canvas heights: `app.views.plots.PRESENTER_CHART_HEIGHTS`.
PRESENTER_CSS = """<style id="presenter-style">
.uplot .u-title { font-size: 17px !important; padding: 2px 0 0 0 !important;
                  white-space: nowrap; overflow: hidden; text-overflow: ellipsis; }
.uplot .u-legend { font-size: 14px !important; margin: -0.4em 0 0 0 !important;
                   line-height: 1.25; }
.uplot .u-legend th, .uplot .u-legend td { padding: 0 2px !important; }
.metrics-block { font-size: 15px !important; }
#metrics-table td, #metrics-table th { padding: 0 3px !important; line-height: 1.25; }
#metrics-table td.number { white-space: nowrap; }
/* One joint's metrics of five controllers: 14 px, so that the fifth column keeps to the
   panel. */
.metrics-block:has(#metrics-table:not(.every-joint) th:nth-child(6)) { font-size: 14px !important; }
/* Every joint's metrics of four or five controllers: smaller, closer cells, so that the
   table keeps to the panel. */
.metrics-block:has(#metrics-table.every-joint th:nth-child(5)) { font-size: 13px !important; }
.metrics-block:has(#metrics-table.every-joint th:nth-child(6)) { font-size: 12px !important; }
#metrics-table.every-joint:has(th:nth-child(5)) :is(td, th) { padding: 0 2px !important; }
#metrics-table.every-joint:has(th:nth-child(6)) :is(td, th) { padding: 0 1px !important; }
#sim-status { font-size: 17px !important; }
.paper-text { font-size: 15px !important; }
</style>"""


# Of the view's checkboxes (log |e|, show ...): three to a line, not one each, which left
# five controllers' charts no room in 720 px. viser puts each widget's row (a Mantine
# Flex) in a plain <div>, a child of the panel's block; `app.runtime.viser_compat.element_id`
# names the input inside.
CHECKBOX_CELL_CSS = (
    'div:has(> .mantine-Flex-root [id="{id}"]) '
    "{{ display: inline-block !important; width: 33.3% !important; vertical-align: top; }}"
)


def checkbox_cells_css(checkboxes: Sequence) -> str:
    """The style that sets these checkboxes three to a line (see `CHECKBOX_CELL_CSS`)."""
    return "".join(CHECKBOX_CELL_CSS.format(id=element_id(box)) for box in checkboxes)


class PresenterMode:
    """The checkbox, and what it switches: fonts, chart heights, panel widths and where
    the metrics table is shown.

    Construct it in the main panel where the checkbox, the "Metrics of" switch and the
    presenter's metrics table go (under the status line). Every change happens under
    `lock` (the session's display lock).

    Args:
        gui: the client's GUI API, at the main panel's current position.
        charts: the plot panel's per-joint charts.
        plot_panel: the panel holding the charts (its width changes).
        plot_panel_width: that panel's width (px) when the mode is off.
        metrics: the metrics table of the plot panel (hidden while the mode is on).
        results: the runs shown (None before the first), for the presenter's table.
        checkboxes: the plot panel's view checkboxes, set three to a line.
        set_presenter: redraws the charts with `View.presenter` set to its argument.
        lock: the lock that guards the display handles.
    """

    def __init__(
        self,
        gui,
        *,
        charts: JointCharts,
        plot_panel,
        plot_panel_width: int,
        metrics,
        results: Callable[[], dict[str, SimulationResult] | None],
        checkboxes: Sequence = (),
        set_presenter: Callable[[bool], None],
        lock: threading.RLock,
    ):
        self._gui = gui
        self._charts = charts
        self._plot_panel = plot_panel
        self._plot_panel_width = plot_panel_width
        self._plot_metrics = metrics
        self._results = results
        self._set_presenter = set_presenter
        self._lock = lock
        self.checkbox = gui.add_checkbox(
            "Presenter mode",
            False,
            hint="For a projector: larger text in the plots, the metrics and the status; "
            "the metrics move up here, so at 1280x720 everything fits the window.",
        )
        self._style = gui.add_html(
            PRESENTER_CSS.replace("</style>", checkbox_cells_css(checkboxes) + "</style>"),
            visible=False,
        )
        self._pages = joint_pages(len(charts.handles))
        self.page = gui.add_button_group(
            "Charts of", tuple(map(page_title, self._pages)), visible=False
        )
        self._page = self._pages[0]
        self.page.on_click(lambda _: self.show_page(self.page.value))
        self.joints = gui.add_dropdown(
            "Metrics of",
            joint_choices(len(charts.handles)),
            initial_value=WORST_JOINT,
            visible=False,
            hint="The table below: the worst joint's metrics (each the largest of the "
            "joints'), one joint's, or every joint's (smaller type).",
        )
        self._metrics = gui.add_html("", visible=False)
        self.checkbox.on_update(lambda _: self.apply(self.checkbox.value))
        self.joints.on_update(lambda _: self.metrics_changed())

    @property
    def on(self) -> bool:
        return self._style.visible

    def apply(self, on: bool) -> None:
        """Switch the mode on or off (the checkbox's callback; tests call it too)."""
        with self._lock:
            if on == self.on:
                return
            self._style.visible = on
            self._charts.arrange(self._page if on else None)
            self._metrics.content = self._table() if on else ""
            self._metrics.visible = self.joints.visible = on
            self.page.visible = on and len(self._pages) > 1
            self._plot_metrics.visible = not on
            self._plot_panel.set_width(PRESENTER_PLOT_PANEL_WIDTH if on else self._plot_panel_width)
            self._gui.main_panel.set_width(
                PRESENTER_MAIN_PANEL_WIDTH if on else NORMAL_MAIN_PANEL_WIDTH
            )
            self._set_presenter(on)

    def show_page(self, title: str) -> None:
        """Show the charts of the joints `title` names ("Joints 4–6": a `page_title`)."""
        with self._lock:
            page = next(p for p in self._pages if page_title(p) == title)
            if page == self._page:
                return
            self._page = page
            if self.on:
                self._charts.arrange(page)

    def metrics_changed(self) -> None:
        """New results (maybe of a robot with another number of joints), or another
        "Metrics of": the presenter's table, its joint choices and the pages follow."""
        with self._lock:
            n = len(self._charts.handles)
            pages = joint_pages(n)
            if pages != self._pages:
                self._pages, self._page = pages, pages[0]
                self.page.options = tuple(map(page_title, pages))
                self.page.value = page_title(self._page)
                self.page.visible = self.on and len(pages) > 1
                if self.on:
                    self._charts.arrange(self._page)
            choices = joint_choices(n)
            if tuple(self.joints.options) != choices:
                self.joints.options = choices  # a joint the robot lacks: the worst joint
            if self.on:
                self._metrics.content = self._table()

    def _table(self) -> str:
        """The presenter's metrics table of the runs shown (the plot panel's text before
        the first)."""
        results = self._results()
        if not results:
            return self._plot_metrics.content
        return metrics_html(results, joints=self.joints.value, compact=True)
