"""Where a robot stands in the 3D scene: the one-arm camera, the ground and the cells of
the side-by-side grid.

The PUMA560 (both of its robots: one URDF) keeps the framing set by hand for it. Any other
robot is framed from its reach (`sims.robots.kinematics`): the box that holds every point
its tool can reach and its base on the floor, seen whole in a view half as wide as high
(presenter mode's 3D view at 1280x720, `app.views.scene.SIDE_ASPECT`); a planar arm (all
joint axes parallel) is seen face on, any other from the PUMA560's side.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import assets
from sims.robots import Robot, kinematics

Point = tuple[float, float, float]

NARROWEST_ASPECT = 0.5  # width over height of the narrowest 3D view framed for
FRAMED_MARGIN = 1.1  # the framed size over what the robot's box needs
# The PUMA560's camera direction (from the look-at point), used for arms that are not planar.
OBLIQUE = np.array((1.25, -1.55, 0.65))
# A planar arm seen face on, from a little to its side and above.
FACE_ON_TURN, FACE_ON_ELEVATION = math.radians(15.0), math.radians(10.0)
PLANAR_DEPTH = 0.1  # of its reach: how deep a planar arm's box is across its plane
ASSUMED_FOV = math.radians(75.0)  # three.js's default vertical field of view


@dataclass(frozen=True)
class Staging:
    """How the scene shows one robot.

    Attributes:
        camera: the one-arm view's camera (position, look at), m.
        ground: the side (m) of the square ground grid, and its cell.
        ground_cell: the ground grid's cell (m).
        label_height: the magnification label's height over the base (m).
        side_cell: width (x) and height (z) of a cell of the side-by-side grid (m): what
            the arm may cover, and its label under it.
        side_cell_middle: the middle of what the arm may cover, over its base (m).
        side_floor: the side of each side-by-side arm's own floor (m), and its cell.
        side_floor_cell: that floor's cell (m).
        side_label_position: where a side-by-side arm's label stands, from its base (m).
    """

    camera: tuple[Point, Point]
    ground: float
    ground_cell: float
    label_height: float
    side_cell: tuple[float, float]
    side_cell_middle: float
    side_floor: float
    side_floor_cell: float
    side_label_position: Point


# Side by side, a cell holds whatever a PUMA560 drawn at x1000 reaches (0.9 m around the
# shoulder) and its label.
PUMA_STAGING = Staging(
    camera=((1.35, -1.55, 1.25), (0.1, 0.0, 0.6)),
    ground=2.0,
    ground_cell=0.1,
    label_height=1.3,  # just over the shoulder
    side_cell=(2.0, 2.3),
    side_cell_middle=0.7,
    side_floor=1.6,
    side_floor_cell=0.2,
    side_label_position=(0.0, -0.2, -0.2),  # under its floor's front
)


def is_puma(robot: Robot) -> bool:
    """Whether the robot is drawn from the PUMA560's URDF (3 or 6 joints)."""
    return _resolved(robot.urdf) == _resolved(assets.URDF_PATH)


@functools.cache
def _resolved(path: Path) -> Path:
    """`path.resolve()`, once a path: its 13 system calls each let go of the interpreter's
    lock, and every tab's build asks (under a room of tabs, a wait for the lock each)."""
    return path.resolve()


def reach_box(robot: Robot) -> tuple[np.ndarray, np.ndarray]:
    """The corners (low, high) of a box that holds every point the tool can reach (a
    sphere about joint 1 of radius the chain's length; a planar arm's disc) and the base
    down to the floor."""
    joints = kinematics.joint_positions(robot, np.zeros((1, robot.dof)))[0]
    shoulder = joints[0]
    reach = float(np.sum(np.linalg.norm(np.diff(joints, axis=0), axis=1)))
    half = np.full(3, reach)
    normal = _planar_axis(robot)
    if normal is not None:
        flat = np.abs(normal) > 1.0 - 1e-9  # a disc across a world axis: thin along it
        half[flat] = PLANAR_DEPTH * reach
    low, high = shoulder - half, shoulder + half
    low[2] = min(low[2], 0.0)
    return low, high


