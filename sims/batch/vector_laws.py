"""The batch kernel's plant and law functions with vector math (`sims.batch.vector_math`):
the same equations as the scalar kernel's, every function inlined into the loop over the
batch so that LLVM vectorises it whole.

This is the module a law plugs into: `control`, `state_rates` and `sampled_state_rates`
dispatch on the law's code to per-joint functions of the shape of the built-ins'
`commanded_acceleration` (gains tuple, case, eps, e, e', q''_des and the law's states in;
v, s and the states' rates out). `sims.batch.kernel` imports this module in one line; a
generator that builds the kernel for a user's law substitutes that line (docs/batch.md).
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

from sims import controllers
from sims.batch import vector_dynamics, vector_math
from sims.batch.vector_dynamics import dynamics as dynamics  # the kernel's laws.dynamics
from sims.batch.vector_math import (
    MATH_FLAGS,
    maximum,
    minimum,
    select,
    sig,
    sign,
    sin,
    terminal_terms,
)
from sims.controllers import ANTSMC, NTSMC, SMC, STA, antsmc, ctpd, ntsmc, smc, sta
from sims.controllers.switching import SIGN
from sims.plumbing import vector3
from sims.plumbing.vector3 import ZERO, Sym, Vec, add, scale, solve_spd, sub, sym_times
from sims.robots.puma560.friction import COULOMB, DISTURBANCE, VISCOUS

# The loop's arithmetic: FMA, no reassociation (it would undo the math's reductions).
FLAGS = MATH_FLAGS
VECTOR = True
SOURCES = (sys.modules[__name__], vector_dynamics, vector_math, controllers, antsmc, smc,
           ntsmc, sta, ctpd, vector3)  # what a kernel on these compiles from  # fmt: skip
RECORD_OPTIONS = {"inline": "always"}
_OPTIONS = {"cache": True, "fastmath": FLAGS, "error_model": "numpy", "inline": "always"}


@njit(**_OPTIONS)
def switch(s: float, case: int, eps: float) -> float:
    """sign(s) (Case 1) or sat(s / eps*) (Case 2), branch-free."""
    saturated = minimum(1.0, maximum(-1.0, s / eps))
    return select(case == SIGN, sign(s), saturated)


@njit(**_OPTIONS)
def friction_torque(qd: Vec, scale: float) -> Vec:
    """`sims.robots.puma560.friction.friction_torque` with the vector sin."""
    return (
        scale * (VISCOUS[0] * qd[0] + COULOMB[0] * sign(qd[0]) + DISTURBANCE[0] * sin(qd[0])),
        scale * (VISCOUS[1] * qd[1] + COULOMB[1] * sign(qd[1]) + DISTURBANCE[1] * sin(qd[1])),
        scale * (VISCOUS[2] * qd[2] + COULOMB[2] * sign(qd[2]) + DISTURBANCE[2] * sin(qd[2])),
    )


@njit(**_OPTIONS)
def acceleration(M: Sym, bias: Vec, qd: Vec, tau: Vec, disturbance_scale: float) -> Vec:
    return solve_spd(M, sub(sub(tau, bias), friction_torque(qd, disturbance_scale)))  # Eq. (2)


@njit(**_OPTIONS)
def stage(y, k, h):
    return (add(y[0], scale(k[0], h)), add(y[1], scale(k[1], h)), add(y[2], scale(k[2], h)),
            add(y[3], scale(k[3], h)))  # fmt: skip


@njit(**_OPTIONS)
def _combine(y: Vec, k1: Vec, k2: Vec, k3: Vec, k4: Vec, sixth: float) -> Vec:
    return add(y, scale(add(add(k1, k4), scale(add(k2, k3), 2.0)), sixth))


@njit(**_OPTIONS)
def rk4_combine(y, k1, k2, k3, k4, dt):
    sixth = dt / 6.0
    return (_combine(y[0], k1[0], k2[0], k3[0], k4[0], sixth),
            _combine(y[1], k1[1], k2[1], k3[1], k4[1], sixth),
            _combine(y[2], k1[2], k2[2], k3[2], k4[2], sixth),
            _combine(y[3], k1[3], k2[3], k3[3], k4[3], sixth))  # fmt: skip


# The laws, one joint each.
@njit(**_OPTIONS)
def antsmc_surface_rate(gains, e: float, ed: float) -> float:
    """Integrand of Eq. (7)."""
    return (gains[antsmc.G0] * sig(e, gains[antsmc.GAMMA]) + gains[antsmc.G1] * e
            + gains[antsmc.G2] * e * e * e
            + gains[antsmc.G3] * sig(ed, gains[antsmc.BETA]))  # fmt: skip


@njit(**_OPTIONS)
def antsmc_adaptation_rate(gains, s: float) -> float:
    """Eq. (31) with the dead zone of Eq. (43)."""
    return select(np.abs(s) <= gains[antsmc.DEAD_ZONE], 0.0, np.abs(s) / gains[antsmc.KAPPA])


@njit(**_OPTIONS)
def antsmc_acceleration(
    gains,
    case: int,
    eps: float,
    ed: float,
    qdd_ref: float,
    integral: float,
    adaptive_gain: float,
    surface: float,
) -> tuple[float, float]:
    s = ed + integral
    v = (qdd_ref - surface - gains[antsmc.UPSILON] * s
         - (adaptive_gain + gains[antsmc.ETA]) * switch(s, case, eps))  # fmt: skip
    return v, s


@njit(**_OPTIONS)
def smc_acceleration(
    gains, case: int, eps: float, e: float, ed: float, qdd_ref: float
) -> tuple[float, float]:
    s = ed + gains[smc.C] * e
    v = qdd_ref - gains[smc.PHI] * ed - (gains[smc.PSI] + gains[smc.ETA]) * switch(s, case, eps)
    return v, s


@njit(**_OPTIONS)
def ntsmc_acceleration(
    gains, case: int, eps: float, e: float, ed: float, qdd_ref: float
) -> tuple[float, float]:
    exponent = gains[ntsmc.EXPONENT]
    rate_term, reaching_term = terminal_terms(ed, exponent)
    s = e + rate_term / gains[ntsmc.MU]
    v = (qdd_ref - gains[ntsmc.MU] / exponent * reaching_term
         - (gains[ntsmc.PSI] + gains[ntsmc.ETA]) * switch(s, case, eps))  # fmt: skip
    return v, s


@njit(**_OPTIONS)
def sta_acceleration(
    gains, case: int, eps: float, e: float, ed: float, qdd_ref: float, w: float
) -> tuple[float, float, float]:
    s = ed + gains[sta.LAM] * e
    switched = switch(s, case, eps)
    v = qdd_ref - gains[sta.LAM] * ed - gains[sta.K1] * np.sqrt(np.abs(s)) * switched + w
    return v, s, -gains[sta.K2] * switched


@njit(**_OPTIONS)
def ctpd_acceleration(gains, e: float, ed: float, qdd_ref: float) -> tuple[float, float]:
    v = qdd_ref - gains[ctpd.KD] * ed - gains[ctpd.KP] * e
    return v, ed + gains[ctpd.KP] / gains[ctpd.KD] * e


@njit(**_OPTIONS)
def _joint(
    controller: int,
    gains,
    case: int,
    eps: float,
    e: float,
    ed: float,
    qdd_ref: float,
    integral: float,
    adaptive_gain: float,
) -> tuple[float, float, float]:
    """v, s and the first-state integrand (ANTSMC) or w' (STA) of one joint."""
    if controller == ANTSMC:
        surface = antsmc_surface_rate(gains, e, ed)
        v, s = antsmc_acceleration(gains, case, eps, ed, qdd_ref, integral, adaptive_gain,
                                   surface)  # fmt: skip
        return v, s, surface
    if controller == SMC:
        v, s = smc_acceleration(gains, case, eps, e, ed, qdd_ref)
        return v, s, 0.0
    if controller == NTSMC:
        v, s = ntsmc_acceleration(gains, case, eps, e, ed, qdd_ref)
        return v, s, 0.0
    if controller == STA:
        return sta_acceleration(gains, case, eps, e, ed, qdd_ref, adaptive_gain)
    v, s = ctpd_acceleration(gains, e, ed, qdd_ref)
    return v, s, 0.0


