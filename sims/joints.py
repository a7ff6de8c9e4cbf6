"""The robot's joints, as every table, column, label and loop over joints counts them.

Joints count from 1 in names and columns (`max_abs_error_1`, "Joint 1", e₁); a metric's
tuple holds joint j at index j - 1, and so does `SUBSCRIPTS`. `JOINTS` are the paper's
PUMA560's three; another robot has `joints(n)`, 2 to `MAX_JOINTS`.
"""

from __future__ import annotations

MAX_JOINTS = 7  # the most actuated joints a robot may have (a 7-DOF arm)
JOINTS: tuple[int, ...] = (1, 2, 3)
SUBSCRIPTS: str = "".join(chr(0x2080 + joint) for joint in range(1, MAX_JOINTS + 1))  # "₁₂…₇"


def joints(n: int) -> tuple[int, ...]:
    """The joint numbers of an n-joint robot, from 1."""
    return tuple(range(1, n + 1))
