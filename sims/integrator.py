"""The compiled inner loop: fixed-step RK4 of the plant under a sampled controller.

The controller runs every `control_steps` plant steps and its torque is held between
samples (zero-order hold). The proposed law's states (the integral of Eq. 7 and the
adaptive gain of Eq. 31) either ride along in the RK4 state, their rates evaluated in
every stage (`digital=False`), or are stepped by forward Euler at the samples
(`digital=True`), as firmware would.

`run_steps` advances a run from one step index to another and can be called again to
continue, so the Python driver can report progress and honour a cancel request between
chunks. It releases the GIL.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .controllers import ANTSMC, adaptation_rate, control, surface_rate
from .disturbances import friction_torque, gaussian
from .metrics import record_error, record_torque
from .model import dynamics
from .parameters import MAX_JOINT_ANGLE
from .trajectories import reference
from .vector3 import ZERO, Vec, add, scale, solve_spd, sub

OK, DIVERGED = 0, 1

# Columns of the record array.
TIME, Q, QD, Q_DES, QD_DES, QDD_DES, TORQUE, SLIDING, ADAPTIVE = 0, 1, 4, 7, 10, 13, 16, 19, 22
RECORD_COLUMNS = 25
# Layout of the state vector: q, qd, surface integral, adaptive gain.
STATE_SIZE = 12


@njit(cache=True)
def _vec(a: np.ndarray, start: int) -> Vec:
    return (a[start], a[start + 1], a[start + 2])


@njit(cache=True)
def _store(a: np.ndarray, start: int, v: Vec) -> None:
    a[start], a[start + 1], a[start + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _rates(
    t,
    q,
    qd,
    integral,
    tau,
    plant,
    gravity,
    disturbance_scale,
    integrate_controller,
    gains,
    trajectory_kind,
    trajectory_params,
):
    """Time derivative of (q, qd, integral, adaptive gain) with the torque held."""
    M, bias = dynamics(q, qd, plant, gravity)
    friction = friction_torque(qd, disturbance_scale)
    qdd = solve_spd(M, sub(sub(tau, bias), friction))  # Eq. (2)
    if not integrate_controller:
        return qd, qdd, ZERO, ZERO
    q_des, qd_des, _ = reference(trajectory_kind, trajectory_params, t)
    e, ed = sub(q, q_des), sub(qd, qd_des)
    s = add(ed, integral)
    integral_rate = (
        surface_rate(gains, e[0], ed[0]),
        surface_rate(gains, e[1], ed[1]),
        surface_rate(gains, e[2], ed[2]),
    )
    gain_rate = (
        adaptation_rate(gains, s[0]),
        adaptation_rate(gains, s[1]),
        adaptation_rate(gains, s[2]),
    )
    return qd, qdd, integral_rate, gain_rate


@njit(cache=True)
def _stage(y, k, h):
    return (
        add(y[0], scale(k[0], h)),
        add(y[1], scale(k[1], h)),
        add(y[2], scale(k[2], h)),
        add(y[3], scale(k[3], h)),
    )


@njit(cache=True)
def _rk4_combine(y, k1, k2, k3, k4, dt):
    sixth = dt / 6.0
    return (
        add(y[0], scale(add(add(k1[0], k4[0]), scale(add(k2[0], k3[0]), 2.0)), sixth)),
        add(y[1], scale(add(add(k1[1], k4[1]), scale(add(k2[1], k3[1]), 2.0)), sixth)),
        add(y[2], scale(add(add(k1[2], k4[2]), scale(add(k2[2], k3[2]), 2.0)), sixth)),
        add(y[3], scale(add(add(k1[3], k4[3]), scale(add(k2[3], k3[3]), 2.0)), sixth)),
    )


@njit(cache=True)
def _clip(tau: Vec, limit: np.ndarray) -> Vec:
    return (
        min(max(tau[0], -limit[0]), limit[0]),
        min(max(tau[1], -limit[1]), limit[1]),
        min(max(tau[2], -limit[2]), limit[2]),
    )


@njit(cache=True)
def _finite(y) -> bool:
    total = 0.0
    for i in range(3):
        if abs(y[0][i]) > MAX_JOINT_ANGLE:
            return False
        total += y[0][i] + y[1][i] + y[2][i] + y[3][i]
    return np.isfinite(total)


@njit(cache=True, nogil=True, error_model="numpy")
def run_steps(
    first_step: int,
    last_step: int,
    n_steps: int,
    dt: float,
    control_steps: int,
    digital: bool,
    controller: int,
    gains: np.ndarray,
    case: int,
    eps: float,
    torque_limit: np.ndarray,
    trajectory_kind: int,
    trajectory_params: np.ndarray,
    plant: np.ndarray,
    nominal: np.ndarray,
    gravity: float,
    disturbance_scale: float,
    noise: np.ndarray,
    noise_seed: int,
    window_start: float,
    state: np.ndarray,
    held: np.ndarray,
    acc: np.ndarray,
    stride: int,
    record: np.ndarray,
):
    """Advance the run through steps first_step .. last_step - 1 (step n_steps only
    samples and records the final state).

    Args:
        state: (12,) q, qd, surface integral, adaptive gain; updated in place.
        held: (6,) the held torque and the sliding variable of the last sample.
        acc: metric accumulators (see `sims.metrics`), updated in place.
        record: (rows, RECORD_COLUMNS) output; row k // stride gets step k.
        noise: (2,) standard deviations of the angle and rate noise.

    Returns:
        (status, step): OK and last_step, or DIVERGED and the step whose result was
        non-finite or beyond MAX_JOINT_ANGLE.
    """
    integrate_controller = controller == ANTSMC and not digital
    control_dt = control_steps * dt
    y = (_vec(state, 0), _vec(state, 3), _vec(state, 6), _vec(state, 9))
    tau, s = _vec(held, 0), _vec(held, 3)
    for step in range(first_step, last_step):
        t = step * dt
        in_window = t >= window_start - 1e-12
        q_des, qd_des, qdd_des = reference(trajectory_kind, trajectory_params, t)
        if step % control_steps == 0:
            q_meas, qd_meas = y[0], y[1]
            if noise[0] > 0.0 or noise[1] > 0.0:
                sample = step // control_steps
                q_meas = add(
                    q_meas,
                    scale(
                        (
                            gaussian(noise_seed, sample, 0),
                            gaussian(noise_seed, sample, 1),
                            gaussian(noise_seed, sample, 2),
                        ),
                        noise[0],
                    ),
                )
                qd_meas = add(
                    qd_meas,
                    scale(
                        (
                            gaussian(noise_seed, sample, 3),
                            gaussian(noise_seed, sample, 4),
                            gaussian(noise_seed, sample, 5),
                        ),
                        noise[1],
                    ),
                )
            e, ed = sub(q_meas, q_des), sub(qd_meas, qd_des)
            M, bias = dynamics(q_meas, qd_meas, nominal, gravity)
            tau, s = control(controller, gains, case, eps, M, bias, e, ed, qdd_des, y[2], y[3])
            tau = _clip(tau, torque_limit)
            record_torque(acc, t, in_window, tau)
            if digital and controller == ANTSMC:
                integral = add(
                    y[2],
                    scale(
                        (
                            surface_rate(gains, e[0], ed[0]),
                            surface_rate(gains, e[1], ed[1]),
                            surface_rate(gains, e[2], ed[2]),
                        ),
                        control_dt,
                    ),
                )
                gain = add(
                    y[3],
                    scale(
                        (
                            adaptation_rate(gains, s[0]),
                            adaptation_rate(gains, s[1]),
                            adaptation_rate(gains, s[2]),
                        ),
                        control_dt,
                    ),
                )
                y = (y[0], y[1], integral, gain)
        record_error(acc, step, in_window, sub(y[0], q_des))
        if step % stride == 0 or step == n_steps:
            row = record[step // stride] if step % stride == 0 else record[record.shape[0] - 1]
            row[TIME] = t
            _store(row, Q, y[0])
            _store(row, QD, y[1])
            _store(row, Q_DES, q_des)
            _store(row, QD_DES, qd_des)
            _store(row, QDD_DES, qdd_des)
            _store(row, TORQUE, tau)
            _store(row, SLIDING, s)
            _store(row, ADAPTIVE, y[3])
        if step == n_steps:
            break
        half = 0.5 * dt
        k1 = _rates(
            t,
            y[0],
            y[1],
            y[2],
            tau,
            plant,
            gravity,
            disturbance_scale,
            integrate_controller,
            gains,
            trajectory_kind,
            trajectory_params,
        )
        y2 = _stage(y, k1, half)
        k2 = _rates(
            t + half,
            y2[0],
            y2[1],
            y2[2],
            tau,
            plant,
            gravity,
            disturbance_scale,
            integrate_controller,
            gains,
            trajectory_kind,
            trajectory_params,
        )
        y3 = _stage(y, k2, half)
        k3 = _rates(
            t + half,
            y3[0],
            y3[1],
            y3[2],
            tau,
            plant,
            gravity,
            disturbance_scale,
            integrate_controller,
            gains,
            trajectory_kind,
            trajectory_params,
        )
        y4 = _stage(y, k3, dt)
        k4 = _rates(
            t + dt,
            y4[0],
            y4[1],
            y4[2],
            tau,
            plant,
            gravity,
            disturbance_scale,
            integrate_controller,
            gains,
            trajectory_kind,
            trajectory_params,
        )
        y_next = _rk4_combine(y, k1, k2, k3, k4, dt)
        if not _finite(y_next):
            _save(state, held, y, tau, s)
            return DIVERGED, step
        y = y_next
    _save(state, held, y, tau, s)
    return OK, last_step


@njit(cache=True)
def _save(state: np.ndarray, held: np.ndarray, y, tau: Vec, s: Vec) -> None:
    for i in range(4):
        _store(state, 3 * i, y[i])
    _store(held, 0, tau)
    _store(held, 3, s)
