"""Poses of a URDF's joint frames from joint angles, for drawing an arm in viser: the
dashboard's playback (`app.views.scene`) and the replay page (`app.sharing.replay_page`)
share them.

A revolute joint's frame, relative to its parent, is the joint origin followed by a
rotation of the joint angle about the joint axis, so only its orientation moves:
orientations for a whole run are one vectorised quaternion product.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.runtime.viser_compat import drawn_joints
from sims.result import SimulationResult
from sims.robots import Robot


@dataclass(frozen=True)
class JointMap:
    """Which of a robot's joint angles turns each movable joint a URDF's drawing has: its
    actuated joints follow q, the others stand at the robot's locked angles (the
    PUMA560's wrist at zero).

    Attributes:
        columns: per drawn movable joint, the column of q that turns it (-1: locked).
        locked: per drawn movable joint, its angle while locked (rad; 0 where it moves).
    """

    columns: np.ndarray
    locked: np.ndarray

    @property
    def dof(self) -> int:
        """The robot's number of joints (the columns of its q)."""
        return int(self.columns.max()) + 1

    def drawn(self, q: np.ndarray) -> np.ndarray:
        """The drawn joints' angles (N, n_drawn) for the robot's angles q (N, n)."""
        q = np.asarray(q, dtype=float)
        out = np.broadcast_to(self.locked, (len(q), len(self.columns))).copy()
        moving = self.columns >= 0
        out[:, moving] = q[:, self.columns[moving]]
        return out

    def joint_angles(self, drawn: np.ndarray) -> np.ndarray:
        """The robot's angles (N, n) of drawn angles (N, n_drawn)."""
        order = np.argsort(np.where(self.columns >= 0, self.columns, len(self.columns)))
        return np.asarray(drawn)[:, order[: self.dof]]


def joint_map(drawn_names: Sequence[str], robot: Robot) -> JointMap:
    """The map from `robot`'s joints to the movable joints `drawn_names` of its URDF."""
    index = {name: j for j, name in enumerate(robot.joints)}
    missing = [name for name in robot.joints if name not in drawn_names]
    if missing:
        raise ValueError(f"joints {missing} of {robot.name} are not movable joints of its URDF")
    return JointMap(
        np.array([index.get(name, -1) for name in drawn_names], dtype=int),
        np.array([0.0 if name in index else robot.locked.get(name, 0.0) for name in drawn_names]),
    )


def joint_frames(viser_urdf) -> tuple[list, list[int], np.ndarray, np.ndarray]:
    """The frame handles `ViserUrdf` drew, which of them are actuated, their origin
    orientations (wxyz) and the actuated joints' axes (`app.runtime.viser_compat.drawn_joints`)."""
    handles, joints, actuated_names = drawn_joints(viser_urdf)
    actuated = [i for i, joint in enumerate(joints) if joint.name in actuated_names]
    origins = [np.eye(4) if joint.origin is None else joint.origin for joint in joints]
    origin_wxyz = np.array([_matrix_quaternion(o[:3, :3]) for o in origins])
    axes = np.array([np.asarray(joints[i].axis, dtype=float) for i in actuated])
    return handles, actuated, origin_wxyz, axes


def joint_offsets(viser_urdf) -> np.ndarray:
    """The fixed positions (m) of the frames `ViserUrdf` drew relative to their parents,
    in the order of `joint_frames`: array (n_frames, 3). A revolute joint turns its
    frame about its origin, so these never move; ViserUrdf leaves every frame at zero
    until they are set, which stacks all links at the base."""
    return np.array(
        [
            np.zeros(3) if joint.origin is None else joint.origin[:3, 3]
            for joint in drawn_joints(viser_urdf).joints
        ],
        dtype=float,
    )


def joint_orientations(origin_wxyz: np.ndarray, axes: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """wxyz of actuated frames: the joint origin, then the angle about the joint axis.

    Args:
        origin_wxyz: (n_actuated, 4) orientations of the joint origins.
        axes: (n_actuated, 3) unit joint axes.
        angles: (N, n_actuated) joint angles (rad).

    Returns:
        (N, n_actuated, 4) orientations.
    """
    half = 0.5 * np.asarray(angles, dtype=float)[..., None]
    rotation = np.concatenate([np.cos(half), np.sin(half) * axes], axis=-1)
    return _quaternion_product(origin_wxyz, rotation)


def _quaternion_product(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def _matrix_quaternion(r: np.ndarray) -> np.ndarray:
    """wxyz of a rotation matrix (Shepperd's method, the largest pivot)."""
    trace = np.trace(r)
    if trace > 0:
        k = 2.0 * math.sqrt(1.0 + trace)
        return np.array(
            [0.25 * k, (r[2, 1] - r[1, 2]) / k, (r[0, 2] - r[2, 0]) / k, (r[1, 0] - r[0, 1]) / k]
        )
    i = int(np.argmax(np.diag(r)))
    j, l = (i + 1) % 3, (i + 2) % 3
    k = 2.0 * math.sqrt(1.0 + r[i, i] - r[j, j] - r[l, l])
    q = np.zeros(4)
    q[0] = (r[l, j] - r[j, l]) / k
    q[1 + i] = 0.25 * k
    q[1 + j] = (r[j, i] + r[i, j]) / k
    q[1 + l] = (r[l, i] + r[i, l]) / k
    return q


def held_angles(
    result: SimulationResult, angles: np.ndarray, times: np.ndarray, joints: JointMap
) -> np.ndarray:
    """The drawn joints' angles at the playback times (the locked ones at their angles);
    a diverged run holds its last finite pose."""
    rows = np.minimum(np.searchsorted(result.time, times), len(result.time) - 1)
    full = joints.drawn(angles[rows])
    finite = np.all(np.isfinite(full), axis=1)
    return full[np.maximum.accumulate(np.where(finite, np.arange(len(rows)), 0))]


def magnified_angles(
    q: np.ndarray, q_des: np.ndarray, magnification: float, *, max_deviation: float = math.pi
) -> np.ndarray:
    """Angles that show a tracking error k times larger: q_d + k (q - q_d).

    After the first seconds the paper's three controllers' errors are 1e-6 to 1e-2 rad, far
    below what a drawn arm shows; drawn at k = 100 or 1000 they part. The magnified
    deviation is clipped at `max_deviation`: beyond half a turn a drawn angle no longer
    says how large the error is (the start, where e(0) = 0.5 rad, is clipped at k >= 10).

    Args:
        q: joint angles (rad), any shape.
        q_des: desired joint angles (rad), the same shape.
        magnification: k, at least 1.
        max_deviation: largest |k (q - q_d)| drawn (rad).

    Returns:
        The drawn angles (rad), the shape of q.
    """
    if not magnification >= 1.0:
        raise ValueError(f"magnification must be at least 1, got {magnification}")
    deviation = magnification * (np.asarray(q, dtype=float) - q_des)
    return q_des + np.clip(deviation, -max_deviation, max_deviation)
