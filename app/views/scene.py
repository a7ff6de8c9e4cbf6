"""The 3D scene of one tab: the robot at the simulated angles, a translucent ghost at the
desired angles, the tool-point traces, and the playback clock that animates them. The
robot is drawn from its URDF (`sims.robots.Robot.urdf`) and framed by `app.views.staging`;
`ArmScene.set_robot` switches to another one.

Playback is cheap by construction: when results arrive, `PoseTrack` turns the angles
into the orientation of every moving joint frame on a fixed grid of playback times
(`FRAME_RATE` per simulated second), so a frame is a lookup plus one orientation update
per joint that turned (viser sends a pose only when it changed), for the arm and the
ghost, in one atomic batch. No forward kinematics runs while the arm plays; the joints a
robot does not actuate (the 3-DOF PUMA560's wrist) stand at its locked angles. A pose is
sent only when some joint moved by `VISIBLE_RAD` since the last one: every pose makes the
browser draw a 3D frame, and the paper's reference moves slowly.

The same holds for the other views (`ArmScene.show`, `ArmScene.teach`): the arms side by
side (a grid facing the camera, `side_grid`) are built once per tab and robot from the
model already loaded and then only posed (each arm sent only when it moved visibly), a
magnified error is one more `PoseTrack` of the drawn angles q_d + k (q - q_d), and
teaching poses the arm at the angles given, no run involved.
"""

from __future__ import annotations

import functools
import logging
import math
import threading
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

import numpy as np

import assets
from app.runtime.viser_compat import SharedMeshUrdf, drawn_joints
from app.views import per_run
from app.views.joint_poses import (
    JointMap,
    held_angles,
    joint_frames,
    joint_map,
    joint_offsets,
    joint_orientations,
    magnified_angles,
)
from app.views.plots import COLORS
from app.views.staging import PUMA_STAGING, Staging, staging
from sims import CONTROLLER_NAMES, CONTROLLERS, SimulationResult, robots
from sims.controllers import TABLE
from sims.robots import Robot
from sims.robots.kinematics import tool_positions

log = logging.getLogger(__name__)

TRACE_POINTS = 400  # samples of the tool path drawn per trace
# A plain material for every robot: the PUMA560's meshes' own is metallic, dark unlit, and
# so are the URDF colours of the planar arm's boxes.
ARM_COLOR = (0.80, 0.82, 0.86)
GHOST_COLOR = (0.35, 0.55, 0.95, 0.28)
DESIRED_TRACE_COLOR = (40, 40, 40)
SPEEDS = (1, 2, 5, 10, 20, 50)  # the paper's reference has a ~99 s period
FRAME_RATE = 30.0  # poses per simulated second kept for playback
VISIBLE_RAD = 0.004  # a pose is sent only once some joint moved this much (~2 mm at the tool)
ONE_ARM, SIDE_BY_SIDE = "one arm", "side by side"
LAYOUTS = (ONE_ARM, SIDE_BY_SIDE)
# Side by side, the arms stand in a grid that faces the camera, all at the same depth, so
# each is seen whole and the same size: columns across the view, rows one above the other,
# each arm on a floor of its own with its label under it; a cell of the grid is the
# robot's (`app.views.staging.Staging.side_cell`).
# The narrowest view the grid is framed for, width over height: presenter mode's 3D view
# at 1280x720 is 0.54, the 3D view at 1600x1000 0.59 (tests/test_app_fit.py).
SIDE_ASPECT = 0.5
SIDE_ELEVATION = math.radians(12.0)  # the camera a little above, to see the floors
SIDE_MARGIN = 1.15  # the framed height over what the grid needs: room for the labels
_BUILD_LOCK = threading.Lock()  # the arms read the shared model while building


def load_urdf(path: Path = assets.URDF_PATH):
    """A robot's URDF (the PUMA560's by default) with its meshes, as yourdfpy reads it."""
    if path == assets.URDF_PATH:
        return assets.load_urdf()
    import yourdfpy

    return yourdfpy.URDF.load(
        str(path),
        build_scene_graph=True,
        load_meshes=True,
        filename_handler=partial(yourdfpy.filename_handler_magic, dir=str(path.parent)),
    )


@functools.lru_cache(maxsize=4)
def shared_urdf(path: Path = assets.URDF_PATH):
    """`load_urdf`, once per file for every tab: the scenes only read it (under
    `_BUILD_LOCK`; their poses come from `PoseTrack`, never from the model's own
    configuration)."""
    return load_urdf(path)


