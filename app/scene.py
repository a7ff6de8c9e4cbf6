"""The 3D scene of one tab: the PUMA560 at the simulated angles, a translucent ghost at
the desired angles, the tool-point traces, and the playback clock that animates them."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

import numpy as np
from viser.extras import ViserUrdf

import assets
from sims import SimulationResult
from sims.puma560 import tool_positions

log = logging.getLogger(__name__)

TRACE_POINTS = 400  # samples of the tool path drawn per trace
GHOST_COLOR = (0.35, 0.55, 0.95, 0.28)
DESIRED_TRACE_COLOR = (40, 40, 40)
SPEEDS = (1, 2, 5, 10, 20, 50)  # the paper's reference has a ~99 s period


def _joint_angles(q: np.ndarray) -> np.ndarray:
    """Six URDF joint angles for three arm angles (the wrist is held at zero)."""
    return np.concatenate([q, np.zeros(3)])


class ArmScene:
    """Scene nodes of one client. Not thread-safe: the session serialises calls."""

    def __init__(self, client):
        self._scene = client.scene
        # Shadows cost far more than they tell here (and software WebGL crawls).
        self._scene.configure_default_lights(cast_shadow=False)
        self._scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1,
                             plane="xy", shadow_opacity=0.0)
        # Each ViserUrdf gets its own yourdfpy model: update_cfg mutates it.
        self.arm = ViserUrdf(client, assets.load_urdf(), root_node_name="/arm")
        self.ghost = ViserUrdf(client, assets.load_urdf(), root_node_name="/ghost",
                               mesh_color_override=GHOST_COLOR)
        self._desired_key = None  # the desired path is redrawn only when it changes
        client.camera.position = (1.35, -1.55, 1.25)
        client.camera.look_at = (0.1, 0.0, 0.6)

    def set_traces(self, result: SimulationResult, color: str) -> None:
        """Draw the desired and the actual tool path of one run."""
        rows = slice(None, None, max(1, len(result.time) // TRACE_POINTS))
        desired_key = (result.config.trajectory, result.time[-1], len(result.time))
        if desired_key != self._desired_key:
            self._desired_key = desired_key
            self._trace("/traces/desired", result.q_des[rows], DESIRED_TRACE_COLOR, 0.004)
        self._trace("/traces/actual", result.q[rows], _rgb(color), 0.006)

    def _trace(self, name: str, angles: np.ndarray, rgb: tuple[int, int, int],
               thickness: float) -> None:
        finite = angles[np.all(np.isfinite(angles), axis=1)]
        if len(finite) >= 2:
            points = tool_positions(finite)
            segments = np.stack([points[:-1], points[1:]], axis=1)
            self._scene.add_line_segments(name, segments, rgb, thickness=thickness)

    def pose(self, q: np.ndarray, q_des: np.ndarray) -> None:
        """Put the arm at q and the ghost at q_des (three angles each, rad)."""
        self.arm.update_cfg(_joint_angles(q))
        self.ghost.update_cfg(_joint_angles(q_des))


def _rgb(hex_color: str) -> tuple[int, int, int]:
    return tuple(int(hex_color[i : i + 2], 16) for i in (1, 3, 5))


class Playback:
    """The playback clock of one tab, ticking on its own thread.

    Any thread may call `seek` and `redraw` and set `playing`, `speed`, `loop` and
    `duration` (plain attributes, read once per tick); the clock's thread is the only one
    that calls `render(t)`, at most `fps` times a second and only when the time moved.
    """

    def __init__(self, render: Callable[[float], None], *, fps: float = 15.0):
        self._render = render
        self._period = 1.0 / fps
        self._lock = threading.Lock()  # guards the clock state below
        self._time = 0.0
        self._shown: float | None = None
        self.duration = 0.0
        self.playing = False
        self.speed = 1.0
        self.loop = True
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._tick, name="playback", daemon=True)
        self._thread.start()

    @property
    def time(self) -> float:
        with self._lock:
            return self._time

    def seek(self, t: float) -> None:
        with self._lock:
            self._time = min(max(0.0, t), self.duration)

    def redraw(self) -> None:
        """Render again at the current time (after new results arrived)."""
        with self._lock:
            self._shown = None

    def close(self) -> None:
        self._stop.set()
        if threading.current_thread() is not self._thread:
            self._thread.join(2.0)

    def _advance(self, elapsed: float) -> float | None:
        with self._lock:
            if self.playing and self.duration > 0:
                self._time += elapsed * self.speed
                if self._time > self.duration:
                    if self.loop:
                        self._time %= self.duration
                    else:
                        self._time, self.playing = self.duration, False
            if self._time == self._shown:
                return None
            self._shown = self._time
            return self._time

    def _tick(self) -> None:
        last = time.perf_counter()
        while not self._stop.wait(self._period):
            now = time.perf_counter()
            t = self._advance(now - last)
            last = now
            if t is not None:
                try:
                    self._render(t)
                except Exception:  # a failed frame must not stop the clock
                    if self._stop.is_set():
                        return
                    log.exception("playback render failed")
