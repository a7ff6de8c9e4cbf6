"""One browser tab: its widgets, its settings, its results and its worker.

The parts: the view wiring (`app.widgets.view_controls`: the Plots tab's view widgets, charts,
metrics and the arm's traces), the playback wiring (`app.widgets.playback_controls`), the panels
of the plot panel (`app.runtime.panel`), the run history (`app.panels.history_panel`), the arm's own
controls (`app.views.teach`), the presenter mode, the presets and files folder
(`app.widgets.presets_and_files`), the page link and the parameter widgets. The session holds
the settings in force and hands runs and results between the parts.

Threads and what they may touch:
- viser's callback threads run the widget callbacks. They read widgets, validate, and
  hand configs to the worker (under `_config_lock`, which guards `config`), and change
  what is displayed (under `display_lock`). They never run a simulation.
- The worker thread (see `app.runtime.worker`) delivers progress and results through
  `_on_progress`, `_on_result` and `_on_error`: the one place where the tab's own runs
  reach the GUI; it hands each result to the panels (`panels`, see `app.runtime.panel`).
- Each background panel's `JobRunner` thread (Paper, Robustness, Tuning) writes that
  panel's own widgets (its status, cards, table, chart) and draws the charts only
  through `ViewControls.set_view`, under `display_lock`.
- The dashboard's clock thread (see `app.views.clock`) calls `PlaybackControls.render` to pose
  the arm (and, paused, to place the plot cursors) and `PlaybackControls.on_idle`, under
  `display_lock`, and runs `_revert_invalid`.
`display_lock` guards what is displayed (`ViewControls`: the results, the view and the
display handles: charts, metrics, scene); the status line and progress bar are written
by the worker thread only. The run history (`app.panels.history`) guards its runs with its own
lock. Lock order: `_config_lock` before `display_lock` before the history's lock.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Executor

import sims
from app.panels.history import MAX_BYTES, RunHistory
from app.panels.history_panel import HistoryPanel
from app.panels.paper import PaperPanel
from app.panels.robustness import RobustnessPanel
from app.panels.tuning import TuningPanel
from app.runtime import limits
from app.runtime.fair_share import Turns
from app.runtime.panel import Panel, PanelContext, QuietWrites
from app.runtime.result_cache import ResultCache
from app.runtime.worker import RunOutcome, SimulationWorker
from app.sharing import links
from app.sharing.page_link import PageLink, widget_decimals
from app.views.clock import Clock
from app.views.plots import View
from app.views.presenter import PresenterMode
from app.views.scene import ArmScene
from app.views.summary import done_text, running_text, status_html
from app.views.teach import ArmViewControls
from app.widgets import typed_input
from app.widgets.controller_set import ControllerSet
from app.widgets.controls import ParameterControls, robot_field
from app.widgets.playback_controls import PlaybackControls
from app.widgets.presets_and_files import PresetsAndFiles, Shown
from app.widgets.view_controls import ViewControls
from sims import ConfigError, SimulationConfig
from sims.warm_up import FIRST_START_TEXT

log = logging.getLogger(__name__)

DEFAULT_PRESET = "paper_case_1"
PLOT_PANEL_WIDTH = 620
# An invalid value is left alone this long before it is refused and the widget reverts:
# a slider dragged across values the other settings forbid is only passing them. (Typed
# values arrive whole, see `app.widgets.typed_input`.)
INVALID_GRACE_S = 1.0


class Session:
    """Everything one client sees and does.

    Args:
        client: the viser client handle of the tab.
        pool: the executor shared by all sessions' interactive runs.
        background_pool: the executor for the panels' background work (Monte Carlo,
            tuning): its own threads, so interactive runs never queue behind it
            (default: `pool`).
        autoplay: start the playback when the first results arrive.
        kernel_ready: says whether the simulation kernel is loaded (it is compiled on
            the very first start: `sims.warm_up.FIRST_START_TEXT` says so); None: it is.
        turns, cache, clock: the CPU turns, result cache and clock shared by all tabs
            (None: this session makes its own, and closes its clock when it closes).
        page_url: the address the tab opened (`app.sharing.page_link.read_page_url`); its
            query's settings apply from the first run (None: the default preset).
        history_bytes: what the tab's run history may hold (default
            `app.panels.history.MAX_BYTES`).
        robots: the robots the tab may choose from (`python -m app --robot`: built-in
            names and files given there); a tab whose link names none opens on the first.
        connected_at: when the tab connected (`time.perf_counter`; default: now), for the
            log's time to its first results.
    """

    def __init__(
        self,
        client,
        pool: Executor,
        *,
        autoplay: bool = True,
        kernel_ready: Callable[[], bool] | None = None,
        turns: Turns | None = None,
        cache: ResultCache | None = None,
        clock: Clock | None = None,
        background_pool: Executor | None = None,
        page_url: str | None = None,
        history_bytes: int = MAX_BYTES,
        robots: Sequence[str] = sims.robots.NAMES,
        connected_at: float | None = None,
    ):
        self._started = time.perf_counter()
        # Its build may have waited for the tabs before it.
        self._connected_at = self._started if connected_at is None else connected_at
        self.client = client
        self.robots = tuple(robots)
        self._config_lock = threading.RLock()
        self.display_lock = threading.RLock()
        self._quiet = QuietWrites()  # our own writes of the parameter widgets
        self.page_url = page_url
        opened, link_error = links.open_link(page_url, DEFAULT_PRESET, offered=self.robots)
        opened_view = links.parse_view(links.query_part(page_url or ""))
        chosen = opened_view.changes.get("controllers", sims.CONTROLLERS)
        self.config: SimulationConfig = opened.config
        self.status = "starting"
        self.runs_shown = 0
        self._own_clock = clock is None
        self.clock = clock or Clock()
        self._autoplay = autoplay
        self._kernel_ready = kernel_ready or (lambda: True)

        self._pool, self.turns = pool, turns or Turns(os.cpu_count() or 1)
        self._background_pool = background_pool or pool
        self._cache = cache
        self._history_bytes = history_bytes
        gui = client.gui
        with client.atomic():
            self._build_plot_panel(gui)
            self._build_control_panel(gui, chosen, opened.preset)
            self.scene = ArmScene(client, self.config.robot_model)
        self.view_controls.attach(
            playback=self.playback, scene=self.scene, history=self.history, link=self.link
        )
        typed_input.install(client)
        self.worker = SimulationWorker(
            pool,
            turns=self.turns,
            cache=cache,
            on_result=self._on_result,
            on_progress=self._on_progress,
            on_error=self._on_error,
            name=f"simulation-worker-{client.client_id}",
        )
        self.clock.add(self.playback)
        self.worker.submit(self.config, chosen)
        self.files.mark_preset(self.config)
        if link_error is not None:
            self.notify(
                "Invalid link", f"{link_error}. The default settings are shown.", color="red"
            )
        self.view_controls.open_view(opened_view.changes, self.presenter.checkbox)
        self.arm_view.open(opened_view.arms)
        self._show_arm_choices()
        if opened_view.problems:  # a bad view key is only said
            self.notify("Link: view keys skipped", "; ".join(opened_view.problems), color="yellow")
        log.info(
            "tab %d: controls built in %.2f s",
            client.client_id,
            time.perf_counter() - self._started,
        )

    @property
    def results(self) -> dict[str, sims.SimulationResult] | None:
        """The runs shown (None before the first)."""
        return self.view_controls.results

    @property
    def view(self) -> View:
        return self.view_controls.view

    @property
    def controllers(self) -> tuple[str, ...]:
        """The tab's set of controllers: the ones it runs and shows."""
        return self.view_controls.view.controllers

    # Construction.
    def _build_control_panel(self, gui, chosen: tuple[str, ...], opened_preset: str) -> None:
        """The right panel; `chosen`: the set of controllers, `opened_preset`: the preset
        the tab's link names (the preset box starts there unless another is nearer)."""
        self._intro = gui.add_markdown(intro_markdown(self.config.robot_model))
        self.robot_choice = robot_field(gui, self.config, self._on_parameter, self.robots)
        self._status = gui.add_html(status_html(self.status, 0))
        self._progress = gui.add_progress_bar(0.0, animated=False)
        view = self.view_controls
        self.presenter = PresenterMode(
            gui,
            charts=self.charts,
            plot_panel=self._plot_panel,
            plot_panel_width=PLOT_PANEL_WIDTH,
            metrics=view.metrics,
            results=lambda: view.results,
            checkboxes=(view.log_box, *view.visible.values()),
            lock=self.display_lock,
            set_presenter=lambda on: view.set_view(presenter=on),
        )
        self.playback_controls = PlaybackControls(
            gui,
            self.client,
            view,
            scene=lambda: self.scene,
            user=self._user,
            busy=lambda: self.worker.busy or view.settling,
            presenter=self.presenter,
            notify=self.notify,
            clock=self.clock,
        )
        self.playback = self.playback_controls.playback
        self.arm_view = ArmViewControls(
            gui,
            self.display_lock,
            scene=lambda: self.scene,
            playback=lambda: self.playback,
            set_playing=self.playback_controls.set_playing,
            play_button=self.playback_controls.play,
            on_change=lambda arms: self.link.show_arms(arms),
        )
        with gui.add_folder("Presets, overlays, files"):
            self.files = PresetsAndFiles(
                gui,
                links.nearest_preset(self.config, opened_preset),
                quiet=self._quiet,
                user=self._user,
                apply_config=self.apply_config,
                keep_overlay=lambda: self.history.show_current(),
                current_config=self._config_in_force,
                shown=self._shown,
                send=self._send,
                notify=self.notify,
                offered=self.robots,
            )
            self.link = PageLink(
                gui,
                self.client,
                self.config,
                call_later=self.clock.call_later,
                page_url=self.page_url,
                decimals=lambda name: widget_decimals(self.controls, name),
                preset=self.files.preset_for,
            )
        with gui.add_folder("Controllers"):
            self.controller_set = ControllerSet(
                gui,
                chosen,
                on_change=self.set_controllers,
                user=self._user,
                notify=lambda title, body: self.notify(title, body, color="yellow"),
            )
        self.controls = ParameterControls(
            gui,
            self.config,
            self._on_parameter,
            caps={"duration": limits.MAX_DURATION},
            apart={"robot": self.robot_choice},
        )

    def _build_plot_panel(self, gui) -> None:
        panel = self._plot_panel = gui.add_panel()
        plots_tab = panel.add_tab("Plots")
        with plots_tab:
            view = self.view_controls = ViewControls(
                gui, self.client, self.display_lock, user=self._user, tab=plots_tab
            )
            self.charts = view.charts
            context = PanelContext(
                gui,
                panel,
                self._background_pool,
                self.turns,
                self._cache,
                current_config=lambda: self.config,
                apply_config=self.apply_config,
                set_view=view.set_view,
                charts=view.charts,
                log_box=view.log_box,
            )
            self.robustness = RobustnessPanel(context)
            self.tuning = TuningPanel(context)
            self.paper = PaperPanel(context)
            # In this order they get each result (the bands first) and are waited for.
            self.panels: tuple[Panel, ...] = (self.robustness, self.paper, self.tuning)
            self.history = HistoryPanel(
                gui,
                panel,
                redraw=view.show_overlays,
                notify=self.notify,
                history=RunHistory(max_bytes=self._history_bytes),
            )
        panel.dock_left()
        panel.set_width(PLOT_PANEL_WIDTH)
        gui.main_panel.dock_right()  # the arm gets the middle of the window

    def _user(self, action: Callable[[], None]) -> Callable[[object], None]:
        """A widget callback that counts as somebody using the tab."""

        def callback(_event: object) -> None:
            self.playback.touch()
            action()

        return callback

    # Settings: viser callback threads.
    def _show_config(self, config: SimulationConfig, skip: str | None = None) -> None:
        """Write the widgets from a config without triggering reruns."""
        with self._quiet.writing():
            self.controls.show(config, skip=skip)

    def _on_parameter(self, name: str) -> None:
        if self._quiet.active:
            return
        self.playback.touch()
        with self._config_lock:
            try:
                config = self._checked_with(name)
            except ConfigError:
                # Maybe a drag passing by: judged once the value has stood a while.
                self.clock.call_later(INVALID_GRACE_S, lambda: self._revert_invalid(name))
                return
            if config == self.config:
                return
            self._put_in_force(config)
            self._show_config(config, skip=name)
            self.files.mark_preset(self.config)

    def _checked_with(self, name: str) -> SimulationConfig:
        value = self.controls.read(name)
        if name == "robot":
            limits.check_robot(value, self.robots)
        return limits.check(self.config.with_values({name: value}))

    def _revert_invalid(self, name: str) -> None:
        """The clock's thread: if the widget still shows a refused value, say why and
        show the settings in force again."""
        with self._config_lock:
            try:
                self._checked_with(name)
                return  # fixed meanwhile (and applied by its own callback)
            except ConfigError as error:
                self._show_config(self.config)
                self.notify("Invalid setting", str(error), color="red")

    def apply_config(self, config: SimulationConfig) -> bool:
        """Validate a whole config, show it, and rerun; False (and a notification) if
        the dashboard refuses it."""
        self.playback.touch()
        try:
            limits.check_robot(config.robot, self.robots)
            limits.check(config)
        except ConfigError as error:
            self.notify("Invalid config", str(error), color="red")
            return False
        with self._config_lock:
            self._put_in_force(config)
            self._show_config(config)
            self.files.mark_preset(self.config)
        return True

    def _put_in_force(self, config: SimulationConfig) -> None:
        """Under `_config_lock`: `config` becomes the settings in force and its run is
        asked for at once, before the widgets are rewritten (which takes a while), so
        whoever sees the new `config` also finds its run pending or done."""
        self.config = config
        self.worker.submit(config, self.controllers)
        self.history.on_change(config)
        self.link.show(config)

    def set_controllers(self, chosen: tuple[str, ...]) -> None:
        """Run and show `chosen` (a non-empty set, in `sims.controllers.TABLE`'s order)
        from now on, in the widgets too."""
        self.playback.touch()
        with self._config_lock:
            if chosen == self.controllers:
                return
            self.worker.submit(self.config, chosen)
            self.controller_set.show(chosen)
            self.view_controls.set_view(controllers=chosen)
            self._show_arm_choices()

    def _show_arm_choices(self) -> None:
        """The "Arm shows" choices: the set's controllers, the one the arm follows chosen."""
        arm = self.playback_controls.arm
        titles = tuple(sims.CONTROLLER_NAMES[name] for name in self.controllers)
        if tuple(arm.options) != titles:
            arm.options = titles
        arm.value = sims.CONTROLLER_NAMES[self.view_controls.arm_controller]

    def _config_in_force(self) -> SimulationConfig:
        with self._config_lock:
            return self.config

    def _shown(self) -> Shown:
        with self.display_lock:
            return self.results, self.history.overlays(self.results)

    def _send(self, name: str, content: bytes) -> None:
        if not self.view_controls.closed:
            self.client.send_file_download(name, content, save_immediately=True)

    def notify(self, title: str, body: str, *, color: str = "blue") -> None:
        if not self.view_controls.closed:
            self.client.add_notification(title, body, color=color, auto_close_seconds=8.0)

    # The worker thread: the one place where results reach the GUI.
    def _on_progress(self, fraction: float) -> None:
        if fraction == 0.0 and not self._kernel_ready():
            text = FIRST_START_TEXT
        else:
            text = running_text(fraction)
        self._show_status(text, 100.0 * fraction)

    def _on_result(self, outcome: RunOutcome) -> None:
        text = done_text(outcome.results, outcome.wall_time_s, outcome.from_cache)
        view = self.view_controls
        robot = outcome.config.robot_model
        with self.display_lock:
            first = view.results is None
            self.runs_shown += 1
            if not view.closed:
                self._intro.content = intro_markdown(robot)
            self.arm_view.set_robot(robot)
            self.playback_controls.set_duration(outcome.config.duration)
            self.history.on_result(outcome.config, outcome.results)
            # Plots and text first: a scene change makes the browser render 3D frames.
            view.show_results(outcome.results)
            self.presenter.metrics_changed()
            self.history.refresh_table(outcome.results)
            self._show_status(text, 100.0)
            view.draw_traces()
        self.playback.redraw()
        for panel in self.panels:  # after the nominal run is shown
            panel.on_result(outcome)
        if first and self._autoplay:
            self.playback_controls.set_playing(True)
            log.info(
                "tab %d: first results shown %.2f s after connecting (built from %.2f s on)",
                self.client.client_id,
                time.perf_counter() - self._connected_at,
                self._started - self._connected_at,
            )
        if text.startswith("diverged"):
            self.notify("A run diverged", text.removeprefix("diverged: "), color="yellow")

    def _on_error(self, error: BaseException) -> None:
        self._show_status(f"error: {error}", 0.0)
        self.notify("Simulation failed", str(error), color="red")

    def _show_status(self, text: str, percent: float) -> None:
        self.status = text
        if self.view_controls.closed:
            return
        self._status.content = status_html(text, self.runs_shown)
        self._progress.value = min(100.0, max(0.0, percent))

    def wait_idle(self, timeout: float | None = None) -> bool:
        """Block until the tab's own run and then its panels' background work (the Paper
        tab's other case, a Monte Carlo, a tuning job) are done; False if `timeout` (s)
        passed first. A nominal result starts the panels' work before the worker goes
        idle, so nothing is missed between the two waits."""
        deadline = None if timeout is None else time.monotonic() + timeout
        for wait in (self.worker.wait_idle, *(panel.wait_idle for panel in self.panels)):
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            if not wait(left):
                return False
        return True

    def close(self) -> None:
        """Stop the worker and the playback (the tab is gone)."""
        with self.display_lock:  # a frame being drawn finishes; later ones see `closed`
            self.view_controls.closed = True
        self.clock.remove(self.playback)
        self.worker.close()
        for panel in self.panels:
            panel.close()
        self.link.close()
        if self._own_clock:
            self.clock.close()


def intro_markdown(robot: sims.robots.Robot) -> str:
    """The line atop the controls: the paper, and the robot the runs shown are of."""
    on = "a PUMA560" if robot.name == sims.robots.DEFAULT else f"the {robot.title}"
    return (
        f"**Vo & Kang (2018)**: adaptive NTSMC vs SMC vs NTSMC on {on}. "
        "Every change reruns the chosen controllers."
    )
