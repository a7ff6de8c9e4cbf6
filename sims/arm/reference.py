"""Reference trajectories of n joints: the kinds of `sims.trajectories`, and the robot's
own (its sidecar's [reference]: Eq. 46 on every joint, or a sum of exponentials).

`pack` lays a config's trajectory out as (rows, n): rows 0-5 as `sims.trajectories.pack`
does for three joints; for the robot's exponentials, row 6 holds the offsets and each
exponential k two rows more, its rate (on every column) and its weights per joint.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims import trajectories
from sims.config import Trajectory
from sims.robots import Robot

EXPONENTIALS = 3  # the kernel's code of a robot's own sum of exponentials
_OFFSET_ROW = 6


def pack(trajectory: Trajectory, robot: Robot) -> tuple[int, np.ndarray]:
    """Kind code and the (rows, n) parameter array of `trajectory` on `robot`."""
    n = robot.dof
    params = np.zeros((6, n))
    params[0], params[1], params[2] = trajectory.amplitude, trajectory.period, trajectory.offset
    params[3], params[4] = trajectory.start, trajectory.goal
    params[5, 0] = trajectory.move_time
    if trajectory.kind != "robot":
        return trajectories.KINDS[trajectory.kind], params
    own = robot.reference
    if own.kind == "paper":
        return trajectories.PAPER, params
    rows = [own.offset]
    for k, rate in enumerate(own.rates):
        rows += [np.full(n, rate), own.weights[:, k]]
    return EXPONENTIALS, np.vstack([params, *rows])


@njit(cache=True, inline="always")
def reference_into(
    kind: int, params: np.ndarray, t: float, q: np.ndarray, qd: np.ndarray, qdd: np.ndarray
) -> None:
    """The desired angles, rates and accelerations of every joint at t, into q, qd, qdd."""
    n = q.shape[0]
    if kind == trajectories.PAPER:  # Eq. (46), the same on every joint: evaluated once
        first = trajectories._joint_reference(kind, params, t, 0)
        for joint in range(n):
            q[joint], qd[joint], qdd[joint] = first
        return
    if kind != EXPONENTIALS:
        for joint in range(n):
            q[joint], qd[joint], qdd[joint] = trajectories._joint_reference(kind, params, t, joint)
        return
    for joint in range(n):
        q[joint], qd[joint], qdd[joint] = params[_OFFSET_ROW, joint], 0.0, 0.0
    for row in range(_OFFSET_ROW + 1, params.shape[0], 2):
        rate = params[row, 0]  # every joint's
        decay = np.exp(-rate * t)  # once for all joints
        for joint in range(n):
            term = params[row + 1, joint] * decay
            q[joint] += term
            qd[joint] -= rate * term
            qdd[joint] += rate * rate * term


@njit(cache=True, inline="always")
def reference_rows(kind: int, params: np.ndarray, t: float, desired: np.ndarray) -> None:
    """`reference_into` into the rows of one (3, n) array: q_des, qd_des, qdd_des."""
    reference_into(kind, params, t, desired[0], desired[1], desired[2])