class JointFrames:
    """The joint frames of a URDF drawn by `ViserUrdf`, posed from joint angles (see
    `app.views.joint_poses`: only the movable frames' orientations move).

    Args:
        viser_urdf: the drawn URDF.
        robot: the robot it draws (default: the PUMA560), which says which of its joints
            follow the angles and where the others are locked.
    """

    def __init__(self, viser_urdf: SharedMeshUrdf, robot: Robot | None = None):
        self.handles, self.actuated, self.origin_wxyz, self.axes = joint_frames(viser_urdf)
        joints = drawn_joints(viser_urdf).joints
        self.names = [joints[i].name for i in self.actuated]
        self.positions = joint_offsets(viser_urdf)
        self.map: JointMap = joint_map(self.names, robot or robots.get(robots.DEFAULT))
        # What a run's poses depend on (`PoseTrack.of`): the same for every tab drawing
        # this robot.
        self.key = (
            tuple(self.names),
            *(a.tobytes() for a in (self.origin_wxyz[self.actuated], self.axes)),
            *(a.tobytes() for a in (self.map.columns, self.map.locked)),
        )

    def orientations(self, angles: np.ndarray) -> np.ndarray:
        """wxyz of the movable frames for their angles (N, n_movable): (N, n_movable, 4)."""
        return joint_orientations(self.origin_wxyz[self.actuated], self.axes, angles)

    def pose_of(self, q: np.ndarray) -> np.ndarray:
        """wxyz (n_movable, 4) of the movable frames for the robot's joint angles q (n,)."""
        return self.orientations(self.map.drawn(np.asarray(q, dtype=float)[None, :]))[0]

    def place(self, q: np.ndarray) -> None:
        """Set every frame (fixed ones included) for the robot's joint angles q (n,)."""
        moving = dict(zip(self.actuated, self.pose_of(q), strict=True))
        for i, handle in enumerate(self.handles):
            handle.position = self.positions[i]
            handle.wxyz = moving.get(i, self.origin_wxyz[i])

    def set_orientations(self, wxyz: np.ndarray) -> None:
        """Set the movable frames' orientations (n_movable, 4)."""
        for i, value in zip(self.actuated, wxyz, strict=True):
            self.handles[i].wxyz = value


class PoseTrack:
    """The arm's and the ghost's frame orientations on a grid of playback times.

    Args:
        result: the run to play.
        frames: the joint frames the orientations are for.
        magnification: k of `app.views.joint_poses.magnified_angles`: the arm is drawn at
            q_d + k (q - q_d); 1 draws the simulated angles.
    """

    def __init__(self, result: SimulationResult, frames: JointFrames, magnification: float = 1.0):
        duration = float(result.time[-1]) if len(result.time) else 0.0
        self.times = np.linspace(0.0, duration, max(2, int(duration * FRAME_RATE) + 1))
        n = len(frames.actuated)
        self.actual = held_angles(result, result.q, self.times, frames.map)
        desired = held_angles(result, result.q_des, self.times, frames.map)
        drawn = (
            self.actual
            if magnification == 1.0
            else magnified_angles(self.actual, desired, magnification)
        )
        self.angles = np.concatenate([drawn, desired], axis=1)  # the arm's, then the ghost's
        self.arm = frames.orientations(self.angles[:, :n])
        self.ghost = frames.orientations(self.angles[:, n:])

    @classmethod
    def of(cls, result: SimulationResult, frames: JointFrames, magnification: float) -> PoseTrack:
        """The track of `result` on `frames`, made once for every tab that plays it (a
        room's tabs all play the cache's first run; `app.views.per_run`)."""
        return per_run.once(
            result,
            ("poses", frames.key, magnification),
            lambda: cls(result, frames, magnification).frozen(),
        )

    def frozen(self) -> PoseTrack:
        """This track with its arrays read only (tabs share it)."""
        for values in (self.times, self.actual, self.angles, self.arm, self.ghost):
            values.flags.writeable = False
        return self

    def frame(self, t: float) -> int:
        return min(int(np.searchsorted(self.times, t)), len(self.times) - 1)

    def moved(self, frame: int, shown: int | None, columns: slice = slice(None)) -> bool:
        """Whether some drawn joint turned by `VISIBLE_RAD` between two frames."""
        return shown is None or bool(
            np.max(np.abs(self.angles[frame, columns] - self.angles[shown, columns])) >= VISIBLE_RAD
        )


