"""The three control laws, each with sign() or sat(s / eps*) switching.

All three cancel the nominal dynamics through Q^+ = M (ERRATA.md):
    tau = C(q, qd) qd + G(q) + M(q) v
and differ in the commanded acceleration v and the sliding variable s.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.config import SimulationConfig
from sims.vector3 import FAST, ZERO, Sym, Vec, add, sym_times

ANTSMC, SMC, NTSMC = 0, 1, 2
CODES = {"antsmc": ANTSMC, "smc": SMC, "ntsmc": NTSMC}
SIGN, SAT = 0, 1
CASES = {"sign": SIGN, "sat": SAT}

# Gain vector layout, per controller.
G0, G1, G2, G3, GAMMA, BETA, UPSILON, KAPPA, ETA, DEAD_ZONE = range(10)  # antsmc
C, PHI, PSI = 0, 1, 2  # smc; eta at ETA
MU, EXPONENT = 3, 4  # ntsmc: psi at PSI, eta at ETA, exponent = l / q
N_GAINS = 10


def pack_gains(config: SimulationConfig) -> np.ndarray:
    """The gains of `config.controller` as the kernel's flat vector."""
    gains = np.zeros(N_GAINS)
    if config.controller == "antsmc":
        a = config.antsmc
        gains[:] = (
            a.g0,
            a.g1,
            a.g2,
            a.g3,
            a.gamma,
            a.effective_beta,
            a.upsilon,
            a.kappa,
            a.eta,
            a.dead_zone,
        )
    elif config.controller == "smc":
        gains[[C, PHI, PSI, ETA]] = config.smc.c, config.smc.phi, config.smc.psi, config.smc.eta
    else:
        n = config.ntsmc
        gains[[PSI, MU, EXPONENT, ETA]] = n.psi, n.mu, n.l / n.q, n.eta
    return gains


# No fast-math for the powers: its 'afn' lets LLVM rewrite exp(a log x) as pow again.
@njit(cache=True)
def sig(x: float, exponent: float) -> float:
    """sig(x)^a = |x|^a sign(x), as exp(a log|x|): two libm calls of ~7 ns each against
    ~20 ns for `pow`; relative error about |a log|x|| units in the last place."""
    return np.sign(x) * np.exp(exponent * np.log(np.abs(x)))


@njit(cache=True, fastmath=FAST)
def switch(s: float, case: int, eps: float) -> float:
    """sign(s) (Case 1) or sat(s / eps*) (Case 2, Eq. 44)."""
    if case == SIGN:
        return np.sign(s)
    return min(1.0, max(-1.0, s / eps))


@njit(cache=True, fastmath=FAST)
def surface_rate(gains: np.ndarray, e: float, ed: float) -> float:
    """Integrand of the proposed surface, Eq. (7): g0 sig(e)^gamma + g1 e + g2 e^3
    + g3 sig(e')^beta."""
    return (
        gains[G0] * sig(e, gains[GAMMA])
        + gains[G1] * e
        + gains[G2] * e * e * e
        + gains[G3] * sig(ed, gains[BETA])
    )


@njit(cache=True, fastmath=FAST)
def surface_rates(gains: np.ndarray, e: Vec, ed: Vec) -> Vec:
    """`surface_rate` of joints 1-3."""
    return (
        surface_rate(gains, e[0], ed[0]),
        surface_rate(gains, e[1], ed[1]),
        surface_rate(gains, e[2], ed[2]),
    )


@njit(cache=True, fastmath=FAST)
def adaptation_rate(gains: np.ndarray, s: float) -> float:
    """Eq. (31) with the dead zone of Eq. (43): |s| / kappa outside |s| <= v."""
    return 0.0 if np.abs(s) <= gains[DEAD_ZONE] else np.abs(s) / gains[KAPPA]


@njit(cache=True, fastmath=FAST)
def adaptation_rates(gains: np.ndarray, s: Vec) -> Vec:
    """`adaptation_rate` of joints 1-3."""
    return (adaptation_rate(gains, s[0]), adaptation_rate(gains, s[1]),
            adaptation_rate(gains, s[2]))  # fmt: skip


@njit(cache=True)
def _terminal_terms(ed: float, exponent: float) -> tuple[float, float]:
    """sig(e')^a and sig(e')^(2 - a) of the NTSMC (Eq. 48), sharing log|e'| (see `sig`)."""
    sign, log_magnitude = np.sign(ed), np.log(np.abs(ed))
    return (sign * np.exp(exponent * log_magnitude),
            sign * np.exp((2.0 - exponent) * log_magnitude))  # fmt: skip


@njit(cache=True, fastmath=FAST)
def _commanded_acceleration(
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    e: float,
    ed: float,
    qdd_ref: float,
    integral: float,
    adaptive_gain: float,
    surface: float,
):
    """Commanded acceleration v and sliding variable s of one joint (`surface`: the
    ANTSMC's Eq. (7) integrand at e, e')."""
    if controller == ANTSMC:
        s = ed + integral  # Eq. (7)
        v = (
            qdd_ref
            - surface
            - gains[UPSILON] * s
            - (adaptive_gain + gains[ETA]) * switch(s, case, eps)
        )  # Eq. (21), (29)-(30)
    elif controller == SMC:
        s = ed + gains[C] * e  # Eq. (47)
        v = qdd_ref - gains[PHI] * ed - (gains[PSI] + gains[ETA]) * switch(s, case, eps)
    else:
        exponent = gains[EXPONENT]
        rate_term, reaching_term = _terminal_terms(ed, exponent)
        s = e + rate_term / gains[MU]  # Eq. (48)
        v = (
            qdd_ref
            - gains[MU] / exponent * reaching_term
            - (gains[PSI] + gains[ETA]) * switch(s, case, eps)
        )
    return v, s


@njit(cache=True, fastmath=FAST)
def control(
    controller: int,
    gains: np.ndarray,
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
    """Torque tau = bias + M v (N m) and sliding variable s for the measured errors.

    Args:
        M, bias: the nominal mass matrix and C(q, qd) qd + G(q) at the measured state.
        e, ed: tracking error and its rate (rad, rad/s).
        qdd_ref: desired acceleration (rad/s^2).
        integral, adaptive_gain: the proposed law's states (ignored by SMC and NTSMC).

    Returns:
        tau, s, and the ANTSMC's surface integrand (Eq. 7) at e, e' (zeros for SMC and
        NTSMC), which the integrator reuses for the controller's states.
    """
    surface = surface_rates(gains, e, ed) if controller == ANTSMC else ZERO
    v0, s0 = _commanded_acceleration(controller, gains, case, eps, e[0], ed[0], qdd_ref[0],
                                     integral[0], adaptive_gain[0], surface[0])  # fmt: skip
    v1, s1 = _commanded_acceleration(controller, gains, case, eps, e[1], ed[1], qdd_ref[1],
                                     integral[1], adaptive_gain[1], surface[1])  # fmt: skip
    v2, s2 = _commanded_acceleration(controller, gains, case, eps, e[2], ed[2], qdd_ref[2],
                                     integral[2], adaptive_gain[2], surface[2])  # fmt: skip
    return add(bias, sym_times(M, (v0, v1, v2))), (s0, s1, s2), surface
