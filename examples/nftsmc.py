"""Nonsingular fast terminal sliding-mode control (NFTSMC), after Yang & Yang (2011): a
user law for `--law examples/nftsmc.py` (docs/laws.md).

L. Yang and J. Yang, "Nonsingular fast terminal sliding-mode control for nonlinear
dynamical systems", International Journal of Robust and Nonlinear Control 21(16),
2011, pp. 1865-1879.

Per joint, with e = q - q_des and the model cancelled (tau = C qd + G + M v, so that
e'' = v - q''_des + d, d the friction the model leaves out), the nonsingular fast
terminal surface and the law:

    s = e + k1 sig(e)^l1 + k2 sig(e')^l2,            1 < l2 < 2,  l1 > l2
    v = q''_des - (1 + k1 l1 |e|^(l1-1)) sig(e')^(2-l2) / (k2 l2) - k3 s - k4 switch(s)

with sig(x)^a = |x|^a sign(x), so that s' = k2 l2 |e'|^(l2-1) (-k3 s - k4 switch(s) + d).
Far from the origin the linear terms make it converge fast, near it the terminal terms
make it converge in finite time, and no negative power of e' appears (nonsingular:
2 - l2 > 0). Case 1 switches with sign(s), Case 2 with sat(s / delta): its own boundary
layer, in rad as its s is (the config's eps* is in rad/s, the built-ins' s). The reaching
law is the constant-plus-proportional one; no controller states.

Defaults: l2 = 1.5 (the middle of (1, 2)), l1 = 2 (> l2), k1 = 1 1/rad; k2 = 0.1 s^1.5
puts the sliding motion's time constant near 0.02 s at e = 1e-3 rad; k3 = 10 1/s^2;
k4 = 20 rad/s^2, the paper's SMC switching gain (Psi + eta = 20), which bounds the
friction the model leaves out; delta = 1e-4 rad (1e-3 gave max |e| 6.7e-5 rad in Case 2,
1e-4 gives 6.7e-6 at a chattering index of 173 N m/s, nominal plant, dt = 1e-3 s).
"""

import numpy as np

from sims.laws import param, sig, switch

NAME = "nftsmc"
TITLE = "Nonsingular fast terminal SMC"
EQUATION = "Yang & Yang 2011"
STATES = 0
PARAMETERS = (
    param(
        "k1",
        "Terminal gain on e",
        "k₁",
        "rad⁻¹",
        low=0.0,
        high=100.0,
        default=1.0,
        words="error gain",
    ),
    param(
        "k2",
        "Terminal gain on e'",
        "k₂",
        "s^1.5",
        low=0.0,
        high=100.0,
        default=0.1,
        words="rate gain",
        low_open=True,
    ),
    param(
        "l1",
        "Exponent on e",
        "λ₁",
        "",
        low=1.0,
        high=5.0,
        default=2.0,
        words="error power",
        low_open=True,
    ),
    param(
        "l2",
        "Exponent on e'",
        "λ₂",
        "",
        low=1.0,
        high=2.0,
        default=1.5,
        words="rate power",
        low_open=True,
        high_open=True,
    ),
    param(
        "k3",
        "Linear reaching gain",
        "k₃",
        "1/s²",
        low=0.0,
        high=1000.0,
        default=10.0,
        words="linear reach",
    ),
    param(
        "k4",
        "Switching gain",
        "k₄",
        "rad/s²",
        low=0.0,
        high=1000.0,
        default=20.0,
        words="switching gain",
    ),
    param(
        "delta",
        "Boundary layer",
        "δ",
        "rad",
        low=0.0,
        high=1.0,
        default=1e-4,
        words="boundary",
        low_open=True,
    ),
)


def control(e, ed, qdd_des, x1, x2, case, eps, k1, k2, l1, l2, k3, k4, delta):
    s = e + k1 * sig(e, l1) + k2 * sig(ed, l2)
    equivalent = (1.0 + k1 * l1 * np.abs(e) ** (l1 - 1.0)) * sig(ed, 2.0 - l2) / (k2 * l2)
    v = qdd_des - equivalent - k3 * s - k4 * switch(s, case, delta)
    return v, s, 0.0, 0.0
