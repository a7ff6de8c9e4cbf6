"""The compiled inner loop: fixed-step RK4 of the plant under a sampled controller.

The controller runs every `control_steps` plant steps and its torque is held between
samples (zero-order hold). A law's states (the proposed law's integral of Eq. 7 and
adaptive gain of Eq. 31, the super-twisting's integral term w) either ride along in the
RK4 state, their rates evaluated in every stage (`digital=False`), or are stepped by
forward Euler at the samples (`digital=True`), as firmware would.

The plant and the controller's model are the closed-form dynamics of
`sims.robots.puma560.dynamics`, their coefficients computed once per call from the packed models.

`run_steps` advances a run from one step index to another and can be called again to
continue, so the Python driver can report progress and honour a cancel request between
chunks. It releases the GIL.

The import of the dispatch to the laws (`sims.controllers.kernel`) is one line: a kernel of
user laws (`sims.laws.kernel_module`) is this source with that line pointed at its own.
"""

from __future__ import annotations

import sys

import numpy as np
from numba import njit

from sims import controllers, metrics, parameters, trajectories
from sims.controllers import antsmc, ctpd, ntsmc, smc, sta, switching
from sims.controllers import kernel as controller_kernel
from sims.controllers.kernel import control, has_states, sample_rates, stage_rates, start_states
from sims.metrics import record_error, record_torque
from sims.parameters import MAX_JOINT_ANGLE
from sims.plumbing import kernel_cache, vector3
from sims.plumbing.vector3 import ZERO, Vec, add, scale, solve_spd, sub
from sims.robots.puma560 import dynamics as puma560_dynamics
from sims.robots.puma560 import friction
from sims.robots.puma560 import parameters as puma560_parameters
from sims.robots.puma560.dynamics import coefficients, dynamics
from sims.robots.puma560.friction import friction_torque, gaussian
from sims.trajectories import reference

OK, DIVERGED = 0, 1

# Columns of the record array.
TIME, Q, QD, Q_DES, QD_DES, QDD_DES, TORQUE, SLIDING, ADAPTIVE = 0, 1, 4, 7, 10, 13, 16, 19, 22
RECORD_COLUMNS = 25
# Layout of the state vector: q, qd, surface integral, adaptive gain (or the STA's w).
STATE_SIZE = 12


@njit(cache=True)
def _vec(a: np.ndarray, start: int) -> Vec:
    return (a[start], a[start + 1], a[start + 2])


@njit(cache=True)
def _store(a: np.ndarray, start: int, v: Vec) -> None:
    a[start], a[start + 1], a[start + 2] = v[0], v[1], v[2]


@njit(cache=True)
def _noisy(x: Vec, std: float, seed: int, sample: int, first_channel: int) -> Vec:
    if std == 0.0:
        return x
    return (
        x[0] + std * gaussian(seed, sample, first_channel),
        x[1] + std * gaussian(seed, sample, first_channel + 1),
        x[2] + std * gaussian(seed, sample, first_channel + 2),
    )


@njit(cache=True)
def _acceleration(M, bias, qd: Vec, tau: Vec, disturbance_scale: float) -> Vec:
    return solve_spd(M, sub(sub(tau, bias), friction_torque(qd, disturbance_scale)))  # Eq. (2)


