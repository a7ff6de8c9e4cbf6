"""Nonsingular terminal sliding-mode control (NTSMC) of Feng, Yu & Man (2002), the paper's
second comparison law.

Per joint, with e = q - q_des and the exponent a = l / q (odd l, q with 1 < a < 2):
    s = e + sig(e')^a / mu                                 Eq. (48)
    v = q''_des - (mu / a) sig(e')^(2 - a) - (Psi + eta) switch(s)
and tau = C(q, qd) qd + G(q) + M(q) v. It has no states of its own.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.controllers.switching import switch
from sims.parameter import ConfigError, Parameter, gain

# Its gain vector (EXPONENT = l / q).
PSI, MU, EXPONENT, ETA = range(4)
N_GAINS = 4


@dataclass(frozen=True)
class NtsmcGains:
    """NTSMC of Feng, Yu & Man (2002), Eq. (48): s = e + sig(e')^(l/q) / mu."""

    q: int = 3
    l: int = 5
    mu: float = 2.0
    psi: float = 19.8
    eta: float = 0.2


# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    Parameter("ntsmc.q", "Exponent denominator (odd)", "q", kind="int", low=1, high=99,
              equation="Eq. (48)", words="exp. denom."),
    Parameter("ntsmc.l", "Exponent numerator (odd)", "l", kind="int", low=1, high=99,
              equation="Eq. (48)", words="exp. numer."),
    gain("ntsmc.mu", "Surface gain", "μ", "(rad/s)^(l/q)/rad", 100.0, "Eq. (48)",
         "surface gain"),
    Parameter("ntsmc.psi", "Uncertainty bound", "Ψ", "rad/s²", low=0.0, high=1000.0,
              equation="Eq. (48)", words="bound"),
    gain("ntsmc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (48)", "margin"),
)
# fmt: on
TUNED = ("ntsmc.q", "ntsmc.l", "ntsmc.mu", "ntsmc.psi", "ntsmc.eta")


def pack_gains(g: NtsmcGains) -> np.ndarray:
    """Its gains as the kernel's vector (PSI, MU, EXPONENT, ETA)."""
    return np.array([g.psi, g.mu, g.l / g.q, g.eta])


def check(g: NtsmcGains) -> None:
    """Eq. (48) needs odd q and l with 1 < l/q < 2."""
    for name, value in (("ntsmc.q", g.q), ("ntsmc.l", g.l)):
        if value % 2 == 0:
            raise ConfigError(name, f"must be odd, got {value}")
    if not 1.0 < g.l / g.q < 2.0:
        raise ConfigError("ntsmc.l", f"l/q must be in (1, 2), got {g.l}/{g.q}")


@njit(cache=True)
def _terminal_terms(ed: float, exponent: float) -> tuple[float, float]:
    """sig(e')^a and sig(e')^(2 - a) of Eq. (48), sharing log|e'| (see `switching.sig`)."""
    sign, log_magnitude = np.sign(ed), np.log(np.abs(ed))
    return (sign * np.exp(exponent * log_magnitude),
            sign * np.exp((2.0 - exponent) * log_magnitude))  # fmt: skip


# Inlined into the kernel's dispatch: the code LLVM sees is one function, as it always was.
@njit(cache=True, inline="always")
def commanded_acceleration(
    gains: np.ndarray, case: int, eps: float, e: float, ed: float, qdd_ref: float
) -> tuple[float, float]:
    """v and s of one joint."""
    exponent = gains[EXPONENT]
    rate_term, reaching_term = _terminal_terms(ed, exponent)
    s = e + rate_term / gains[MU]  # Eq. (48)
    v = (
        qdd_ref
        - gains[MU] / exponent * reaching_term
        - (gains[PSI] + gains[ETA]) * switch(s, case, eps)
    )
    return v, s
