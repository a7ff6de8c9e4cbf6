"""The arm kernel's loop: fixed-step RK4 of an n-joint robot under a sampled controller.

The twin of `sims.integrator` (the PUMA560's closed-form kernel) for any robot: the same
zero-order hold, the same choice of riding the law's states in the RK4 state
(`digital=False`) or stepping them by forward Euler at the samples (`digital=True`), the
same reuse of the sample's model in the first stage when nothing separates the measured
state from the plant's. The dynamics are the robot's bodies' arrays
(`sims.robots.compiled`); the friction is Eq. (45)'s form with the robot's coefficients,
plus the sines its sidecar adds (functions of time), all scaled by the disturbance scale.

Arrays: the state (4n,) is q, qd and the law's two states per joint; `held` (2n,) the
held torque and the sliding variable; the record's columns are
`sims.simulation.record_blocks(n)`'s. The loop allocates nothing: its arrays are views of
the caller's `new_scratch(n)`, so that it runs without numba's reference counts
(`_nrt=False`), whose atomic updates cost it more than its dynamics (docs/performance.md,
"Robots").

The import of the dispatch to the laws (`sims.arm.laws`) is one line: a kernel of user
laws (`sims.laws.kernel_module.build_arm`) is this source with that line pointed at its own.
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from sims import controllers, metrics, parameters, trajectories
from sims.arm import laws, reference
from sims.arm import plant as packing
from sims.arm.laws import has_states, joint_law, joint_start
from sims.arm.reference import reference_rows
from sims.controllers import antsmc, ctpd, ntsmc, smc, sta, switching
from sims.controllers import kernel as controller_kernel
from sims.metrics import record_error, record_torque
from sims.parameters import MAX_JOINT_ANGLE
from sims.plumbing import kernel_cache
from sims.robots import compiled
from sims.robots.compiled import mass_and_bias, solve_spd
from sims.robots.puma560 import friction
from sims.robots.puma560.friction import gaussian

OK, DIVERGED = 0, 1
PLANT_NOISE_SEED_OFFSET = 2**31  # the friction noise's draws apart from the measurements'


@njit(cache=True, inline="always")
def disturbance_rows(disturbances: np.ndarray, t: float, out: np.ndarray) -> None:
    """The sidecar's sines summed on each joint at a step's start t, its midpoint and its
    end, into rows 0, 1, 2 of `out` (3, n); both kernels'. Each sine's sine and cosine are
    taken once, at t, and carried to the stages by the angle sum
    sin(w t + a) = sin(w t) cos a + cos(w t) sin a, a = w dt / 2 or w dt
    (`sims.arm.plant.disturbance_array`)."""
    n = out.shape[1]
    for row in range(3):
        for j in range(n):
            out[row, j] = 0.0
    for k in range(disturbances.shape[0]):
        phase = disturbances[k, packing.FREQUENCY] * t
        sine, cosine = math.sin(phase), math.cos(phase)
        at_midpoint = (sine * disturbances[k, packing.HALF_STEP_COS]
                       + cosine * disturbances[k, packing.HALF_STEP_SIN])  # fmt: skip
        at_end = (
            sine * disturbances[k, packing.STEP_COS] + cosine * disturbances[k, packing.STEP_SIN]
        )
        for j in range(n):
            amplitude = disturbances[k, packing.AMPLITUDE + j]
            out[0, j] += amplitude * sine
            out[1, j] += amplitude * at_midpoint
            out[2, j] += amplitude * at_end


@njit(cache=True, inline="always")
def _friction(y, disturbance, coefficients, scale, torque_noise, out) -> None:
    """Eq. (45)'s form at the rates y[1] with the robot's coefficients, plus its sines'
    torque `disturbance` (n,) and the step's noise torque, times `scale`."""
    n = out.shape[0]
    for j in range(n):
        qd = y[1, j]
        viscous_and_coulomb = coefficients[j, 0] * qd + coefficients[j, 1] * np.sign(qd)
        if coefficients[j, 2] != 0.0:  # a sine a step less where there is none (planar2's)
            viscous_and_coulomb += coefficients[j, 2] * np.sin(qd)
        out[j] = (viscous_and_coulomb + torque_noise[j] + disturbance[j]) * scale


