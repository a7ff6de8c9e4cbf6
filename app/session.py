"""One browser tab: its widgets, its settings, its results and its worker.

Threads and what they may touch:
- viser's callback threads run the widget callbacks. They read widgets, validate, and
  hand configs to the worker (under `_config_lock`, which guards `config`), and change
  what is displayed (under `_display_lock`). They never run a simulation.
- The worker thread (see `app.worker`) delivers progress and results through
  `_on_progress`, `_on_result` and `_on_error`: the one place where the tab's own runs
  reach the GUI; it hands each result to the panels (`panels`, see `app.panel`).
- Each background panel's `JobRunner` thread (Paper, Robustness, Tuning) writes that
  panel's own widgets (its status, cards, table, chart) and draws the charts only
  through `_set_view`, under `_display_lock`.
- The dashboard's clock thread (see `app.clock`) calls `_render` to pose the arm (and,
  paused, to place the plot cursors), under `_display_lock`, and runs `_revert_invalid`.
`_display_lock` guards `results`, `view` and the display handles (charts,
metrics, scene); the status line and progress bar are written by the worker thread only.
The run history (`app.history`) guards its runs with its own lock.
Lock order: `_config_lock` before `_display_lock` before the history's lock.

While the arm plays, nothing but the pose and the time slider is sent: the charts get
new options (which makes the browser rebuild them and drop a zoom) only when the view
changes, and the time cursor is drawn on them only while paused.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from concurrent.futures import Executor

import sims
from sims import CONTROLLER_NAMES, CONTROLLERS, PRESET_TITLES, ConfigError, SimulationConfig
from sims.warm_up import FIRST_START_TEXT

from . import downloads, limits, links, typed_input
from .clock import Clock
from .controls import ParameterControls
from .fair_share import Turns
from .history import MAX_BYTES, RunHistory
from .history_panel import HistoryPanel
from .page_link import PageLink, widget_decimals
from .panel import Panel, PanelContext, QuietWrites
from .paper import PaperPanel
from .plots import COLORS, QUANTITIES, View
from .presenter import PresenterMode
from .result_cache import ResultCache
from .robustness import BandedCharts, RobustnessPanel
from .scene import SPEEDS, ArmScene, Playback
from .summary import done_text, metrics_html, running_text, status_html
from .teach import ArmViewControls
from .tuning import TuningPanel
from .worker import RunOutcome, SimulationWorker

log = logging.getLogger(__name__)

DEFAULT_PRESET = "paper_case_1"
PLOT_PANEL_WIDTH = 620
# An invalid value is left alone this long before it is refused and the widget reverts:
# a slider dragged across values the other settings forbid is only passing them. (Typed
# values arrive whole, see `app.typed_input`.)
INVALID_GRACE_S = 1.0
# After new charts are sent the arm holds still this long, so the browser draws them
# before its next 3D frame (in software WebGL a frame takes a large part of a second).
CHART_QUIET_S = 0.5
TIME_DISPLAY_S = 0.25  # the time slider follows the playback at least this often


def human_duration(seconds: float) -> str:
    """A duration as people say it: "20 s", "5 min", "1 min 30 s", "2 h"."""
    if seconds < 60:
        return f"{seconds:g} s"
    minutes, rest = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    parts = ((hours, "h"), (minutes, "min"), (rest, "s"))
    return " ".join(f"{amount} {unit}" for amount, unit in parts if amount)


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
        page_url: the address the tab opened (`app.page_link.read_page_url`); its
            query's settings apply from the first run (None: the default preset).
        history_bytes: what the tab's run history may hold (default
            `app.history.MAX_BYTES`).
    """

    def __init__(self, client, pool: Executor, *, autoplay: bool = True,
                 kernel_ready: Callable[[], bool] | None = None, turns: Turns | None = None,
                 cache: ResultCache | None = None, clock: Clock | None = None,
                 background_pool: Executor | None = None, page_url: str | None = None,
                 history_bytes: int = MAX_BYTES):
        self._started = time.perf_counter()
        self.client = client
        self._config_lock = threading.RLock()
        self._display_lock = threading.RLock()
        self._quiet = QuietWrites()  # our own writes of the parameter widgets
        self.page_url = page_url
        opened, link_error = links.open_link(page_url, DEFAULT_PRESET)
        self.config: SimulationConfig = opened.config
        self.results: dict[str, sims.SimulationResult] | None = None
        self.view = View()
        self.status = "starting"
        self.runs_shown = 0
        self._arm_controller = "antsmc"
        self._closed = False
        self._quiet_until = 0.0  # monotonic time until which the arm holds still
        self._time_shown_at = 0.0
        self._own_clock = clock is None
        self._clock = clock or Clock()
        self._autoplay = autoplay
        self._kernel_ready = kernel_ready or (lambda: True)

        self._pool, self.turns = pool, turns or Turns(os.cpu_count() or 1)
        self._background_pool = background_pool or pool
        self._cache = cache
        self._history_bytes = history_bytes
        gui = client.gui
        with client.atomic():
            self._build_plot_panel(gui)
            self._build_control_panel(gui)
            self.scene = ArmScene(client)
        typed_input.install(client)
        self.worker = SimulationWorker(
            pool, turns=self.turns, cache=cache, on_result=self._on_result,
            on_progress=self._on_progress, on_error=self._on_error,
            name=f"simulation-worker-{client.client_id}")
        self.playback = Playback(self._render, busy=self._busy, on_idle=self._on_idle)
        self._clock.add(self.playback)
        self.worker.submit(self.config)
        self._mark_preset()
        if link_error is not None:
            self.notify("Invalid link", f"{link_error}. The default settings are shown.",
                        color="red")
        self._open_view(links.parse_view(links.query_part(page_url or "")))
        log.info("tab %d: controls built in %.2f s", client.client_id,
                 time.perf_counter() - self._started)

    # Construction.
    def _build_control_panel(self, gui) -> None:
        gui.add_markdown("**Vo & Kang (2018)**: adaptive NTSMC vs SMC vs NTSMC on a PUMA560. "
                         "Every change reruns all three controllers.")
        self._status = gui.add_html(status_html(self.status, 0))
        self._progress = gui.add_progress_bar(0.0, animated=False)
        self.presenter = PresenterMode(
            gui, charts=self.charts, plot_panel=self._plot_panel,
            plot_panel_width=PLOT_PANEL_WIDTH, metrics=self._metrics, lock=self._display_lock,
            set_presenter=lambda on: self._set_view(presenter=on))
        with gui.add_folder("Playback"):
            self._play = gui.add_button("▶ Play")
            self._play.on_click(self._user(lambda: self._set_playing(not self.playback.playing)))
            self._time = gui.add_slider("Time (s)", 0.0, 1.0, 0.01, 0.0)
            self._time.on_update(self._on_scrub)
            self._speed = gui.add_dropdown("Speed", tuple(f"x{s}" for s in SPEEDS),
                                           initial_value="x1",
                                           hint="The paper's reference has a ~99 s period.")
            self._speed.on_update(self._user(self._set_speed))
            self._loop = gui.add_checkbox("Loop", True)
            self._loop.on_update(lambda _: setattr(self.playback, "loop", self._loop.value))
            self._arm = gui.add_dropdown(
                "Arm shows", tuple(CONTROLLER_NAMES[n] for n in CONTROLLERS),
                hint="Whose joint angles the arm follows; the ghost follows the reference.")
            self._arm.on_update(self._user(self._select_arm))
        self.arm_view = ArmViewControls(
            gui, self._display_lock, scene=lambda: self.scene, playback=lambda: self.playback,
            set_playing=self._set_playing, play_button=self._play)
        with gui.add_folder("Presets, overlays, files"):
            titles = tuple(PRESET_TITLES.values())
            self._preset = gui.add_dropdown(
                "Preset", titles, initial_value=PRESET_TITLES[links.nearest_preset(self.config)],
                hint="Choosing one applies it; later changes are yours until a reset.")
            self._preset.on_update(lambda _: self._apply_preset())
            reset = gui.add_button("Reset to preset")
            reset.on_click(lambda _: self._apply_preset())
            keep = gui.add_button("Overlay the current run",
                                  hint="Drawn dashed under the next runs; the History tab "
                                  "(left) lists every run, to show, rename and compare.")
            keep.on_click(self._user(lambda: self.history.show_current()))
            for kind, label in downloads.KINDS.items():
                button = gui.add_button(label)
                button.on_click(lambda _, kind=kind: self._download(kind))
            upload = gui.add_upload_button("Load config (JSON)",
                                           mime_type="application/json")
            upload.on_upload(lambda event: self.load_config(event.target.value))
            self.link = PageLink(gui, self.client, self.config,
                                 call_later=self._clock.call_later, page_url=self.page_url,
                                 decimals=lambda name: widget_decimals(self.controls, name))
        self.controls = ParameterControls(
            gui, self.config, self._on_parameter, caps={"duration": limits.MAX_DURATION})

    def _build_plot_panel(self, gui) -> None:
        panel = self._plot_panel = gui.add_panel()
        with panel.add_tab("Plots"):
            self._quantity = gui.add_button_group("Plot", tuple(QUANTITIES))
            self._quantity.on_click(self._user(
                lambda: self._set_view(quantity=self._quantity.value)))
            self._log = gui.add_checkbox("log |e|", False, hint="Error plot: log-magnitude "
                                         "(upper envelope), errors span 1e-6 to 1e-1 rad.")
            self._log.on_update(self._user(lambda: self._set_view(log_error=self._log.value)))
            self._visible = {}
            for name in CONTROLLERS:
                box = gui.add_checkbox(f"show {name.upper()}", True,
                                       hint=f"{CONTROLLER_NAMES[name]}, drawn in {COLORS[name]}")
                box.on_update(self._user(lambda: self._set_view(visible=tuple(
                    n for n in CONTROLLERS if self._visible[n].value))))
                self._visible[name] = box
            self.charts = BandedCharts(gui)
            self._metrics = gui.add_html("<div>Metrics appear after the first run.</div>")
            context = PanelContext(
                gui, panel, self._background_pool, self.turns, self._cache,
                current_config=lambda: self.config, apply_config=self.apply_config,
                set_view=self._set_view, charts=self.charts, log_box=self._log)
            self.robustness = RobustnessPanel(context)
            self.tuning = TuningPanel(context)
            self.paper = PaperPanel(context)
            # In this order they get each result (the bands first) and are waited for.
            self.panels: tuple[Panel, ...] = (self.robustness, self.paper, self.tuning)
            self.history = HistoryPanel(gui, panel, redraw=self._show_overlays,
                                        notify=self.notify,
                                        history=RunHistory(max_bytes=self._history_bytes))
        panel.dock_left()
        panel.set_width(PLOT_PANEL_WIDTH)
        gui.main_panel.dock_right()  # the arm gets the middle of the window

    # Settings: viser callback threads.
    def _user(self, action: Callable[[], None]) -> Callable[[object], None]:
        """A widget callback that counts as somebody using the tab."""
        def callback(_event: object) -> None:
            self.playback.touch()
            action()

        return callback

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
                self._clock.call_later(INVALID_GRACE_S, lambda: self._revert_invalid(name))
                return
            if config == self.config:
                return
            self._put_in_force(config)
            self._show_config(config, skip=name)
            self._mark_preset()

    def _checked_with(self, name: str) -> SimulationConfig:
        return limits.check(self.config.with_values({name: self.controls.read(name)}))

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
            limits.check(config)
        except ConfigError as error:
            self.notify("Invalid config", str(error), color="red")
            return False
        with self._config_lock:
            self._put_in_force(config)
            self._show_config(config)
            self._mark_preset()
        return True

    def _put_in_force(self, config: SimulationConfig) -> None:
        """Under `_config_lock`: `config` becomes the settings in force and its run is
        asked for at once, before the widgets are rewritten (which takes a while), so
        whoever sees the new `config` also finds its run pending or done."""
        self.config = config
        self.worker.submit(config)
        self.history.on_change(config)
        self.link.show(config)

    def _mark_preset(self) -> None:
        """The preset box says "modified" once a setting differs from the preset."""
        name = next(n for n, title in PRESET_TITLES.items() if title == self._preset.value)
        label = "Preset" if self.config == sims.preset(name) else "Preset (modified)"
        if self._preset.label != label:
            self._preset.label = label

    def _apply_preset(self) -> None:
        if self._quiet.active:
            return
        name = next(n for n, title in PRESET_TITLES.items() if title == self._preset.value)
        self.apply_config(sims.preset(name))

    def load_config(self, uploaded) -> None:
        """Apply an uploaded config JSON (`uploaded.name`, `uploaded.content`), whole or
        partial: the settings it leaves out keep their current values."""
        with self._config_lock:
            try:
                config, names = self.config.with_json_overrides(uploaded.content)
            except ConfigError as error:
                self.notify(f"Could not load {uploaded.name}", str(error), color="red")
                return
        if self.apply_config(config):
            shown = ", ".join(names[:6]) + (f" and {len(names) - 6} more" if len(names) > 6
                                            else "")
            body = (f"{shown} applied over the current settings; the others kept theirs."
                    if len(names) < len(sims.PARAMETERS) else "Every setting from the file.")
            self.notify("Config loaded", f"{uploaded.name}: {body}", color="green")

    def _download(self, kind: str) -> None:
        with self._display_lock:
            results, overlays = self.results, self.history.overlays(self.results)
        with self._config_lock:
            config = self.config
        downloads.download(kind, config, results, overlays, send=self._send, notify=self.notify)

    def _send(self, name: str, content: bytes) -> None:
        if not self._closed:
            self.client.send_file_download(name, content, save_immediately=True)

    def notify(self, title: str, body: str, *, color: str = "blue") -> None:
        if not self._closed:
            self.client.add_notification(title, body, color=color, auto_close_seconds=8.0)

    # What is displayed: any thread, under the display lock.
    def _set_view(self, **changes) -> None:
        with self._display_lock:
            self.view = View(**{**self.view.__dict__, **changes})
            self._draw_charts()
            self.link.show_view(self.view)

    def _open_view(self, opened: links.ViewLink) -> None:
        """The view a link asks for, in the widgets too; a bad view key is only said."""
        changes = opened.changes
        if "quantity" in changes:
            self._quantity.value = changes["quantity"]
        if "log_error" in changes:
            self._log.value = changes["log_error"]
        if "presenter" in changes:
            self.presenter.checkbox.value = changes["presenter"]
        if changes:
            self._set_view(**changes)
        if opened.problems:
            self.notify("Link: view keys skipped", "; ".join(opened.problems), color="yellow")

    def _show_overlays(self) -> None:
        """The history's overlays changed: redraw the charts and the comparison table."""
        with self._display_lock:
            self._draw_charts()
            self.history.refresh_table(self.results)

    def _select_arm(self) -> None:
        with self._display_lock:
            self._arm_controller = next(
                n for n in CONTROLLERS if CONTROLLER_NAMES[n] == self._arm.value)
            self._draw_traces()
        self.playback.redraw()

    def _draw_charts(self) -> None:
        if self.results is not None:
            cursor = None if self.playback.playing else self.playback.time
            with self.client.atomic():
                self.charts.show(self.results, self.history.overlays(self.results),
                                 self.view, cursor)
            self._quiet_until = time.monotonic() + CHART_QUIET_S

    def _busy(self) -> bool:
        """A run is in flight or the browser is drawing new charts: the arm slows down."""
        return self.worker.busy or time.monotonic() < self._quiet_until

    def _draw_traces(self) -> None:
        if self.results is not None:
            name = self._arm_controller
            self.scene.follow(self.results[name], runs=self.results)
            self.scene.set_traces(self.results[name], COLORS[name])

    # Playback: callbacks set the clock; the clock's thread renders.
    def _set_playing(self, playing: bool) -> None:
        with self._display_lock:
            self.playback.playing = playing
            self._play.label = "❚❚ Pause" if playing else "▶ Play"
            if playing:
                self.charts.move_cursor(None)
        self.playback.redraw()  # paused: the next frame places the cursor

    def _on_idle(self) -> None:
        """The clock's thread: nobody used the tab for the idle pause, which stopped it."""
        if self.presenter.on:  # a lesson on a projector is watched, not abandoned
            with self._display_lock:
                self.playback.touch()
                self.playback.playing = True
            return
        self._set_playing(False)
        self.notify("Playback paused", "Nobody used this tab for "
                    f"{human_duration(self._clock.idle_pause_s)}; press Play to go on.")

    def _set_speed(self) -> None:
        self.playback.speed = float(self._speed.value.lstrip("x"))

    def _on_scrub(self, event) -> None:
        if event.client is not None:  # our own writes of the slider come with no client
            self.playback.touch()
            self.playback.seek(self._time.value)

    def _render(self, t: float) -> None:
        with self._display_lock:
            if self.results is None or self._closed:
                return
            now = time.monotonic()
            with self.client.atomic():  # one batch per frame: the pose and the time
                moved = self.scene.pose_at(t)
                if moved or not self.playback.playing or \
                        now - self._time_shown_at >= TIME_DISPLAY_S:
                    self._time.value = round(t, 2)
                    self._time_shown_at = now
            if not self.playback.playing:
                if self._play.label != "▶ Play":
                    self._set_playing(False)  # the clock stopped at the end
                self.charts.move_cursor(t)

    # The worker thread: the one place where results reach the GUI.
    def _on_progress(self, fraction: float) -> None:
        if fraction == 0.0 and not self._kernel_ready():
            text = FIRST_START_TEXT
        else:
            text = running_text(fraction)
        self._show_status(text, 100.0 * fraction)

    def _on_result(self, outcome: RunOutcome) -> None:
        text = done_text(outcome.results, outcome.wall_time_s)
        with self._display_lock:
            first = self.results is None
            self.results = outcome.results
            self.runs_shown += 1
            self.playback.duration = outcome.config.duration
            self._time.max = outcome.config.duration
            self.history.on_result(outcome.config, outcome.results)
            # Plots and text first: a scene change makes the browser render 3D frames.
            self._draw_charts()
            self._metrics.content = metrics_html(outcome.results)
            self.presenter.metrics_changed()
            self.history.refresh_table(outcome.results)
            self._show_status(text, 100.0)
            self._draw_traces()
        self.playback.redraw()
        for panel in self.panels:  # after the nominal run is shown
            panel.on_result(outcome)
        if first and self._autoplay:
            self._set_playing(True)
            log.info("tab %d: first results shown %.2f s after connecting",
                     self.client.client_id, time.perf_counter() - self._started)
        if text.startswith("diverged"):
            self.notify("A run diverged", text.removeprefix("diverged: "), color="yellow")

    def _on_error(self, error: BaseException) -> None:
        self._show_status(f"error: {error}", 0.0)
        self.notify("Simulation failed", str(error), color="red")

    def _show_status(self, text: str, percent: float) -> None:
        self.status = text
        if self._closed:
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
        with self._display_lock:  # a frame being drawn finishes; later ones see _closed
            self._closed = True
        self._clock.remove(self.playback)
        self.worker.close()
        for panel in self.panels:
            panel.close()
        self.link.close()
        if self._own_clock:
            self._clock.close()
