"""The robot's joints, as every table, column, label and loop over joints counts them.

Joints count from 1 in names and columns (`max_abs_error_1`, "Joint 1", e₁); a metric's
3-tuple holds joint j at index j - 1, and so does `SUBSCRIPTS`.
"""

from __future__ import annotations

JOINTS: tuple[int, ...] = (1, 2, 3)
SUBSCRIPTS: str = "".join(chr(0x2080 + joint) for joint in JOINTS)  # "₁₂₃"
