"""The 3D scene of one tab: the PUMA560 at the simulated angles, a translucent ghost at
the desired angles, the tool-point traces, and the playback clock that animates them.

Playback is cheap by construction: when results arrive, `PoseTrack` turns the angles
into the orientation of every moving joint frame on a fixed grid of playback times
(`FRAME_RATE` per simulated second), so a frame is a lookup plus one orientation update
per actuated joint (three for the arm, three for the ghost) sent in one atomic batch. No
forward kinematics runs while the arm plays, and the wrist joints, held at zero, are
placed once. A pose is sent only when some joint moved by `VISIBLE_RAD` since the last
one: every pose makes the browser draw a 3D frame, and the paper's reference moves slowly.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections.abc import Callable

import numpy as np
from viser.extras import ViserUrdf

import assets
from sims import SimulationResult
from sims.joint_poses import held_angles, joint_frames, joint_orientations
from sims.puma560 import tool_positions

log = logging.getLogger(__name__)

TRACE_POINTS = 400  # samples of the tool path drawn per trace
ARM_COLOR = (0.80, 0.82, 0.86)  # a plain material: the meshes' own is metallic, dark unlit
GHOST_COLOR = (0.35, 0.55, 0.95, 0.28)
DESIRED_TRACE_COLOR = (40, 40, 40)
SPEEDS = (1, 2, 5, 10, 20, 50)  # the paper's reference has a ~99 s period
FRAME_RATE = 30.0  # poses per simulated second kept for playback
VISIBLE_RAD = 0.004  # a pose is sent only once some joint moved this much (~2 mm at the tool)
_BUILD_LOCK = threading.Lock()  # ViserUrdf reads the shared model while building


@functools.lru_cache(maxsize=1)
def shared_urdf():
    """The PUMA560 model with its meshes, loaded once: the scenes only read it (their
    poses come from `PoseTrack`, never from the model's own configuration)."""
    return assets.load_urdf()


class JointFrames:
    """The joint frames of a URDF drawn by `ViserUrdf`, posed from joint angles (see
    `sims.joint_poses`: only the actuated frames' orientations move)."""

    def __init__(self, viser_urdf: ViserUrdf):
        self.handles, self.actuated, self.origin_wxyz, self.axes = joint_frames(viser_urdf)
        joints = list(viser_urdf._joint_map_values)
        self.names = [joints[i].name for i in self.actuated]
        self.positions = [np.zeros(3) if joint.origin is None else joint.origin[:3, 3].copy()
                          for joint in joints]

    def orientations(self, angles: np.ndarray) -> np.ndarray:
        """wxyz of the actuated frames for angles (N, n_actuated): array (N, n_actuated, 4)."""
        return joint_orientations(self.origin_wxyz[self.actuated], self.axes, angles)

    def place(self, angles: np.ndarray) -> None:
        """Set every frame (fixed ones included) for one set of actuated angles."""
        wxyz = self.orientations(np.asarray(angles)[None, :])[0]
        moving = dict(zip(self.actuated, wxyz, strict=True))
        for i, handle in enumerate(self.handles):
            handle.position = self.positions[i]
            handle.wxyz = moving.get(i, self.origin_wxyz[i])

    def set_orientations(self, wxyz: np.ndarray) -> None:
        """Set the actuated frames' orientations (n_actuated, 4)."""
        for i, value in zip(self.actuated, wxyz, strict=True):
            self.handles[i].wxyz = value


class PoseTrack:
    """The arm's and the ghost's frame orientations on a grid of playback times."""

    def __init__(self, result: SimulationResult, frames: JointFrames):
        duration = float(result.time[-1]) if len(result.time) else 0.0
        self.times = np.linspace(0.0, duration, max(2, int(duration * FRAME_RATE) + 1))
        n = len(frames.actuated)
        self.angles = np.concatenate([held_angles(result, result.q, self.times, n),
                                      held_angles(result, result.q_des, self.times, n)], axis=1)
        self.arm = frames.orientations(self.angles[:, :n])
        self.ghost = frames.orientations(self.angles[:, n:])

    def frame(self, t: float) -> int:
        return min(int(np.searchsorted(self.times, t)), len(self.times) - 1)


class ArmScene:
    """Scene nodes of one client. Not thread-safe: the session serialises calls."""

    def __init__(self, client):
        self._scene = client.scene
        # What a 3D frame costs decides how interactive the page stays while the arm
        # plays: in software WebGL (headless Chromium, many school laptops) the
        # environment map and fat-line traces took ~40 ms each of a ~185 ms frame, so the
        # arm is lit by the default lights alone, without shadows, and the tool paths are
        # drawn as points.
        self._scene.configure_environment_map(None)
        self._scene.configure_default_lights(cast_shadow=False)
        # Sky above, ground below: lights the arm's sides the way the map did, for less.
        self._scene.add_light_hemisphere("/lights/sky", sky_color=(255, 255, 255),
                                         ground_color=(120, 120, 130), intensity=2.2,
                                         wxyz=(0.7071068, 0.7071068, 0.0, 0.0))
        self._scene.add_grid("/ground", width=2.0, height=2.0, cell_size=0.1,
                             plane="xy", shadow_opacity=0.0)
        with _BUILD_LOCK:
            urdf = shared_urdf()
            self.arm = JointFrames(ViserUrdf(client, urdf, root_node_name="/arm",
                                             mesh_color_override=ARM_COLOR))
            self.ghost = JointFrames(ViserUrdf(client, urdf, root_node_name="/ghost",
                                               mesh_color_override=GHOST_COLOR))
        zero = np.zeros(len(self.arm.actuated))
        self.arm.place(zero)
        self.ghost.place(zero)
        self.track: PoseTrack | None = None
        self._shown_frame: int | None = None
        self._desired_key = None  # the desired path is redrawn only when it changes
        client.camera.position = (1.35, -1.55, 1.25)
        client.camera.look_at = (0.1, 0.0, 0.6)

    def follow(self, result: SimulationResult) -> None:
        """Play this run from now on (its poses are computed here, once)."""
        self.track = PoseTrack(result, self.arm)
        self._shown_frame = None

    def pose_at(self, t: float) -> bool:
        """Put the arm and the ghost where the followed run is at time t; False (and
        nothing sent) if no joint moved visibly since the pose shown."""
        if self.track is None:
            return False
        frame = self.track.frame(t)
        shown = self._shown_frame
        if shown is not None and np.max(np.abs(
                self.track.angles[frame] - self.track.angles[shown])) < VISIBLE_RAD:
            return False
        self._shown_frame = frame
        self.arm.set_orientations(self.track.arm[frame])
        self.ghost.set_orientations(self.track.ghost[frame])
        return True

    def set_traces(self, result: SimulationResult, color: str) -> None:
        """Draw the desired and the actual tool path of one run."""
        rows = slice(None, None, max(1, len(result.time) // TRACE_POINTS))
        desired_key = (result.config.trajectory, result.time[-1], len(result.time))
        if desired_key != self._desired_key:
            self._desired_key = desired_key
            self._trace("/traces/desired", result.q_des[rows], DESIRED_TRACE_COLOR, 0.006)
        self._trace("/traces/actual", result.q[rows], _rgb(color), 0.009)

    def _trace(self, name: str, angles: np.ndarray, rgb: tuple[int, int, int],
               size: float) -> None:
        finite = angles[np.all(np.isfinite(angles), axis=1)]
        if len(finite) >= 2:
            points = tool_positions(finite).astype(np.float32)
            self._scene.add_point_cloud(name, points, rgb, point_size=size,
                                        point_shape="circle", point_shading="flat")


def _rgb(hex_color: str) -> tuple[int, int, int]:
    return tuple(int(hex_color[i : i + 2], 16) for i in (1, 3, 5))


class Playback:
    """The playback clock of one tab. It has no thread: `app.clock.Clock` ticks it.

    Any thread may call `seek`, `redraw` and `touch` and set `playing`, `speed`, `loop`
    and `duration` (plain attributes, read once per tick); the clock's thread is the only
    one that calls `render(t)`, and only when the time moved or a redraw was asked for.

    Args:
        render: draws the tab at a playback time (s).
        busy: says whether the tab's own run is in flight (the clock then draws less).
        on_idle: called when the clock paused the tab because nobody used it.
    """

    def __init__(self, render: Callable[[float], None], *,
                 busy: Callable[[], bool] = lambda: False,
                 on_idle: Callable[[], None] = lambda: None):
        self.render, self.busy, self.on_idle = render, busy, on_idle
        self._lock = threading.Lock()  # guards the clock state below
        self._time = 0.0
        self._shown: float | None = None
        self._ticked = time.perf_counter()
        self.last_interaction = time.monotonic()
        self.rendered_at = -math.inf  # monotonic time of the last rendered frame
        self.duration = 0.0
        self.playing = False
        self.speed = 1.0
        self.loop = True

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

    def touch(self) -> None:
        """Somebody used the tab: it is not idle."""
        self.last_interaction = time.monotonic()

    def advance(self, now: float) -> float | None:
        """Move the clock to wall time `now` (perf_counter); the time to render, or None
        if it did not move and no redraw is due."""
        with self._lock:
            elapsed, self._ticked = now - self._ticked, now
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