@njit(cache=True, inline="always")
def _acceleration(M, bias, y, tau, disturbance, terms, out, work) -> None:
    """out[1] = qdd = M^-1 (tau - C qd - G - F(qd, t)), Eq. (2) with the friction F, at the
    rates y[1], the sines' torque at the stage's time `disturbance` (n,)."""
    coefficients, scale, rhs, torque_noise = terms
    _friction(y, disturbance, coefficients, scale, torque_noise, rhs)
    n = rhs.shape[0]
    for j in range(n):
        rhs[j] = tau[j] - bias[j] - rhs[j]
    solve_spd(M, rhs, rhs, work)
    for j in range(n):
        out[1, j] = rhs[j]


@njit(cache=True, inline="always")
def _rates(y, tau, disturbance, desired, bodies, gravity, terms, law, M, bias, out,
           work) -> None:  # fmt: skip
    """Time derivative of y = (q, qd, x1, x2) with the torque held, into `out`.

    Args:
        disturbance: (n,) the sidecar's sines at the stage's time (`disturbance_rows`).
        desired: (3, n) q_des, qd_des, qdd_des at t; read when the law's states ride along.
        law: (integrate its states, code, gains, case, eps).
    """
    integrate, controller, gains, case, eps = law
    mass_and_bias(y, bodies, gravity, M, bias, work)
    _acceleration(M, bias, y, tau, disturbance, terms, out, work)
    n = y.shape[1]
    for j in range(n):
        out[0, j] = y[1, j]
        if integrate:
            e, ed = y[0, j] - desired[0, j], y[1, j] - desired[1, j]
            _, _, r1, r2 = joint_law(controller, gains, case, eps, e, ed, desired[2, j],
                                     y[2, j], y[3, j])  # fmt: skip
            out[2, j], out[3, j] = r1, r2
        else:
            out[2, j], out[3, j] = 0.0, 0.0


@njit(cache=True, inline="always")
def _stage(y, k, h, out) -> None:
    for i in range(4):
        for j in range(y.shape[1]):
            out[i, j] = y[i, j] + h * k[i, j]


@njit(cache=True, inline="always")
def _rk4_combine(y, k1, k2, k3, k4, dt, out) -> None:
    sixth = dt / 6.0
    for i in range(4):
        for j in range(y.shape[1]):
            out[i, j] = y[i, j] + ((k1[i, j] + k4[i, j]) + (k2[i, j] + k3[i, j]) * 2.0) * sixth


@njit(cache=True, inline="always")
def _finite(y) -> bool:
    total = 0.0
    for j in range(y.shape[1]):
        if abs(y[0, j]) > MAX_JOINT_ANGLE:
            return False
        total += y[0, j] + y[1, j] + y[2, j] + y[3, j]
    return np.isfinite(total)


# Rows of `new_scratch`: (4, n) states and stages, (3, n) references, (2, n) pairs, then
# single rows of n, then M's n rows.
_Y, _Y_NEXT, _STAGE, _K1, _K2, _K3, _K4 = 0, 4, 8, 12, 16, 20, 24
_MEASURED, _DESIRED, _HALF_DESIRED, _X_RATES = 28, 30, 33, 36
_TAU, _S, _V, _E, _ED, _BIAS, _RHS, _TORQUE_NOISE = 38, 39, 40, 41, 42, 43, 44, 45
_DISTURBANCE = 46  # (3, n): the sines' torques at a step's start, midpoint and end
_M = 49


def new_scratch(n: int) -> np.ndarray:
    """The arrays `run_steps` of an n-joint robot works in, as one (_M + n, n) array."""
    return np.zeros((_M + n, n))


