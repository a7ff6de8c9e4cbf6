"""The dispatch the arm kernel calls, per joint: from a law's kernel code to its module.

Every law of `sims.controllers.TABLE` is a function of one joint's errors (its surface,
its switching, its states), so it runs on any number of joints. `joint_law` gives a
joint's commanded acceleration v, sliding variable s and the rates of the law's two
states (the ANTSMC's surface integral and adaptive gain, the super-twisting's w in the
second slot); the kernel forms tau = C qd + G + M v from the joints' v.

The import of this module by `sims.arm.integrator` is one line: a kernel of user laws
(`sims.laws.kernel_module.build_arm`) is that source with the line pointed at its own.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.controllers import ANTSMC, NTSMC, SMC, STA, antsmc, ctpd, ntsmc, smc, sta
from sims.controllers.kernel import check_code
from sims.controllers.kernel import has_states as builtin_has_states


@njit(cache=True)
def has_states(controller: int) -> bool:
    """Whether the law has states of its own to integrate (raises for an unknown code)."""
    return builtin_has_states(controller)


@njit(cache=True, inline="always")
def joint_law(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: float,
    ed: float,
    qdd_ref: float,
    x1: float,
    x2: float,
) -> tuple[float, float, float, float]:
    """v, s and the rates of the law's states (x1, x2) of one joint at e, e'."""
    if controller == ANTSMC:
        surface = antsmc.surface_rate(gains, e, ed)  # Eq. (7)'s integrand
        v, s = antsmc.commanded_acceleration(gains, case, eps, ed, qdd_ref, x1, x2, surface)
        return v, s, surface, antsmc.adaptation_rate(gains, s)  # Eq. (31), (43)
    if controller == SMC:
        v, s = smc.commanded_acceleration(gains, case, eps, e, ed, qdd_ref)
        return v, s, 0.0, 0.0
    if controller == NTSMC:
        v, s = ntsmc.commanded_acceleration(gains, case, eps, e, ed, qdd_ref)
        return v, s, 0.0, 0.0
    if controller == STA:
        v, s, w_rate = sta.commanded_acceleration(gains, case, eps, e, ed, qdd_ref, x2)
        return v, s, 0.0, w_rate
    check_code(controller)
    v, s = ctpd.commanded_acceleration(gains, e, ed, qdd_ref)
    return v, s, 0.0, 0.0


@njit(cache=True, inline="always")
def joint_start(
    controller: int, gains: np.ndarray, case: int, eps: float, e: float, ed: float,
    x1: float, x2: float,
) -> tuple[float, float]:  # fmt: skip
    """The law's states of one joint at the first sample (the table's laws keep the
    states the run starts with; a user law may set them from e, e')."""
    return x1, x2