def joint_limits(robot: Robot) -> np.ndarray:
    """The URDF's position limits of the robot's joints (rad): array (n, 2), lower then
    upper; half a turn either way for a continuous joint."""
    lower = np.where(np.isfinite(robot.chain.lower), robot.chain.lower, -math.pi)
    upper = np.where(np.isfinite(robot.chain.upper), robot.chain.upper, math.pi)
    return np.column_stack([lower, upper])


class SideArm:
    """One controller's arm of the side-by-side view, built once per tab and robot."""

    def __init__(self, root, viser_urdf: SharedMeshUrdf, frames: JointFrames, floor, label):
        self.root, self.viser_urdf, self.frames = root, viser_urdf, frames
        self.floor, self.label = floor, label
        self.track: PoseTrack | None = None
        self.shown_frame: int | None = None

    def remove(self) -> None:
        """Take the arm out of the scene (another robot is shown): its root, and with it
        everything under it."""
        self.root.remove()


class ArmScene:
    """Scene nodes of one client. Not thread-safe: the session serialises calls.

    It draws one of three things: the followed run's arm with a ghost at the reference
    (`ONE_ARM`), the arms of the controllers whose runs it follows side by side
    (`SIDE_BY_SIDE`, one per controller, each built on first use from the meshes already
    loaded, then shown and hidden), or, while
    teaching, the arm alone at angles set by hand. Either layout may magnify the
    tracking error (`show(magnification=k)`).

    Args:
        client: the tab's viser client.
        robot: the robot drawn first (default: the PUMA560); `set_robot` changes it.
    """

    def __init__(self, client, robot: Robot | None = None):
        self._client = client
        self._scene = client.scene
        self.robot = robot or robots.get(robots.DEFAULT)
        self.staging: Staging = staging(self.robot)
        # What a 3D frame costs decides how interactive the page stays while the arm
        # plays: in software WebGL (headless Chromium, many school laptops) the
        # environment map and fat-line traces took ~40 ms each of a ~185 ms frame, so the
        # arm is lit by the default lights alone, without shadows, and the tool paths are
        # drawn as points.
        self._scene.configure_environment_map(None)
        self._scene.configure_default_lights(cast_shadow=False)
        # Sky above, ground below: lights the arm's sides the way the map did, for less.
        self._scene.add_light_hemisphere(
            "/lights/sky",
            sky_color=(255, 255, 255),
            ground_color=(120, 120, 130),
            intensity=2.2,
            wxyz=(0.7071068, 0.7071068, 0.0, 0.0),
        )
        self._grid = self._add_ground()
        # Parents of what the layouts show and hide (ViserUrdf makes no root node).
        self._roots = {
            name: self._scene.add_frame(name, show_axes=False)
            for name in ("/arm", "/ghost", "/traces")
        }
        self._build_arm_and_ghost()
        self._label = self._scene.add_label(
            "/arm/label",
            "",
            position=(0.0, 0.0, self.staging.label_height),
            visible=False,
            anchor="bottom-center",
        )
        self.track: PoseTrack | None = None
        self._shown_frame: int | None = None
        self._desired_key = None  # the desired path is redrawn only when it changes
        self._followed: SimulationResult | None = None
        self._runs: dict[str, SimulationResult] = {}
        self.side: dict[str, SideArm] = {}
        self.layout = ONE_ARM
        self.magnification = 1.0
        self.teaching = False
        self._set_camera(ONE_ARM)

    def _add_ground(self):
        size = self.staging.ground
        return self._scene.add_grid(
            "/ground",
            width=size,
            height=size,
            cell_size=self.staging.ground_cell,
            plane="xy",
            shadow_opacity=0.0,
        )

    def _build_arm_and_ghost(self) -> None:
        """The arm and its ghost from the robot's URDF, at its initial pose's locked angles."""
        with _BUILD_LOCK:
            urdf = shared_urdf(self.robot.urdf)
            self._arm_urdf = SharedMeshUrdf(
                self._client, urdf, root_node_name="/arm", mesh_color_override=ARM_COLOR
            )
            self._ghost_urdf = SharedMeshUrdf(
                self._client, urdf, root_node_name="/ghost", mesh_color_override=GHOST_COLOR
            )
        self.arm = JointFrames(self._arm_urdf, self.robot)
        self.ghost = JointFrames(self._ghost_urdf, self.robot)
        zero = np.zeros(self.robot.dof)
        self.arm.place(zero)
        self.ghost.place(zero)

    def set_robot(self, robot: Robot) -> bool:
        """Draw `robot` from now on (its URDF, framing and locked joints); the runs
        followed so far are forgotten until the next `follow`. False if it is the robot
        drawn already."""
        if _same_robot(robot, self.robot):
            return False
        same_urdf = robot.urdf == self.robot.urdf
        self.robot, self.staging = robot, staging(robot)
        for side in self.side.values():
            side.remove()
        self.side = {}
        if same_urdf:
            self.arm = JointFrames(self._arm_urdf, robot)
            self.ghost = JointFrames(self._ghost_urdf, robot)
            zero = np.zeros(robot.dof)
            self.arm.place(zero)
            self.ghost.place(zero)
        else:
            # The drawn URDF's root and everything under it (`ViserUrdf.remove` removes
            # node by node, warning of each child its parent took along).
            for root in ("/arm", "/ghost"):
                self._scene.remove_by_name(f"{root}/visual")
            self._build_arm_and_ghost()
            self._grid.remove()
            self._grid = self._add_ground()
        self._scene.remove_by_name("/traces/desired")
        self._scene.remove_by_name("/traces/actual")
        self._label.position = (0.0, 0.0, self.staging.label_height)
        self.track, self._followed, self._runs, self._desired_key = None, None, {}, None
        self._forget_shown()
        self._show_layout()
        self._set_camera(self.layout)
        return True

    def follow(
        self, result: SimulationResult, *, runs: dict[str, SimulationResult] | None = None
    ) -> None:
        """Play this run from now on (its poses are computed here, once).

        Args:
            result: the run the arm and the ghost follow (of the robot drawn).
            runs: every controller's run, for the side-by-side arms.
        """
        self._followed, self._runs = result, dict(runs or {})
        arms_before = len(self.side_names)
        self._retrack()
        if self.layout == SIDE_BY_SIDE:
            self._show_layout()
            if len(self.side_names) != arms_before:
                self._set_camera(SIDE_BY_SIDE)

    @property
    def side_names(self) -> tuple[str, ...]:
        """The controllers whose arms stand side by side: those of the runs followed (the
        paper's three before any), in TABLE's order."""
        named = [row.name for row in TABLE if row.name in self._runs]
        return tuple(named) or CONTROLLERS

    def show(self, *, layout: str | None = None, magnification: float | None = None) -> None:
        """Switch the layout (`ONE_ARM`, `SIDE_BY_SIDE`) or the error magnification k
        (the arms drawn at q_d + k (q - q_d)); the next `pose_at` draws the new poses."""
        if layout is not None and layout not in LAYOUTS:
            raise ValueError(f"layout must be one of {LAYOUTS}, got {layout!r}")
        if magnification is not None and not magnification >= 1.0:
            raise ValueError(f"magnification must be at least 1, got {magnification}")
        camera = layout is not None and layout != self.layout
        if layout is not None:
            self.layout = layout
        if magnification is not None:
            self.magnification = float(magnification)
        self._retrack()
        self._show_layout()
        if camera:
            self._set_camera(self.layout)

    def angles_at(self, t: float) -> np.ndarray:
        """The followed run's simulated joint angles at playback time t (rad, one per
        joint of the robot); zeros before the first run."""
        if self.track is None:
            return np.zeros(self.robot.dof)
        return self.arm.map.joint_angles(self.track.actual[[self.track.frame(t)]])[0]

    def teach(self, angles: np.ndarray) -> None:
        """Pose the arm alone at these joint angles (rad, one per joint of the robot; the
        locked joints at their angles) until `end_teach`; the playback does not move it
        meanwhile."""
        if not self.teaching:
            self.teaching = True
            self._show_layout()
        with self._client.atomic():
            self.arm.set_orientations(self.arm.pose_of(angles))

    def end_teach(self) -> None:
        """Back to the playback: the next `pose_at` draws the run again."""
        self.teaching = False
        self._show_layout()
        self._forget_shown()

    def pose_at(self, t: float) -> bool:
        """Put the arms where their runs are at time t; False (and nothing sent) if no
        drawn joint moved visibly since the poses shown, or while teaching."""
        if self.teaching:
            return False
        if self.layout == SIDE_BY_SIDE:
            moved = [self._pose_side(side, t) for side in self.side.values()]
            return any(moved)
        if self.track is None:
            return False
        frame = self.track.frame(t)
        if not self.track.moved(frame, self._shown_frame):
            return False
        self._shown_frame = frame
        self.arm.set_orientations(self.track.arm[frame])
        self.ghost.set_orientations(self.track.ghost[frame])
        return True

    def _pose_side(self, side: SideArm, t: float) -> bool:
        if side.track is None:
            return False
        frame = side.track.frame(t)
        n = len(side.frames.actuated)
        if not side.track.moved(frame, side.shown_frame, slice(0, n)):
            return False
        side.shown_frame = frame
        side.frames.set_orientations(side.track.arm[frame])
        return True

    def _retrack(self) -> None:
        """Poses for the followed run and, when side by side, for every run."""
        if self.layout == SIDE_BY_SIDE:
            self._build_side_arms()
        k = self.magnification
        self.track = None if self._followed is None else PoseTrack.of(self._followed, self.arm, k)
        for name, side in self.side.items():
            run = self._runs.get(name) if self.layout == SIDE_BY_SIDE else None
            side.track = None if run is None else PoseTrack.of(run, side.frames, k)
        self._forget_shown()

    def _forget_shown(self) -> None:
        self._shown_frame = None
        for side in self.side.values():
            side.shown_frame = None

    def _build_side_arms(self) -> None:
        """The arms of the side-by-side controllers not built yet (each once per tab and
        robot), from the model already loaded."""
        missing = [name for name in self.side_names if name not in self.side]
        if not missing:
            return
        stage = self.staging
        with _BUILD_LOCK:
            urdf = shared_urdf(self.robot.urdf)
            for name in missing:
                root_name = f"/side/{name}"
                root = self._scene.add_frame(root_name, show_axes=False, visible=False)
                viser_urdf = SharedMeshUrdf(
                    self._client,
                    urdf,
                    root_node_name=root_name,
                    mesh_color_override=_tint(COLORS[name]),
                )
                frames = JointFrames(viser_urdf, self.robot)
                frames.place(np.zeros(self.robot.dof))
                floor = self._scene.add_grid(
                    f"{root_name}/floor",
                    width=stage.side_floor,
                    height=stage.side_floor,
                    cell_size=stage.side_floor_cell,
                    plane="xy",
                    shadow_opacity=0.0,
                )
                label = self._scene.add_label(
                    f"{root_name}/label",
                    CONTROLLER_NAMES[name],
                    position=stage.side_label_position,
                    anchor="top-center",
                )
                self.side[name] = SideArm(root, viser_urdf, frames, floor, label)

    def _show_layout(self) -> None:
        side_by_side = self.layout == SIDE_BY_SIDE and not self.teaching
        one = not side_by_side
        self._roots["/arm"].visible = one
        self._roots["/ghost"].visible = one and not self.teaching
        self._roots["/traces"].visible = one
        names = self.side_names
        self._grid.visible = one  # side by side, each arm stands on a floor of its own
        magnified = "" if self.magnification == 1.0 else f"error x{self.magnification:g}"
        self._label.text = magnified
        self._label.visible = one and not self.teaching and bool(magnified)
        for name, side in self.side.items():
            side.root.visible = side_by_side and name in names
            if name in names:
                side.root.position = side_offset(names.index(name), len(names), self.staging)
            side.label.text = ", ".join(filter(None, (CONTROLLER_NAMES[name], magnified)))

    def _set_camera(self, layout: str) -> None:
        position, look_at = (
            side_camera(len(self.side_names), self._client.camera.fov, self.staging)
            if layout == SIDE_BY_SIDE
            else self.staging.camera
        )
        self._client.camera.position = position
        self._client.camera.look_at = look_at

    def set_traces(self, result: SimulationResult, color: str) -> None:
        """Draw the desired and the actual tool path of one run."""
        desired_key = (result.config.trajectory, result.time[-1], len(result.time))
        if desired_key != self._desired_key:
            self._desired_key = desired_key
            self._trace("/traces/desired", result, "q_des", DESIRED_TRACE_COLOR, 0.006)
        self._trace("/traces/actual", result, "q", _rgb(color), 0.009)

    def _trace(
        self,
        name: str,
        result: SimulationResult,
        angles: str,
        rgb: tuple[int, int, int],
        size: float,
    ) -> None:
        points = tool_path(self.robot, result, angles)
        if points is not None:
            self._scene.add_point_cloud(
                name, points, rgb, point_size=size, point_shape="circle", point_shading="flat"
            )


