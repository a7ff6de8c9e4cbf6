"""Conventional sliding-mode control (SMC), the paper's first comparison law.

Per joint, with e = q - q_des:
    s = e' + c e                                           Eq. (47)
    v = q''_des - phi e' - (Psi + eta) switch(s)
and tau = C(q, qd) qd + G(q) + M(q) v. It has no states of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.controllers.switching import switch
from sims.parameter import Parameter, gain

# Its gain vector.
C, PHI, PSI, ETA = range(4)
N_GAINS = 4


@dataclass(frozen=True)
class SmcGains:
    """Conventional SMC, Eq. (47): s = e' + c e."""

    c: float = 2.0
    phi: float = 2.0
    psi: float = 19.8
    eta: float = 0.2


# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    gain("smc.c", "Surface slope", "c", "1/s", 100.0, "Eq. (47)", "slope"),
    gain("smc.phi", "Rate feedback", "φ", "1/s", 100.0, "Eq. (47)", "rate gain"),
    Parameter("smc.psi", "Uncertainty bound", "Ψ", "rad/s²", low=0.0, high=1000.0,
              equation="Eq. (47)", words="bound"),
    gain("smc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (47)", "margin"),
)
# fmt: on
TUNED = ("smc.c", "smc.phi", "smc.psi", "smc.eta")


def pack_gains(g: SmcGains) -> np.ndarray:
    """Its gains as the kernel's vector (C, PHI, PSI, ETA)."""
    return np.array([g.c, g.phi, g.psi, g.eta])


def check(g: SmcGains) -> None:
    """Relations between its gains beyond each one's range: none."""


# Inlined into the kernel's dispatch: the code LLVM sees is one function, as it always was.
@njit(cache=True, inline="always")
def commanded_acceleration(
    gains: np.ndarray, case: int, eps: float, e: float, ed: float, qdd_ref: float
) -> tuple[float, float]:
    """v and s of one joint."""
    s = ed + gains[C] * e  # Eq. (47)
    v = qdd_ref - gains[PHI] * ed - (gains[PSI] + gains[ETA]) * switch(s, case, eps)
    return v, s
