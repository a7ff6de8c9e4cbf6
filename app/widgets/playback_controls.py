"""The playback wiring of one tab: the "Playback" folder (Play/Pause, the time slider,
speed, loop, whose arm) and the `Playback` clock behind it.

Threads: widget callbacks set the playback (plain attributes, see `app.views.scene.Playback`);
the dashboard's clock thread calls `render` (and `on_idle`), which draws under the
display lock. While the arm plays, nothing but the pose and the time slider is sent.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from app.views.clock import Clock
from app.views.presenter import PresenterMode
from app.views.scene import SPEEDS, ArmScene, Playback
from app.widgets.view_controls import UserCallback, ViewControls
from sims import CONTROLLER_NAMES, CONTROLLERS

TIME_DISPLAY_S = 0.25  # the time slider follows the playback at least this often
PLAY_LABEL, PAUSE_LABEL = "▶ Play", "❚❚ Pause"


def human_duration(seconds: float) -> str:
    """A duration as people say it: "20 s", "5 min", "1 min 30 s", "2 h"."""
    if seconds < 60:
        return f"{seconds:g} s"
    minutes, rest = divmod(round(seconds), 60)
    hours, minutes = divmod(minutes, 60)
    parts = ((hours, "h"), (minutes, "min"), (rest, "s"))
    return " ".join(f"{amount} {unit}" for amount, unit in parts if amount)


class PlaybackControls:
    """The "Playback" folder and its clock (`playback`, for the dashboard's `Clock`).

    Args:
        gui: the tab's GUI API, where the folder goes.
        client: the tab's viser client (its `atomic` batches a frame).
        view_controls: what is displayed (its lock, results, charts and traces).
        scene: returns the tab's arm scene (it is built after the controls).
        user: wraps a widget callback so it counts as somebody using the tab.
        busy: whether a run is in flight or the browser draws new charts (the arm slows).
        presenter: the presenter mode (a lesson on a projector is never idle).
        notify: shows the tab a notification (title, body).
        clock: the dashboard's clock (its idle pause).
    """

    def __init__(
        self,
        gui,
        client,
        view_controls: ViewControls,
        *,
        scene: Callable[[], ArmScene],
        user: UserCallback,
        busy: Callable[[], bool],
        presenter: PresenterMode,
        notify: Callable[[str, str], None],
        clock: Clock,
    ):
        self._client, self._view, self._scene = client, view_controls, scene
        self._presenter, self._notify, self._clock = presenter, notify, clock
        self._time_shown_at = 0.0
        self.playback = Playback(self.render, busy=busy, on_idle=self.on_idle)
        with gui.add_folder("Playback"):
            self.play = gui.add_button(PLAY_LABEL)
            self.play.on_click(user(lambda: self.set_playing(not self.playback.playing)))
            self.time = gui.add_slider("Time (s)", 0.0, 1.0, 0.01, 0.0)
            self.time.on_update(self._on_scrub)
            self.speed = gui.add_dropdown(
                "Speed",
                tuple(f"x{s}" for s in SPEEDS),
                initial_value="x1",
                hint="The paper's reference has a ~99 s period.",
            )
            self.speed.on_update(user(self._set_speed))
            self.loop = gui.add_checkbox("Loop", True)
            self.loop.on_update(lambda _: setattr(self.playback, "loop", self.loop.value))
            self.arm = gui.add_dropdown(
                "Arm shows",
                tuple(CONTROLLER_NAMES[n] for n in CONTROLLERS),
                hint="Whose joint angles the arm follows; the ghost follows the reference.",
            )
            self.arm.on_update(user(self._select_arm))

    def set_duration(self, duration: float) -> None:
        """Under the display lock: the results shown last `duration` (s)."""
        self.playback.duration = duration
        self.time.max = duration

    def set_playing(self, playing: bool) -> None:
        """Play or pause, and say so on the button."""
        with self._view.lock:
            self.playback.playing = playing
            self.play.label = PAUSE_LABEL if playing else PLAY_LABEL
            if playing:
                self._view.charts.move_cursor(None)
        self.playback.redraw()  # paused: the next frame places the cursor

    def on_idle(self) -> None:
        """The clock's thread: nobody used the tab for the idle pause, which stopped it."""
        if self._presenter.on:  # a lesson on a projector is watched, not abandoned
            with self._view.lock:
                self.playback.touch()
                self.playback.playing = True
            return
        self.set_playing(False)
        self._notify(
            "Playback paused",
            "Nobody used this tab for "
            f"{human_duration(self._clock.idle_pause_s)}; press Play to go on.",
        )

    def render(self, t: float) -> None:
        """The clock's thread: pose the arm at time `t` (s) and, paused, place the cursors."""
        with self._view.lock:
            if self._view.results is None or self._view.closed:
                return
            now = time.monotonic()
            with self._client.atomic():  # one batch per frame: the pose and the time
                moved = self._scene().pose_at(t)
                if (
                    moved
                    or not self.playback.playing
                    or now - self._time_shown_at >= TIME_DISPLAY_S
                ):
                    self.time.value = round(t, 2)
                    self._time_shown_at = now
            if not self.playback.playing:
                if self.play.label != PLAY_LABEL:
                    self.set_playing(False)  # the clock stopped at the end
                self._view.charts.move_cursor(t)

    def _set_speed(self) -> None:
        self.playback.speed = float(self.speed.value.lstrip("x"))

    def _select_arm(self) -> None:
        self._view.select_arm(self.arm.value)
        self.playback.redraw()

    def _on_scrub(self, event) -> None:
        if event.client is not None:  # our own writes of the slider come with no client
            self.playback.touch()
            self.playback.seek(self.time.value)
