"""The dashboard's one clock thread: it plays every tab's arm and runs short delayed jobs.

Frames are a shared budget, not a per-tab promise:
- a tab plays at `max_fps` when few tabs play; with many, each gets `frame_budget / n`
  frames a second, so fifty tabs cost the server what a few do;
- while simulations are waiting for the CPU (`load()` says how many), every tab drops
  to `loaded_fps`: the arm stutters a little and the runs people wait for finish sooner;
- a tab that is busy (`Playback.busy()`: its own run is in flight, or its browser is
  drawing new charts) draws at most `busy_fps`;
- a tab nobody has touched for `idle_pause_s` stops playing (`on_idle` tells it), so a
  forgotten tab does not animate forever.

Threads: any thread may `add`, `remove` and `call_later`; `_cond` guards the lists. The
clock's thread is the only one that calls a playback's `render` and the delayed jobs;
both must be short (they run one after another for every tab).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import threading
import time
from collections.abc import Callable

from app.views.scene import Playback

log = logging.getLogger(__name__)


class Clock:
    """Ticks the playbacks of all tabs.

    Args:
        max_fps: frames per second of a tab when there is room.
        frame_budget: frames per second for all tabs together.
        loaded_fps: per-tab frames per second while simulations wait for the CPU.
        busy_fps: frames per second of a tab whose own run is in flight.
        idle_pause_s: a playing tab untouched for this long is paused (None: never).
        load: how many simulations wait for a core right now.
    """

    def __init__(
        self,
        *,
        max_fps: float = 15.0,
        frame_budget: float = 60.0,
        loaded_fps: float = 4.0,
        busy_fps: float = 2.0,
        idle_pause_s: float | None = 300.0,
        load: Callable[[], int] = lambda: 0,
    ):
        self.max_fps, self.frame_budget = max_fps, frame_budget
        self.loaded_fps, self.busy_fps = loaded_fps, busy_fps
        self.idle_pause_s = idle_pause_s
        self._load = load
        self._cond = threading.Condition()
        self._playbacks: dict[Playback, float] = {}  # playback: when its next frame is due
        self._jobs: list[tuple[float, int, Callable[[], None]]] = []
        self._job_order = itertools.count()
        self._closed = False
        self.frames = 0  # rendered, all tabs together
        self._thread = threading.Thread(target=self._run, name="playback-clock", daemon=True)
        self._thread.start()

    def add(self, playback: Playback) -> None:
        with self._cond:
            self._playbacks[playback] = time.monotonic()
            self._cond.notify_all()

    def remove(self, playback: Playback) -> None:
        with self._cond:
            self._playbacks.pop(playback, None)

    def call_later(self, delay_s: float, job: Callable[[], None]) -> None:
        """Run `job` on the clock's thread after `delay_s` seconds."""
        with self._cond:
            heapq.heappush(self._jobs, (time.monotonic() + delay_s, next(self._job_order), job))
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    def fps(self, playback: Playback, playing: int, waiting: int) -> float:
        """Frames per second `playback` gets now, with `playing` tabs playing and
        `waiting` simulations waiting for a core."""
        fps = min(self.max_fps, self.frame_budget / max(1, playing))
        if waiting:
            fps = min(fps, self.loaded_fps)
        if playback.busy():
            fps = min(fps, self.busy_fps)
        return fps

    def _run(self) -> None:
        while self._step():
            pass

    def _step(self) -> bool:
        """Run what is due, then wait for the next due time; False once closed. (A
        method of its own, so nothing it held, a closed tab's playback say, outlives it
        while the thread sleeps.)"""
        with self._cond:
            if self._closed:
                return False
            now = time.monotonic()
            jobs = []
            while self._jobs and self._jobs[0][0] <= now:
                jobs.append(heapq.heappop(self._jobs)[2])
            due = [p for p, at in self._playbacks.items() if at <= now]
            playing = sum(p.playing for p in self._playbacks)
        self._run_all(jobs, due, now, playing)
        with self._cond:
            if not self._closed:
                upcoming = list(self._playbacks.values())
                upcoming += [self._jobs[0][0]] if self._jobs else []
                timeout = max(0.0, min(upcoming) - time.monotonic()) if upcoming else None
                del jobs, due, upcoming
                self._cond.wait(timeout)
        return True

    def _run_all(
        self, jobs: list[Callable[[], None]], due: list[Playback], now: float, playing: int
    ) -> None:
        for job in jobs:
            self._safely(job)
        waiting = self._load() if due else 0
        for playback in due:
            self._tick(playback, now, playing, waiting)

    def _tick(self, playback: Playback, now: float, playing: int, waiting: int) -> None:
        idle = self.idle_pause_s
        if playback.playing and idle is not None and now - playback.last_interaction > idle:
            playback.playing = False
            self._safely(playback.on_idle)
        period = 1.0 / self.fps(playback, playing, waiting) if playback.playing else 0.1
        # A tab that became busy since this frame was scheduled waits out its slower rate;
        # a paused tab redraws at once (new results, a scrub).
        if not playback.playing or now - playback.rendered_at >= period:
            t = playback.advance(time.perf_counter())
            if t is not None:
                self._safely(lambda: playback.render(t))
                playback.rendered_at = now
                self.frames += 1
            due = now + period
        else:
            due = playback.rendered_at + period
        with self._cond:
            if playback in self._playbacks:
                self._playbacks[playback] = due

    @staticmethod
    def _safely(job: Callable[[], None]) -> None:
        try:
            job()
        except Exception:  # one tab's failed frame or job must not stop the clock
            log.exception("clock job failed")
