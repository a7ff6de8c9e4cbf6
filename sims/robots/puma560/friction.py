"""What the controllers do not know: friction and disturbance (Eq. 45), and noise."""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.plumbing.vector3 import Vec

# Eq. (45), per joint: viscous, Coulomb and sinusoidal coefficients (N m).
# sign(3 q1') = sign(q1'), so the printed factors inside sign() are dropped.
VISCOUS = (2.1, 4.2, 1.1)
COULOMB = (2.02, 2.2, 1.15)
DISTURBANCE = (7.2, 6.1, 4.15)


@njit(cache=True)
def friction_torque(qd: Vec, scale: float) -> Vec:
    """F_r(qd) + tau_D of Eq. (45), times `scale` (N m)."""
    return (
        scale * (VISCOUS[0] * qd[0] + COULOMB[0] * np.sign(qd[0]) + DISTURBANCE[0] * np.sin(qd[0])),
        scale * (VISCOUS[1] * qd[1] + COULOMB[1] * np.sign(qd[1]) + DISTURBANCE[1] * np.sin(qd[1])),
        scale * (VISCOUS[2] * qd[2] + COULOMB[2] * np.sign(qd[2]) + DISTURBANCE[2] * np.sin(qd[2])),
    )


@njit(cache=True)
def _splitmix64(x: np.uint64) -> np.uint64:
    x = x + np.uint64(0x9E3779B97F4A7C15)
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))


@njit(cache=True)
def gaussian(seed: int, sample: int, channel: int) -> float:
    """A standard normal draw that depends only on (seed, sample, channel), so noise is
    the same however a run is split into chunks or threads (Box-Muller on a hash)."""
    key = np.uint64(seed) * np.uint64(1_000_003) + np.uint64(sample) * np.uint64(8)
    key = key + np.uint64(channel)
    u1 = (float(_splitmix64(key) >> np.uint64(11)) + 1.0) / 9007199254740993.0
    u2 = (
        float(_splitmix64(key ^ np.uint64(0xD1B54A32D192ED03)) >> np.uint64(11))
        / 9007199254740992.0
    )
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)