def tool_path(robot: Robot, result: SimulationResult, angles: str) -> np.ndarray | None:
    """The tool's positions (float32, (N, 3), read only) along `TRACE_POINTS` samples of
    the run's angles `angles` ("q" or "q_des") on `robot`; None below two finite samples.
    Made once for every tab that draws the run (`app.views.per_run`)."""

    def make() -> np.ndarray | None:
        rows = slice(None, None, max(1, len(result.time) // TRACE_POINTS))
        sampled = getattr(result, angles)[rows]
        finite = sampled[np.all(np.isfinite(sampled), axis=1)]
        if len(finite) < 2:
            return None
        points = tool_positions(robot, finite).astype(np.float32)
        points.flags.writeable = False  # tabs share it
        return points

    return per_run.once(result, ("tool path", angles, robot.name, str(robot.urdf)), make)


def side_grid(count: int, stage: Staging = PUMA_STAGING) -> tuple[int, int]:
    """(columns, rows) of the side-by-side grid of `count` arms: the one that needs the
    least framed height in a view of `SIDE_ASPECT` (for the PUMA560: one column of up to
    three, two columns of four or five)."""
    width, height = stage.side_cell

    def framed_height(columns: int) -> float:
        rows = -(-count // columns)
        return max(rows * height, columns * width / SIDE_ASPECT)

    columns = min(range(1, max(count, 1) + 1), key=framed_height)
    return columns, -(-count // columns)


def side_offset(
    index: int, count: int, stage: Staging = PUMA_STAGING
) -> tuple[float, float, float]:
    """Where (m) the base of arm `index` of `count` stands: in TABLE's order along each
    row from the top left, a shorter last row centred, the bottom row on the ground."""
    columns, rows = side_grid(count, stage)
    row, column = divmod(index, columns)
    in_row = min(columns, count - row * columns)
    width, height = stage.side_cell
    return ((column - (in_row - 1) / 2) * width, 0.0, (rows - 1 - row) * height)


def side_camera(
    count: int, fov: float, stage: Staging = PUMA_STAGING
) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The side-by-side camera (position, look at) for `count` arms in a view of vertical
    field of view `fov` (rad): a little above the grid's middle, framing all of it in a
    view at least `SIDE_ASPECT` wide."""
    columns, rows = side_grid(count, stage)
    width, height = stage.side_cell
    framed = SIDE_MARGIN * max(rows * height, columns * width / SIDE_ASPECT)
    distance = framed / 2 / math.tan(fov / 2)
    look_at = (0.0, 0.0, (rows - 1) * height / 2 + stage.side_cell_middle)
    position = (
        0.0,
        -distance * math.cos(SIDE_ELEVATION),
        look_at[2] + distance * math.sin(SIDE_ELEVATION),
    )
    return position, look_at


def _tint(hex_color: str) -> tuple[float, float, float]:
    """A controller's colour, lightened halfway to the arm's so the shading still shows."""
    return tuple(0.5 * c / 255.0 + 0.5 * a for c, a in zip(_rgb(hex_color), ARM_COLOR, strict=True))


def _same_robot(a: Robot, b: Robot) -> bool:
    """Whether two robots are drawn alike: one URDF, the same joints moving and locked."""
    return (a.name, a.urdf, a.joints, a.locked) == (b.name, b.urdf, b.joints, b.locked)


def _rgb(hex_color: str) -> tuple[int, int, int]:
    return tuple(int(hex_color[i : i + 2], 16) for i in (1, 3, 5))


class Playback:
    """The playback clock of one tab. It has no thread: `app.views.clock.Clock` ticks it.

    Any thread may call `seek`, `redraw` and `touch` and set `playing`, `speed`, `loop`
    and `duration` (plain attributes, read once per tick); the clock's thread is the only
    one that calls `render(t)`, and only when the time moved or a redraw was asked for.

    Args:
        render: draws the tab at a playback time (s).
        busy: says whether the tab's own run is in flight (the clock then draws less).
        on_idle: called when the clock paused the tab because nobody used it.
    """

    def __init__(
        self,
        render: Callable[[float], None],
        *,
        busy: Callable[[], bool] = lambda: False,
        on_idle: Callable[[], None] = lambda: None,
    ):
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
