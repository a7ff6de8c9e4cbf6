"""The same experiment written in plain NumPy, one Python iteration per RK4 step.

It is the in-run baseline of `python -m sims bench` and an independent cross-check of the
compiled kernel (tests compare the two). It covers the paper's setting only: Eq. (46)
reference, control every step, continuous controller states, no noise, no mismatch,
no torque limit. It covers every law of `sims.controllers.TABLE`, the rivals included.
"""

from __future__ import annotations

import numpy as np

from sims.config import SimulationConfig
from sims.robots.puma560 import parameters as p
from sims.robots.puma560.friction import COULOMB, DISTURBANCE, VISCOUS
from sims.trajectories import PAPER_RATE

Z = np.array([0.0, 0.0, 1.0])


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    # np.cross is general (broadcasting, axes) and about 20x slower on 3-vectors.
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def dynamics(q: np.ndarray, qd: np.ndarray, model: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """M(q) from the bodies' Jacobians and C(q, qd) qd + G(q) by Newton-Euler."""
    rotation, origin = np.eye(3), np.zeros(3)
    axes, origins, centres, inertias = [], [], [], []
    for i in range(3):
        a, d, alpha = model[i, p.A], model[i, p.D], model[i, p.ALPHA]
        axes.append(rotation @ Z)
        origins.append(origin)
        frame = p.dh_transform(q[i], a, d, alpha)
        origin = origin + rotation @ frame[:3, 3]
        rotation = rotation @ frame[:3, :3]
        centres.append(origin + rotation @ model[i, p.COM_X : p.COM_Z + 1])
        local = np.diag(model[i, p.I_XX : p.I_ZZ + 1])
        local[0, 1] = local[1, 0] = model[i, p.I_XY]
        local[0, 2] = local[2, 0] = model[i, p.I_XZ]
        local[1, 2] = local[2, 1] = model[i, p.I_YZ]
        inertias.append(rotation @ local @ rotation.T)
    origins.append(origin)
    M = np.diag(model[:, p.ARMATURE_COL])
    for i in range(3):
        Jv = np.zeros((3, 3))
        Jw = np.zeros((3, 3))
        for j in range(i + 1):
            Jv[:, j] = _cross(axes[j], centres[i] - origins[j])
            Jw[:, j] = axes[j]
        M = M + model[i, p.MASS] * Jv.T @ Jv + Jw.T @ inertias[i] @ Jw
    w, wd, acc = np.zeros(3), np.zeros(3), np.array([0.0, 0.0, p.GRAVITY])
    forces, moments = [], []
    for i in range(3):
        wd = wd + _cross(w, axes[i] * qd[i])
        w = w + axes[i] * qd[i]
        centre_acc = (
            acc
            + _cross(wd, centres[i] - origins[i])
            + _cross(w, _cross(w, centres[i] - origins[i]))
        )
        arm = origins[i + 1] - origins[i]
        acc = acc + _cross(wd, arm) + _cross(w, _cross(w, arm))
        forces.append(model[i, p.MASS] * centre_acc)
        moments.append(inertias[i] @ wd + _cross(w, inertias[i] @ w))
    bias = np.zeros(3)
    force, moment = np.zeros(3), np.zeros(3)
    for i in (2, 1, 0):
        moment = (
            moments[i]
            + _cross(centres[i] - origins[i], forces[i])
            + moment
            + _cross(origins[i + 1] - origins[i], force)
        )
        force = forces[i] + force
        bias[i] = moment @ axes[i]
    return M, bias


def _sig(x: np.ndarray, exponent: float) -> np.ndarray:
    return np.sign(x) * np.abs(x) ** exponent


def _switch(s: np.ndarray, config: SimulationConfig) -> np.ndarray:
    return np.sign(s) if config.case == "sign" else np.clip(s / config.eps, -1.0, 1.0)


def _reference(t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    phase = t * PAPER_RATE
    ones = np.ones(3)
    return (
        (np.cos(phase) - 1.0) * ones,
        -PAPER_RATE * np.sin(phase) * ones,
        -(PAPER_RATE**2) * np.cos(phase) * ones,
    )


def _surface_rate(config: SimulationConfig, e: np.ndarray, ed: np.ndarray) -> np.ndarray:
    a = config.antsmc
    return a.g0 * _sig(e, a.gamma) + a.g1 * e + a.g2 * e**3 + a.g3 * _sig(ed, a.effective_beta)


def _control(config, q, qd, integral, gain, t, model):
    """Torque at (q, qd); `gain` is the adaptive gain, or the super-twisting's w."""
    q_des, qd_des, qdd_des = _reference(t)
    e, ed = q - q_des, qd - qd_des
    if config.controller == "sta":
        g = config.sta
        s = ed + g.lam * e
        switched = _switch(s, config)
        v = qdd_des - g.lam * ed - g.k1 * np.sqrt(np.abs(s)) * switched + gain
    elif config.controller == "ctpd":
        v = qdd_des - config.ctpd.kd * ed - config.ctpd.kp * e
    elif config.controller == "antsmc":
        a = config.antsmc
        s = ed + integral
        v = (
            qdd_des
            - _surface_rate(config, e, ed)
            - a.upsilon * s
            - (gain + a.eta) * _switch(s, config)
        )
    elif config.controller == "smc":
        g = config.smc
        s = ed + g.c * e
        v = qdd_des - g.phi * ed - (g.psi + g.eta) * _switch(s, config)
    else:
        n = config.ntsmc
        exponent = n.l / n.q
        s = e + _sig(ed, exponent) / n.mu
        v = (
            qdd_des
            - n.mu / exponent * _sig(ed, 2.0 - exponent)
            - (n.psi + n.eta) * _switch(s, config)
        )
    M, bias = dynamics(q, qd, model)
    return bias + M @ v


def _rates(config, t, y, tau, model):
    q, qd, integral = y[0:3], y[3:6], y[6:9]
    M, bias = dynamics(q, qd, model)
    friction = config.disturbance.scale * (
        np.array(VISCOUS) * qd
        + np.array(COULOMB) * np.sign(qd)
        + np.array(DISTURBANCE) * np.sin(qd)
    )
    qdd = np.linalg.solve(M, tau - bias - friction)
    rates = np.concatenate([qd, qdd, np.zeros(6)])
    if config.controller == "antsmc":
        q_des, qd_des, _ = _reference(t)
        e, ed = q - q_des, qd - qd_des
        s = ed + integral
        rates[6:9] = _surface_rate(config, e, ed)
        rates[9:12] = np.where(
            np.abs(s) <= config.antsmc.dead_zone, 0.0, np.abs(s) / config.antsmc.kappa
        )
    elif config.controller == "sta":
        q_des, qd_des, _ = _reference(t)
        s = qd - qd_des + config.sta.lam * (q - q_des)
        rates[9:12] = -config.sta.k2 * _switch(s, config)
    return rates


def simulate_numpy(config: SimulationConfig, n_steps: int) -> tuple[np.ndarray, np.ndarray]:
    """Integrate `n_steps` RK4 steps; returns the state history (n_steps + 1, 12: q, qd,
    surface integral, adaptive gain or the super-twisting's w) and the torques (n_steps, 3)."""
    supported = (
        config.trajectory.kind == "paper"
        and config.control_period is None
        and not config.digital
        and config.noise.q_std == 0
        and config.noise.qd_std == 0
        and config.torque_limit is None
        and config.mismatch.payload == 0
        and config.mismatch.mass_error == 0
        and config.mismatch.inertia_error == 0
    )
    if not supported:
        raise ValueError("the NumPy baseline covers the paper's setting only")
    model = p.packed_model()
    dt = config.dt
    y = np.zeros(12)
    y[0:3], y[3:6] = config.initial_q, config.initial_qd
    y[9:12] = config.antsmc.initial_gain if config.controller == "antsmc" else 0.0
    states, torques = [y], []
    for step in range(n_steps):
        t = step * dt
        tau = _control(config, y[0:3], y[3:6], y[6:9], y[9:12], t, model)
        k1 = _rates(config, t, y, tau, model)
        k2 = _rates(config, t + dt / 2, y + dt / 2 * k1, tau, model)
        k3 = _rates(config, t + dt / 2, y + dt / 2 * k2, tau, model)
        k4 = _rates(config, t + dt, y + dt * k3, tau, model)
        y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        states.append(y)
        torques.append(tau)
    return np.array(states), np.array(torques)