@njit(cache=True, inline="always")
def _rates(y, tau, desired, plant_terms):
    """Time derivative of y = (q, qd, integral, adaptive gain) with the torque held.

    Args:
        desired: (q_des, qd_des, qdd_des) at the stage's time; only the controller's
            states read it, when they ride along in the RK4 state.
    """
    (plant_coefficients, disturbance_scale, integrate_controller, controller, gains, case, eps) = (
        plant_terms
    )
    q, qd = y[0], y[1]
    M, bias = dynamics(q, qd, plant_coefficients)
    qdd = _acceleration(M, bias, qd, tau, disturbance_scale)
    if not integrate_controller:
        return qd, qdd, ZERO, ZERO
    rates = stage_rates(
        controller,
        gains,
        case,
        eps,
        sub(q, desired[0]),
        sub(qd, desired[1]),
        desired[2],
        (y[2], y[3]),
    )
    return qd, qdd, rates[0], rates[1]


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
    plant_is_nominal: bool,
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
        state: (12,) q, qd, surface integral, adaptive gain (the super-twisting's w);
            updated in place.
        held: (6,) the held torque and the sliding variable of the last sample.
        acc: metric accumulators (see `sims.metrics`), updated in place.
        record: (rows, RECORD_COLUMNS) output; row k // stride gets step k.
        noise: (2,) standard deviations of the angle and rate noise.

    Returns:
        (status, step): OK and last_step, or DIVERGED and the step whose result was
        non-finite or beyond MAX_JOINT_ANGLE.
    """
    controller_has_states = has_states(controller)  # raises for an unknown code
    integrate_controller = controller_has_states and not digital
    # The N_GAINS gains as a tuple: calls pass it in registers, with no reference counting.
    gain_values = (gains[0], gains[1], gains[2], gains[3], gains[4], gains[5], gains[6],
                   gains[7], gains[8], gains[9])  # fmt: skip
    plant_coefficients = coefficients(plant, gravity)
    nominal_coefficients = coefficients(nominal, gravity)
    plant_terms = (
        plant_coefficients,
        disturbance_scale,
        integrate_controller,
        controller,
        gain_values,
        case,
        eps,
    )
    # Without noise the controller sees the state itself: its states' rates are the
    # first RK4 stage's, and without mismatch its M and bias too.
    measured_is_state = noise[0] == 0.0 and noise[1] == 0.0
    control_dt = control_steps * dt
    half = 0.5 * dt
    y = (_vec(state, 0), _vec(state, 3), _vec(state, 6), _vec(state, 9))
    tau, s = _vec(held, 0), _vec(held, 3)
    # The reference at the end of a step is the next step's: evaluate it once.
    q_des, qd_des, qdd_des = reference(trajectory_kind, trajectory_params, first_step * dt)
    for step in range(first_step, last_step):
        t = step * dt
        in_window = t >= window_start - 1e-12
        sampled = step % control_steps == 0
        if sampled:
            sample = step // control_steps
            q_meas = _noisy(y[0], noise[0], noise_seed, sample, 0)
            qd_meas = _noisy(y[1], noise[1], noise_seed, sample, 3)
            e, ed = sub(q_meas, q_des), sub(qd_meas, qd_des)
            if step == 0:
                first = start_states(controller, gain_values, case, eps, e, ed, (y[2], y[3]))
                y = (y[0], y[1], first[0], first[1])
            M, bias = dynamics(q_meas, qd_meas, nominal_coefficients)
            tau, s, surface = control(controller, gain_values, case, eps, M, bias, e, ed, qdd_des,
                                      y[2], y[3])  # fmt: skip
            tau = _clip(tau, torque_limit)
            record_torque(acc, t, in_window, tau)
            if digital and controller_has_states:  # forward Euler at the sample
                rates = sample_rates(
                    controller, gain_values, case, eps, e, ed, qdd_des, (y[2], y[3]), surface, s
                )
                y = (
                    y[0],
                    y[1],
                    add(y[2], scale(rates[0], control_dt)),
                    add(y[3], scale(rates[1], control_dt)),
                )
        record_error(acc, step, in_window, sub(y[0], q_des))
        if step % stride == 0 or step == n_steps:
            row = record[step // stride] if step % stride == 0 else record[record.shape[0] - 1]
            row[TIME] = t
            for column, value in ((Q, y[0]), (QD, y[1]), (Q_DES, q_des), (QD_DES, qd_des),
                                  (QDD_DES, qdd_des), (TORQUE, tau), (SLIDING, s),
                                  (ADAPTIVE, y[3])):  # fmt: skip
                _store(row, column, value)
        if step == n_steps:
            break
        if sampled and measured_is_state:
            if not plant_is_nominal:
                M, bias = dynamics(y[0], y[1], plant_coefficients)
            qdd = _acceleration(M, bias, y[1], tau, disturbance_scale)
            if integrate_controller:
                rates = sample_rates(
                    controller, gain_values, case, eps, e, ed, qdd_des, (y[2], y[3]), surface, s
                )
                k1 = (y[1], qdd, rates[0], rates[1])
            else:
                k1 = (y[1], qdd, ZERO, ZERO)
        else:
            k1 = _rates(y, tau, (q_des, qd_des, qdd_des), plant_terms)
        if integrate_controller:
            half_desired = reference(trajectory_kind, trajectory_params, t + half)
        else:
            half_desired = (q_des, qd_des, qdd_des)  # not read
        k2 = _rates(_stage(y, k1, half), tau, half_desired, plant_terms)
        k3 = _rates(_stage(y, k2, half), tau, half_desired, plant_terms)
        q_des, qd_des, qdd_des = reference(trajectory_kind, trajectory_params, (step + 1) * dt)
        k4 = _rates(_stage(y, k3, dt), tau, (q_des, qd_des, qdd_des), plant_terms)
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


KERNEL_MODULES = (sys.modules[__name__], controllers, switching, antsmc, smc, ntsmc, sta, ctpd,
                  controller_kernel, metrics, parameters, puma560_dynamics, puma560_parameters,
                  friction, trajectories, vector3)  # fmt: skip
kernel_cache.cover(KERNEL_MODULES)
