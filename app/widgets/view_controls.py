"""The view wiring of one tab: the Plots tab's view widgets (which quantity, log |e|, which
controllers), the charts and the metrics table they show, and the arm's traces.

Threads: any thread may change what is displayed, under `lock` (the session's display
lock), which guards `results`, `view`, `closed`, `arm_controller` and the handles drawn
here. The charts get new options (which makes the browser rebuild them and drop a zoom)
only when the view or the results change; the time cursor is drawn on them only while
paused.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

import sims
from app.panels.history_panel import HistoryPanel
from app.panels.robustness import BandedCharts
from app.sharing.page_link import PageLink
from app.views.plots import COLORS, EVERY_CONTROLLER, QUANTITIES, View
from app.views.scene import ArmScene, Playback
from app.views.summary import metrics_html
from sims import CONTROLLER_NAMES
from sims.controllers import PROPOSED

# After new charts are sent the arm holds still this long, so the browser draws them
# before its next 3D frame (in software WebGL a frame takes a large part of a second).
CHART_QUIET_S = 0.5

UserCallback = Callable[[Callable[[], None]], Callable[[object], None]]


class ViewControls:
    """The view widgets and what they draw.

    Build it where the Plots tab's widgets go, then `attach` the parts built after it.

    Args:
        gui: the tab's GUI API, at the Plots tab.
        client: the tab's viser client (its `atomic` batches a redraw).
        lock: the session's display lock.
        user: wraps a widget callback so it counts as somebody using the tab.
        tab: the Plots tab (charts added when a robot has more joints go there).
    """

    def __init__(self, gui, client, lock: threading.RLock, *, user: UserCallback, tab=None):
        self.lock = lock
        self._client = client
        self.results: dict[str, sims.SimulationResult] | None = None
        self.view = View()
        self.closed = False  # the tab is gone: nothing more is drawn
        self.arm_controller = "antsmc"  # whose run the arm follows
        self._quiet_until = 0.0  # monotonic time until which the arm holds still
        self._playback: Playback | None = None
        self._scene: ArmScene | None = None
        self._history: HistoryPanel | None = None
        self._link: PageLink | None = None
        self.quantity = gui.add_button_group("Plot", tuple(QUANTITIES))
        self.quantity.on_click(user(lambda: self.set_view(quantity=self.quantity.value)))
        self.log_box = gui.add_checkbox(
            "log |e|",
            False,
            hint="Error plot: log-magnitude (upper envelope), errors span 1e-6 to 1e-1 rad.",
        )
        self.log_box.on_update(user(lambda: self.set_view(log_error=self.log_box.value)))
        self.visible = {}
        for name in EVERY_CONTROLLER:  # a box per controller of the set (the others hidden)
            box = gui.add_checkbox(
                f"show {name.upper()}",
                True,
                hint=f"{CONTROLLER_NAMES[name]}, drawn in {COLORS[name]}",
                visible=name in self.view.controllers,
            )
            box.on_update(
                user(
                    lambda: self.set_view(
                        visible=tuple(n for n in EVERY_CONTROLLER if self.visible[n].value)
                    )
                )
            )
            self.visible[name] = box
        self.charts = BandedCharts(gui, container=tab)
        self.metrics = gui.add_html("<div>Metrics appear after the first run.</div>")

    def attach(
        self, *, playback: Playback, scene: ArmScene, history: HistoryPanel, link: PageLink
    ) -> None:
        """The parts built after the Plots tab: the playback (its cursor), the scene (the
        traces), the run history (the overlays) and the page link (it carries the view)."""
        self._playback, self._scene, self._history, self._link = playback, scene, history, link

    @property
    def settling(self) -> bool:
        """New charts were sent a moment ago: the browser is still drawing them."""
        return time.monotonic() < self._quiet_until

    def set_view(self, **changes) -> None:
        """Change the view (`app.views.plots.View` fields as keywords; none: redraw)."""
        with self.lock:
            old, self.view = self.view.controllers, View(**{**self.view.__dict__, **changes})
            if self.view.controllers != old:
                self._controllers_changed()
            self.draw_charts()
            self._link.show_view(self.view)

    def open_view(self, changes: dict[str, object], presenter_box) -> None:
        """The view a link asks for, in the widgets too (`presenter_box`: the presenter
        mode's checkbox)."""
        if "quantity" in changes:
            self.quantity.value = changes["quantity"]
        if "log_error" in changes:
            self.log_box.value = changes["log_error"]
        if "presenter" in changes:
            presenter_box.value = changes["presenter"]
        if changes:
            self.set_view(**changes)

    def show_results(self, results: dict[str, sims.SimulationResult]) -> None:
        """Under `lock`: new results, in the charts (one per joint of their robot) and the
        metrics table."""
        self.results = results
        self.charts.set_joints(next(iter(results.values())).config.dof)
        self.draw_charts()
        self.metrics.content = metrics_html(results)

    def show_overlays(self) -> None:
        """The history's overlays changed: redraw the charts and the comparison table."""
        with self.lock:
            self.draw_charts()
            self._history.refresh_table(self.results)

    def _controllers_changed(self) -> None:
        """Under `lock`: the set's show boxes, and an arm that follows one of the set."""
        for name, box in self.visible.items():
            box.visible = name in self.view.controllers
        if self.arm_controller not in self.view.controllers:
            chosen = self.view.controllers
            self.arm_controller = PROPOSED if PROPOSED in chosen else chosen[0]

    def select_arm(self, title: str) -> None:
        """The arm follows the controller called `title` (`sims.CONTROLLER_NAMES`)."""
        with self.lock:
            self.arm_controller = next(n for n in EVERY_CONTROLLER if CONTROLLER_NAMES[n] == title)
            self.draw_traces()

    def draw_charts(self) -> None:
        """Under `lock`: the charts of the results, the overlays and the view."""
        if self.results is not None:
            cursor = None if self._playback.playing else self._playback.time
            with self._client.atomic():
                self.charts.show(
                    self.results, self._history.overlays(self.results), self.view, cursor
                )
            self._quiet_until = time.monotonic() + CHART_QUIET_S

    def draw_traces(self) -> None:
        """Under `lock`: the arm follows its controller's run and draws its traces."""
        if self.results is not None:
            name = self.arm_controller
            if name not in self.results:  # a run of the set before this one
                name = PROPOSED if PROPOSED in self.results else next(iter(self.results))
            self._scene.set_robot(self.results[name].config.robot_model)
            self._scene.follow(self.results[name], runs=self.results)
            self._scene.set_traces(self.results[name], COLORS[name])
