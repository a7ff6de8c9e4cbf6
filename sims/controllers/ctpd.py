"""Computed-torque PD (CT-PD), the textbook baseline that uses the same model: a rival the
paper does not compare with (Spong, Hutchinson & Vidyasagar, Robot Modeling and Control,
2006, Sec. 8.3 "inverse dynamics").

Per joint, with e = q - q_des:
    v = q''_des - kd e' - kp e
and tau = C(q, qd) qd + G(q) + M(q) v. On the exact model without disturbance the loop
is linear and decoupled, e'' + kd e' + kp e = 0. It does not switch: the case (sign or
sat) does not apply. Its s, recorded as the others' sliding variable, is the filtered
error s = e' + (kp / kd) e, so that v = q''_des - kd s. It has no states of its own.

Defaults: kp = 100 1/s^2, kd = 20 1/s: critically damped (kd = 2 sqrt(kp)), a double pole
at 10 rad/s, as fast as the super-twisting rival's surface (lam = 10).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from sims.parameter import Parameter, gain

# Its gain vector.
KP, KD = range(2)
N_GAINS = 2


@dataclass(frozen=True)
class CtpdGains:
    """Computed-torque PD: v = q''_des - kd e' - kp e."""

    kp: float = 100.0
    kd: float = 20.0


# fmt: off
PARAMETERS: tuple[Parameter, ...] = (
    gain("ctpd.kp", "Proportional gain", "k_p", "1/s²", 10000.0, "Spong et al. Sec. 8.3",
         "stiffness"),
    gain("ctpd.kd", "Derivative gain", "k_d", "1/s", 1000.0, "Spong et al. Sec. 8.3",
         "damping"),
)
# fmt: on
TUNED = ("ctpd.kp", "ctpd.kd")


def pack_gains(g: CtpdGains) -> np.ndarray:
    """Its gains as the kernel's vector (KP, KD)."""
    return np.array([g.kp, g.kd])


def check(g: CtpdGains) -> None:
    """Relations between its gains beyond each one's range: none."""


@njit(cache=True)
def commanded_acceleration(
    gains: np.ndarray, e: float, ed: float, qdd_ref: float
) -> tuple[float, float]:
    """v and s of one joint."""
    v = qdd_ref - gains[KD] * ed - gains[KP] * e
    return v, ed + gains[KP] / gains[KD] * e