@njit(**_OPTIONS)
def control(
    controller: int,
    gains,
    case: int,
    eps: float,
    M: Sym,
    bias: Vec,
    e: Vec,
    ed: Vec,
    qdd_ref: Vec,
    integral: Vec,
    adaptive_gain: Vec,
) -> tuple[Vec, Vec, Vec]:
    """As `sims.controllers.kernel.control`: tau = bias + M v, s, and the per-joint third
    value (`sampled_state_rates` reads it)."""
    v0, s0, r0 = _joint(controller, gains, case, eps, e[0], ed[0], qdd_ref[0], integral[0],
                        adaptive_gain[0])  # fmt: skip
    v1, s1, r1 = _joint(controller, gains, case, eps, e[1], ed[1], qdd_ref[1], integral[1],
                        adaptive_gain[1])  # fmt: skip
    v2, s2, r2 = _joint(controller, gains, case, eps, e[2], ed[2], qdd_ref[2], integral[2],
                        adaptive_gain[2])  # fmt: skip
    return add(bias, sym_times(M, (v0, v1, v2))), (s0, s1, s2), (r0, r1, r2)


@njit(**_OPTIONS)
def sampled_state_rates(controller: int, gains, surface: Vec, s: Vec) -> tuple[Vec, Vec]:
    if controller == ANTSMC:
        return surface, (antsmc_adaptation_rate(gains, s[0]), antsmc_adaptation_rate(gains, s[1]),
                         antsmc_adaptation_rate(gains, s[2]))  # fmt: skip
    if controller == STA:
        return ZERO, surface
    return ZERO, ZERO


@njit(**_OPTIONS)
def state_rates(
    controller: int, gains, case: int, eps: float, e: Vec, ed: Vec, states: tuple[Vec, Vec]
) -> tuple[Vec, Vec]:
    if controller == ANTSMC:
        surface = (antsmc_surface_rate(gains, e[0], ed[0]), antsmc_surface_rate(gains, e[1], ed[1]),
                   antsmc_surface_rate(gains, e[2], ed[2]))  # fmt: skip
        s = add(ed, states[0])
        return surface, (antsmc_adaptation_rate(gains, s[0]), antsmc_adaptation_rate(gains, s[1]),
                         antsmc_adaptation_rate(gains, s[2]))  # fmt: skip
    if controller == STA:
        k2 = gains[sta.K2]
        return ZERO, (-k2 * switch(ed[0] + gains[sta.LAM] * e[0], case, eps),
                      -k2 * switch(ed[1] + gains[sta.LAM] * e[1], case, eps),
                      -k2 * switch(ed[2] + gains[sta.LAM] * e[2], case, eps))  # fmt: skip
    return ZERO, ZERO
