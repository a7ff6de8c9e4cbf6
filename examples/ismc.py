"""Integral sliding-mode control (ISMC), after Utkin & Shi (1996): a user law for
`--law examples/ismc.py` (docs/laws.md).

V. Utkin and J. Shi, "Integral sliding mode in systems operating under uncertainty
conditions", Proc. 35th IEEE CDC, Kobe, 1996, pp. 4591-4596.

The idea: a nominal controller u0 designed for the model without uncertainty, plus a
discontinuous term u1 on an integral sliding variable that is zero from t = 0, so the
closed loop behaves as the nominal one from the start (no reaching phase) while u1 rejects
the matched disturbance. Per joint, with e = q - q_des and the model cancelled
(tau = C qd + G + M v, so that e'' = v - q''_des + d, d the friction the model leaves out):

    u0 = -kd e' - kp e                                  (the nominal loop, a CT-PD)
    s  = e' - e'(0) - integral_0^t u0 dt = e' + z,     z' = kd e' + kp e,  z(0) = -e'(0)
    v  = q''_des + u0 - k switch(s)

so s' = d - k switch(s): s stays at 0 from t = 0 when k > |d|. Case 1 switches with
sign(s), Case 2 with sat(s / eps). z is the law's one state (x1), integrated with the
plant; `initial_states` sets z(0) = -e'(0) at the first sample.

Defaults: kp = 100 1/s^2, kd = 20 1/s, the nominal loop critically damped with a double
pole at 10 rad/s (as the built-in CT-PD rival, so the two compare on the same nominal
loop); k = 20 rad/s^2, the switching gain of the paper's SMC (Psi + eta = 19.8 + 0.2),
which bounds the friction the model leaves out.
"""

from sims.laws import param, switch

NAME = "ismc"
TITLE = "Integral SMC"
EQUATION = "Utkin & Shi 1996"
STATES = 1
PARAMETERS = (
    param(
        "kp",
        "Nominal stiffness",
        "k_p",
        "1/s²",
        low=0.0,
        high=10000.0,
        default=100.0,
        words="stiffness",
        low_open=True,
    ),
    param(
        "kd",
        "Nominal damping",
        "k_d",
        "1/s",
        low=0.0,
        high=1000.0,
        default=20.0,
        words="damping",
        low_open=True,
    ),
    param(
        "k",
        "Switching gain",
        "k",
        "rad/s²",
        low=0.0,
        high=1000.0,
        default=20.0,
        words="switching gain",
        low_open=True,
    ),
)


def control(e, ed, qdd_des, x1, x2, case, eps, kp, kd, k):
    nominal = -kd * ed - kp * e
    s = ed + x1
    v = qdd_des + nominal - k * switch(s, case, eps)
    return v, s, kd * ed + kp * e, 0.0


def initial_states(e, ed, case, eps, kp, kd, k):
    return -ed, 0.0