@njit(cache=True, nogil=True, error_model="numpy", _nrt=False)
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
    friction_coefficients: np.ndarray,
    disturbances: np.ndarray,
    disturbance_scale: float,
    noise: np.ndarray,
    noise_seed: int,
    window_start: float,
    state: np.ndarray,
    held: np.ndarray,
    acc: np.ndarray,
    stride: int,
    record: np.ndarray,
    work: np.ndarray,
    scratch: np.ndarray,
):
    """Advance the run through steps first_step .. last_step - 1 (step n_steps only
    samples and records the final state), as `sims.integrator.run_steps` does.

    Args:
        plant, nominal: (n, BODY_COLUMNS) bodies (`sims.robots.compiled.pack`).
        friction_coefficients: (n, 4); disturbances: (k, AMPLITUDE + n) (`sims.arm.plant`).
        state: (4n,) q, qd, x1, x2, updated in place; held: (2n,) tau and s.
        acc: metric accumulators of n joints (`sims.metrics.new_accumulators(n)`).
        record: (rows, 1 + 8n) output; row k // stride gets step k.
        work: the dynamics' scratch (`sims.robots.compiled.new_work(n)`).
        scratch: the loop's arrays (`new_scratch(n)`).

    Returns:
        (status, step): OK and last_step, or DIVERGED and the step whose result was
        non-finite or beyond MAX_JOINT_ANGLE.
    """
    n = plant.shape[0]
    controller_has_states = has_states(controller)  # raises for an unknown code
    integrate_controller = controller_has_states and not digital
    law = (integrate_controller, controller, gains, case, eps)
    # Every array the loop uses is a view of `scratch` (the kernel runs without numba's
    # reference counts, whose atomic updates around each helper's arrays cost more than the
    # dynamics: docs/performance.md).
    y, y_next, y_stage = (
        scratch[_Y : _Y + 4],
        scratch[_Y_NEXT : _Y_NEXT + 4],
        scratch[_STAGE : _STAGE + 4],
    )
    k1, k2 = scratch[_K1 : _K1 + 4], scratch[_K2 : _K2 + 4]
    k3, k4 = scratch[_K3 : _K3 + 4], scratch[_K4 : _K4 + 4]
    measured = scratch[_MEASURED : _MEASURED + 2]  # q, qd as the controller senses them
    desired = scratch[_DESIRED : _DESIRED + 3]  # q_des, qd_des, qdd_des at t
    half_desired = scratch[_HALF_DESIRED : _HALF_DESIRED + 3]  # and at t + dt / 2
    x_rates = scratch[_X_RATES : _X_RATES + 2]
    tau, s, v, e, ed = scratch[_TAU], scratch[_S], scratch[_V], scratch[_E], scratch[_ED]
    bias, rhs, torque_noise = scratch[_BIAS], scratch[_RHS], scratch[_TORQUE_NOISE]
    disturbance = scratch[_DISTURBANCE : _DISTURBANCE + 3]
    at_start, at_midpoint, at_end = disturbance[0], disturbance[1], disturbance[2]
    M = scratch[_M : _M + n]
    noisy_plant = False
    for j in range(n):
        torque_noise[j] = 0.0  # the friction's Gaussian torque, held over a step
        noisy_plant = noisy_plant or friction_coefficients[j, 3] != 0.0
    terms = (friction_coefficients, disturbance_scale, rhs, torque_noise)
    for i in range(4):
        for j in range(n):
            y[i, j] = state[i * n + j]
    for j in range(n):
        tau[j], s[j] = held[j], held[n + j]
    measured_is_state = noise[0] == 0.0 and noise[1] == 0.0
    control_dt = control_steps * dt
    half = 0.5 * dt
    blocks = (1, 1 + n, 1 + 2 * n, 1 + 3 * n, 1 + 4 * n, 1 + 5 * n, 1 + 6 * n, 1 + 7 * n)
    last_row = record.shape[0] - 1
    # The reference at the end of a step is the next step's: evaluate it once.
    reference_rows(trajectory_kind, trajectory_params, first_step * dt, desired)
    for step in range(first_step, last_step):
        t = step * dt
        in_window = t >= window_start - 1e-12
        sampled = step % control_steps == 0
        if sampled:
            sample = step // control_steps
            for j in range(n):  # q's noise draws, then qd's: channels j of two keys
                measured[0, j] = y[0, j]
                measured[1, j] = y[1, j]
                if noise[0] != 0.0:
                    measured[0, j] += noise[0] * gaussian(noise_seed, 2 * sample, j)
                if noise[1] != 0.0:
                    measured[1, j] += noise[1] * gaussian(noise_seed, 2 * sample + 1, j)
                e[j], ed[j] = measured[0, j] - desired[0, j], measured[1, j] - desired[1, j]
            if step == 0:
                for j in range(n):
                    y[2, j], y[3, j] = joint_start(controller, gains, case, eps, e[j], ed[j],
                                                   y[2, j], y[3, j])  # fmt: skip
            mass_and_bias(measured, nominal, gravity, M, bias, work)
            for j in range(n):
                v[j], s[j], x_rates[0, j], x_rates[1, j] = joint_law(
                    controller, gains, case, eps, e[j], ed[j], desired[2, j], y[2, j], y[3, j]
                )
            for i in range(n):  # tau = C qd + G + M v, clipped to the limit
                total = bias[i]
                for j in range(n):
                    total += M[i, j] * v[j]
                tau[i] = min(max(total, -torque_limit[i]), torque_limit[i])
            record_torque(acc, t, in_window, tau)
            if digital and controller_has_states:  # forward Euler at the sample
                for j in range(n):
                    y[2, j] += x_rates[0, j] * control_dt
                    y[3, j] += x_rates[1, j] * control_dt
        for j in range(n):
            e[j] = y[0, j] - desired[0, j]
        record_error(acc, step, in_window, e)
        if step % stride == 0 or step == n_steps:
            row = step // stride if step % stride == 0 else last_row
            record[row, 0] = t
            for j in range(n):
                record[row, blocks[0] + j], record[row, blocks[1] + j] = y[0, j], y[1, j]
                record[row, blocks[2] + j] = desired[0, j]
                record[row, blocks[3] + j] = desired[1, j]
                record[row, blocks[4] + j] = desired[2, j]
                record[row, blocks[5] + j], record[row, blocks[6] + j] = tau[j], s[j]
                record[row, blocks[7] + j] = y[3, j]
        if step == n_steps:
            break
        if noisy_plant:  # its own key space: the measurement noise's seed, moved by 2^31
            for j in range(n):
                draw = gaussian(noise_seed + PLANT_NOISE_SEED_OFFSET, step, j)
                torque_noise[j] = friction_coefficients[j, 3] * draw
        disturbance_rows(disturbances, t, disturbance)
        if sampled and measured_is_state:
            if not plant_is_nominal:
                mass_and_bias(y, plant, gravity, M, bias, work)
            _acceleration(M, bias, y, tau, at_start, terms, k1, work)
            for j in range(n):  # the law's rates at the sample are its states' here
                k1[0, j] = y[1, j]
                k1[2, j] = x_rates[0, j] if integrate_controller else 0.0
                k1[3, j] = x_rates[1, j] if integrate_controller else 0.0
        else:
            _rates(y, tau, at_start, desired, plant, gravity, terms, law, M, bias, k1, work)
        if integrate_controller:
            reference_rows(trajectory_kind, trajectory_params, t + half, half_desired)
        _stage(y, k1, half, y_stage)
        _rates(y_stage, tau, at_midpoint, half_desired, plant, gravity, terms, law, M, bias, k2,
               work)  # fmt: skip
        _stage(y, k2, half, y_stage)
        _rates(y_stage, tau, at_midpoint, half_desired, plant, gravity, terms, law, M, bias, k3,
               work)  # fmt: skip
        reference_rows(trajectory_kind, trajectory_params, (step + 1) * dt, desired)
        _stage(y, k3, dt, y_stage)
        _rates(y_stage, tau, at_end, desired, plant, gravity, terms, law, M, bias, k4, work)
        _rk4_combine(y, k1, k2, k3, k4, dt, y_next)
        if not _finite(y_next):
            _save(state, held, y, tau, s)
            return DIVERGED, step
        y, y_next = y_next, y
    _save(state, held, y, tau, s)
    return OK, last_step


@njit(cache=True, inline="always")
def _save(state: np.ndarray, held: np.ndarray, y, tau, s) -> None:
    n = y.shape[1]
    for i in range(4):
        for j in range(n):
            state[i * n + j] = y[i, j]
    for j in range(n):
        held[j], held[n + j] = tau[j], s[j]


KERNEL_MODULES = (sys.modules[__name__], laws, reference, packing, controllers, switching,
                  antsmc, smc, ntsmc, sta, ctpd, controller_kernel, metrics, parameters,
                  trajectories, compiled, friction)  # fmt: skip
kernel_cache.cover(KERNEL_MODULES)