def _planar_axis(robot: Robot) -> np.ndarray | None:
    """The common world direction of every joint axis at zero, None if they differ."""
    poses = kinematics.body_poses(robot, np.zeros((1, robot.dof)))[0]
    axes = np.array([pose[:3, :3] @ axis for pose, axis in zip(poses, robot.chain.axis)])
    if all(abs(abs(float(a @ axes[0])) - 1.0) < 1e-9 for a in axes):
        return axes[0]
    return None


def camera_direction(robot: Robot) -> np.ndarray:
    """The unit direction from the framed box's centre to the camera: a planar arm in a
    vertical plane face on (from the -y side, as the PUMA560 is seen), a little from its
    side and above; any other arm from the PUMA560's side."""
    normal = _planar_axis(robot)
    if normal is None or abs(normal[2]) > 0.5:
        return OBLIQUE / np.linalg.norm(OBLIQUE)
    front = normal if normal[1] <= 0 else -normal
    side = np.cross((0.0, 0.0, 1.0), front)
    side /= np.linalg.norm(side)
    direction = front + math.tan(FACE_ON_TURN) * side
    direction[2] += math.tan(FACE_ON_ELEVATION)
    return direction / np.linalg.norm(direction)


def fitted_camera(
    low: np.ndarray, high: np.ndarray, direction: np.ndarray, fov: float = ASSUMED_FOV
) -> tuple[Point, Point]:
    """The camera (position, look at) on `direction` from the box's centre that shows the
    whole box in a view `NARROWEST_ASPECT` wide of vertical field of view `fov`."""
    centre = (low + high) / 2
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)])
    points = low + corners * (high - low) - centre
    forward = -direction
    right = np.cross(forward, (0.0, 0.0, 1.0))
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_v = math.tan(fov / 2)
    tan_h = NARROWEST_ASPECT * tan_v
    # Each corner in view: its offset across over its distance ahead within the half angles.
    distance = 0.0
    for point in points:
        ahead = point @ forward
        distance = max(
            distance,
            abs(point @ right) * FRAMED_MARGIN / tan_h - ahead,
            abs(point @ up) * FRAMED_MARGIN / tan_v - ahead,
        )
    position = centre + distance * direction
    return tuple(map(float, position)), tuple(map(float, centre))


def _nice(x: float) -> float:
    """The smallest 1, 2 or 5 x 10^k at or above x > 0."""
    power = 10.0 ** math.floor(math.log10(x))
    return next(m * power for m in (1.0, 2.0, 5.0, 10.0) if m * power >= x * (1 - 1e-12))


def staging(robot: Robot) -> Staging:
    """How the scene shows `robot` (`PUMA_STAGING` for the PUMA560's URDF)."""
    if is_puma(robot):
        return PUMA_STAGING
    low, high = reach_box(robot)
    width = float(max(high[0] - low[0], high[1] - low[1]))
    height = float(high[2] - low[2])
    scale = width / 1.8  # the PUMA560's box is 1.8 m wide: its hand-set sizes, scaled
    ground = 2.0 * math.ceil(width * FRAMED_MARGIN / 2.0)
    return Staging(
        camera=fitted_camera(low, high, camera_direction(robot)),
        ground=ground,
        ground_cell=_nice(ground / 20.0),
        label_height=float(high[2]) + 0.05 * height,
        side_cell=(width * 2.0 / 1.8, height * 1.35 + 0.25 * scale),
        side_cell_middle=float((low[2] + high[2]) / 2),
        side_floor=width * 1.6 / 1.8,
        side_floor_cell=_nice(width / 9.0),
        side_label_position=(0.0, -0.2 * scale, -0.2 * scale),
    )
