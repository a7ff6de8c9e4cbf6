"""The proposed adaptive nonsingular terminal sliding-mode control (ANTSMC) of Vo & Kang.

Per joint, with e = q - q_des:
    s = e' + integral of (g0 sig(e)^gamma + g1 e + g2 e^3 + g3 sig(e')^beta)   Eq. (7)
    v = q''_des - (that integrand) - Upsilon s - (Psi_hat + eta) switch(s)    Eq. (21), (29)-(30)
    Psi_hat' = |s| / kappa outside the dead zone |s| <= v                      Eq. (31), (43)
and tau = C(q, qd) qd + G(q) + M(q) v. Its two states per joint, the surface integral and
the adaptive gain Psi_hat, are integrated with the plant or stepped at the samples.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.controllers.switching import sig, switch
from sims.parameter import Parameter, exponent, gain
from sims.plumbing.vector3 import Vec, add

# Its gain vector.
G0, G1, G2, G3, GAMMA, BETA, UPSILON, KAPPA, ETA, DEAD_ZONE = range(10)
N_GAINS = 10


@dataclass(frozen=True)
class AntsmcGains:
    """Proposed adaptive NTSMC, Eq. (7), (29)-(31), dead zone of Eq. (43)."""

    g0: float = 15.0
    g1: float = 6.0
    g2: float = 3.0
    g3: float = 10.0
    gamma: float = 0.2
    beta: float | None = None  # None: tied to gamma, beta = 2 gamma / (1 + gamma)
    upsilon: float = 20.0
    kappa: float = 0.1
    eta: float = 0.2
    dead_zone: float = 0.0
    initial_gain: float = 0.0

    @property
    def effective_beta(self) -> float:
        """The beta in force: free, or 2 gamma / (1 + gamma) when tied (Eq. 7)."""
        return 2.0 * self.gamma / (1.0 + self.gamma) if self.beta is None else self.beta


# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    gain("antsmc.g0", "Fractional-error gain", "g₀", "rad^(1-γ)/s²", 1000.0, "Eq. (7)",
         "frac. error"),
    gain("antsmc.g1", "Linear-error gain", "g₁", "1/s²", 1000.0, "Eq. (7)", "linear error"),
    gain("antsmc.g2", "Cubic-error gain", "g₂", "1/(rad² s²)", 1000.0, "Eq. (7)",
         "cubic error"),
    gain("antsmc.g3", "Fractional-rate gain", "g₃", "(rad/s)^(1-β)/s", 1000.0, "Eq. (7)",
         "frac. rate"),
    exponent("antsmc.gamma", "Error exponent", "γ", words="error exp."),
    exponent("antsmc.beta", "Rate exponent", "β", words="rate exp.", nullable=True,
             null_meaning="tied to γ: β = 2γ/(1+γ)"),
    gain("antsmc.upsilon", "Surface feedback", "Υ", "1/s", 1000.0, "Eq. (21)", "surface gain"),
    gain("antsmc.kappa", "Adaptation constant", "κ", "s/rad", 100.0, "Eq. (31)", "adaptation"),
    gain("antsmc.eta", "Switching margin", "η", "rad/s²", 1000.0, "Eq. (30)", "margin"),
    Parameter("antsmc.dead_zone", "Adaptation dead zone", "v", "rad/s", low=0.0, high=10.0,
              equation="Eq. (43)", words="dead zone"),
    Parameter("antsmc.initial_gain", "Initial adaptive gain", "Ψ̂(0)", "rad/s²", low=0.0,
              high=1000.0, equation="Sec. IV", words="start gain"),
)
# fmt: on
TUNED = (
    "antsmc.g0",
    "antsmc.g1",
    "antsmc.g2",
    "antsmc.g3",
    "antsmc.gamma",
    "antsmc.upsilon",
    "antsmc.kappa",
    "antsmc.eta",
)  # fmt: skip


def pack_gains(a: AntsmcGains) -> np.ndarray:
    """Its gains as the kernel's vector (G0 .. DEAD_ZONE)."""
    return np.array([a.g0, a.g1, a.g2, a.g3, a.gamma, a.effective_beta, a.upsilon, a.kappa,
                     a.eta, a.dead_zone])  # fmt: skip


def check(a: AntsmcGains) -> None:
    """Relations between its gains beyond each one's range: none."""


@njit(cache=True)
def surface_rate(gains: np.ndarray, e: float, ed: float) -> float:
    """Integrand of the proposed surface, Eq. (7): g0 sig(e)^gamma + g1 e + g2 e^3
    + g3 sig(e')^beta."""
    return (
        gains[G0] * sig(e, gains[GAMMA])
        + gains[G1] * e
        + gains[G2] * e * e * e
        + gains[G3] * sig(ed, gains[BETA])
    )


@njit(cache=True)
def surface_rates(gains: np.ndarray, e: Vec, ed: Vec) -> Vec:
    """`surface_rate` of joints 1-3."""
    return (
        surface_rate(gains, e[0], ed[0]),
        surface_rate(gains, e[1], ed[1]),
        surface_rate(gains, e[2], ed[2]),
    )


@njit(cache=True)
def adaptation_rate(gains: np.ndarray, s: float) -> float:
    """Eq. (31) with the dead zone of Eq. (43): |s| / kappa outside |s| <= v."""
    return 0.0 if np.abs(s) <= gains[DEAD_ZONE] else np.abs(s) / gains[KAPPA]


@njit(cache=True)
def adaptation_rates(gains: np.ndarray, s: Vec) -> Vec:
    """`adaptation_rate` of joints 1-3."""
    return (adaptation_rate(gains, s[0]), adaptation_rate(gains, s[1]),
            adaptation_rate(gains, s[2]))  # fmt: skip


@njit(cache=True)
def state_rates(gains: np.ndarray, e: Vec, ed: Vec, states: tuple[Vec, Vec]) -> tuple[Vec, Vec]:
    """Rates of its states (surface integral, adaptive gain) at e, e'."""
    return surface_rates(gains, e, ed), adaptation_rates(gains, add(ed, states[0]))


# Inlined into the kernel's dispatch: the code LLVM sees is one function, as it always was.
@njit(cache=True, inline="always")
def commanded_acceleration(
    gains: np.ndarray,
    case: int,
    eps: float,
    ed: float,
    qdd_ref: float,
    integral: float,
    adaptive_gain: float,
    surface: float,
) -> tuple[float, float]:
    """v and s of one joint (`surface`: the Eq. (7) integrand at e, e')."""
    s = ed + integral  # Eq. (7)
    v = (
        qdd_ref - surface - gains[UPSILON] * s - (adaptive_gain + gains[ETA]) * switch(s, case, eps)
    )  # Eq. (21), (29)-(30)
    return v, s
