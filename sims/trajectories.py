"""Reference joint trajectories with exact first and second derivatives."""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.config import Trajectory
from sims.plumbing.vector3 import Vec

PAPER, POINT_TO_POINT, SINUSOID = 0, 1, 2
KINDS = {"paper": PAPER, "point_to_point": POINT_TO_POINT, "sinusoid": SINUSOID}
KINDS["robot"] = PAPER  # the robot's own reference: the PUMA560's is Eq. (46) (`sims.arm`)
PAPER_RATE = 1.0 / (5.0 * np.pi)  # Eq. (46): argument t / (5 pi)


def pack(trajectory: Trajectory) -> tuple[int, np.ndarray]:
    """Kind code and a (6, 3) parameter array: amplitude, period, offset, start, goal,
    and the move time in row 5."""
    params = np.zeros((6, 3))
    params[0], params[1], params[2] = trajectory.amplitude, trajectory.period, trajectory.offset
    params[3], params[4] = trajectory.start, trajectory.goal
    params[5, 0] = trajectory.move_time
    return KINDS[trajectory.kind], params


@njit(cache=True)
def _joint_reference(kind: int, params: np.ndarray, t: float, joint: int):
    if kind == PAPER:
        # Eq. (46): sin(t/(5 pi) + pi/2) - 1 = cos(t/(5 pi)) - 1 on every joint.
        phase = t * PAPER_RATE
        return (
            np.cos(phase) - 1.0,
            -PAPER_RATE * np.sin(phase),
            -PAPER_RATE * PAPER_RATE * np.cos(phase),
        )
    if kind == SINUSOID:
        amplitude, omega = params[0, joint], 2.0 * np.pi / params[1, joint]
        phase = omega * t
        return (
            params[2, joint] + amplitude * np.sin(phase),
            amplitude * omega * np.cos(phase),
            -amplitude * omega * omega * np.sin(phase),
        )
    # Quintic blend from start to goal with zero rate and acceleration at both ends.
    move_time = params[5, 0]
    tau = min(max(t / move_time, 0.0), 1.0)
    blend = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
    blend_rate = 30.0 * tau * tau * (1.0 - tau) ** 2 / move_time
    blend_acc = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / move_time**2
    span = params[4, joint] - params[3, joint]
    return params[3, joint] + span * blend, span * blend_rate, span * blend_acc


@njit(cache=True)
def reference(kind: int, params: np.ndarray, t: float) -> tuple[Vec, Vec, Vec]:
    """Desired angles, rates and accelerations of joints 1-3 at time t."""
    x0, v0, a0 = _joint_reference(kind, params, t, 0)
    x1, v1, a1 = _joint_reference(kind, params, t, 1)
    x2, v2, a2 = _joint_reference(kind, params, t, 2)
    return (x0, x1, x2), (v0, v1, v2), (a0, a1, a2)


def evaluate(trajectory: Trajectory, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Desired angles, rates and accelerations, each (N, 3), at the times t (s)."""
    kind, params = pack(trajectory)
    t = np.atleast_1d(np.asarray(t, dtype=float))
    out = np.array([reference(kind, params, float(ti)) for ti in t])  # (N, 3, 3)
    return out[:, 0], out[:, 1], out[:, 2]
