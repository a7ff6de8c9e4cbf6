"""The super-twisting algorithm (STA), the standard second-order sliding mode: a rival the
paper does not compare with (Levant 1993; Moreno & Osorio 2012).

Per joint, with e = q - q_des:
    s = e' + lam e
    v = q''_des - lam e' - k1 |s|^(1/2) switch(s) + w,    w' = -k2 switch(s),  w(0) = 0
and tau = C(q, qd) qd + G(q) + M(q) v. Case 1 switches with sign(s), Case 2 with
sat(s / eps*) in both terms. On the nominal model the sliding dynamics are
s' = -k1 |s|^(1/2) sign(s) + w + d, with d the friction the model leaves out: the integral
term w takes over d, so the control is continuous and s, s' reach zero in finite time when
d' is bounded by some L (Moreno & Osorio 2012). Its one state per joint, w, is integrated
with the plant (in every RK4 stage) or stepped by forward Euler at the samples
(`digital`), like the ANTSMC's; it rides in the state slot of the ANTSMC's adaptive gain
and is recorded there.

Defaults: lam = 10 1/s puts the surface's pole at 10 rad/s (time constant 0.1 s, as fast as
the CT-PD rival's critically damped pair). k1 = 10, k2 = 50 are Moreno & Osorio's
k1 = 1.5 sqrt(L), k2 = 1.1 L for L = 45 rad/s^3 (1.5 sqrt(45) = 10.1, 1.1 * 45 = 49.5),
and the reference gains of issue 17. Coulomb friction jumps when a joint reverses, so no
finite L bounds d' there: the theory's guarantee does not strictly hold, which is why the
gains are a choice to measure rather than a proof.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.controllers.switching import switch
from sims.parameter import Parameter, gain
from sims.plumbing.vector3 import Vec

# Its gain vector.
LAM, K1, K2 = range(3)
N_GAINS = 3


@dataclass(frozen=True)
class StaGains:
    """Super-twisting: s = e' + lam e, v = q''_des - lam e' - k1 |s|^(1/2) sign(s) + w."""

    lam: float = 10.0
    k1: float = 10.0
    k2: float = 50.0


# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    gain("sta.lam", "Surface slope", "λ", "1/s", 1000.0, "Levant 1993", "slope"),
    gain("sta.k1", "Square-root gain", "k₁", "rad^(1/2)/s^(3/2)", 1000.0,
         "Moreno & Osorio 2012", "root gain"),
    gain("sta.k2", "Integral gain", "k₂", "rad/s³", 10000.0, "Moreno & Osorio 2012",
         "integral gain"),
)
# fmt: on
TUNED = ("sta.lam", "sta.k1", "sta.k2")


def pack_gains(g: StaGains) -> np.ndarray:
    """Its gains as the kernel's vector (LAM, K1, K2)."""
    return np.array([g.lam, g.k1, g.k2])


def check(g: StaGains) -> None:
    """Relations between its gains beyond each one's range: none."""


@njit(cache=True)
def sliding_variable(gains: np.ndarray, e: float, ed: float) -> float:
    """s = e' + lam e."""
    return ed + gains[LAM] * e


@njit(cache=True)
def commanded_acceleration(
    gains: np.ndarray, case: int, eps: float, e: float, ed: float, qdd_ref: float, w: float
) -> tuple[float, float, float]:
    """v, s and w' of one joint."""
    s = sliding_variable(gains, e, ed)
    switched = switch(s, case, eps)
    v = qdd_ref - gains[LAM] * ed - gains[K1] * np.sqrt(np.abs(s)) * switched + w
    return v, s, -gains[K2] * switched


@njit(cache=True)
def integral_rates(gains: np.ndarray, case: int, eps: float, e: Vec, ed: Vec) -> Vec:
    """w' = -k2 switch(s) of joints 1-3 at e, e'."""
    k2 = gains[K2]
    return (-k2 * switch(sliding_variable(gains, e[0], ed[0]), case, eps),
            -k2 * switch(sliding_variable(gains, e[1], ed[1]), case, eps),
            -k2 * switch(sliding_variable(gains, e[2], ed[2]), case, eps))  # fmt: skip
