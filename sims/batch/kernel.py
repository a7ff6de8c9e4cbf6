"""The batch kernel: many runs of one controller, case, step and horizon advanced in
lockstep, one RK4 step of every run at a time.

Each run may have its own gains, plant (its closed-form coefficients), disturbance scale,
noise seed, torque limits and initial state. Every per-run quantity is an array whose
last, contiguous axis is the run ("lane"): `state[i, lane]` is the scalar kernel's
`state[i]`. The loop over the lanes of a step is straight-line code (sign, saturation and
every per-run condition are selects), so LLVM vectorises it: 4 runs per ymm register,
8 per zmm.

A run whose step gives a non-finite state or an angle beyond MAX_JOINT_ANGLE stops there,
as in `sims.integrator.run_steps`: its diverged step is recorded, its state is the one
before that step, and its lane is swapped with the last running lane, so the loop runs
over the running lanes only (a diverged run costs nothing after). `lane_run` follows the
swaps: the run held by each lane.

Asked for (`step_bucket` not empty), a separate pass after each recorded sample keeps, per
lane, the minimum and maximum of the sample's tracking error and applied torque in its time
bucket (`extremes`, EXTREMES_ROWS rows a bucket): what the dashboard's robustness bands
read of every run (`sims.batch.runner.run_batch(..., bucket_edges=...)`).

The plant and law functions come from one module, imported in the one line below:
`sims.batch.vector_laws` (vector math, this file) or `sims.batch.libm_laws` (the scalar
kernel's own functions: `sims/batch/kernel_libm.py`, generated from this file by
`python -m sims.batch.generate`, which gives the scalar kernel's bits).
"""

from __future__ import annotations

import sys

import numpy as np
from numba import literally, njit

from sims.batch import vector_laws as laws  # the dispatch (sims.batch.generate)
from sims.batch.vector_math import maximum, minimum, select, wide_vectors
from sims.controllers import TABLE
from sims.integrator import _noisy
from sims.metrics import (
    HAS_PREVIOUS,
    INITIAL_PERIOD,
    LAST_UNSETTLED_STEP,
    MAX_ERROR,
    PEAK_TORQUE,
    PEAK_TORQUE_INITIAL,
    PREVIOUS_TORQUE,
    SETTLE_TOLERANCE,
    SQUARED_ERROR,
    VARIATION,
    WINDOW_SAMPLES,
)
from sims.parameters import MAX_JOINT_ANGLE
from sims.plumbing import kernel_cache
from sims.plumbing.vector3 import add, scale, sub
from sims.trajectories import reference

RUNNING = -1  # diverged_step of a run that has not diverged
# Rows of a bucket in `extremes`: the error's minima (3 joints) and maxima, then the
# torque's minima and maxima.
EXTREMES_ROWS = 12
ERROR_LOW, ERROR_HIGH, TORQUE_LOW, TORQUE_HIGH = 0, 3, 6, 9
NOT_RECORDED = -1  # step_bucket of a step that records no sample in a bucket
# Lanes of a block. The arrays are (rows, LANES) flattened: with the row length a constant,
# LLVM sees that the rows of one array never overlap and vectorises without run-time checks.
LANES = 64
_STATES = tuple(row.states for row in TABLE)
_KERNEL = {"cache": True, "error_model": "numpy", "fastmath": laws.FLAGS}
_INLINE = {**_KERNEL, "inline": "always"}
_RECORD = {**_KERNEL, **laws.RECORD_OPTIONS}


@njit(**_INLINE)
def _at(row: int, lane: int) -> int:
    return row * LANES + lane


@njit(**_INLINE)
def _vec(a: np.ndarray, row: int, lane: int):
    return (a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)])


@njit(**_INLINE)
def _store(a: np.ndarray, row: int, lane: int, v) -> None:
    a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)] = v[0], v[1], v[2]


@njit(**_INLINE)
def _select_vec(condition: bool, a, b):
    return (
        select(condition, a[0], b[0]),
        select(condition, a[1], b[1]),
        select(condition, a[2], b[2]),
    )


@njit(**_INLINE)
def _gains(g: np.ndarray, lane: int):
    return (g[_at(0, lane)], g[_at(1, lane)], g[_at(2, lane)], g[_at(3, lane)], g[_at(4, lane)],
            g[_at(5, lane)], g[_at(6, lane)], g[_at(7, lane)], g[_at(8, lane)], g[_at(9,
            lane)])  # fmt: skip


@njit(**_INLINE)
def _coefficients(k: np.ndarray, lane: int):
    return (k[_at(0, lane)], k[_at(1, lane)], k[_at(2, lane)], k[_at(3, lane)], k[_at(4, lane)],
            k[_at(5, lane)], k[_at(6, lane)], k[_at(7, lane)], k[_at(8, lane)], k[_at(9,
            lane)], k[_at(10, lane)], k[_at(11, lane)], k[_at(12, lane)], k[_at(13,
            lane)], k[_at(14, lane)], k[_at(15, lane)], k[_at(16, lane)], k[_at(17,
            lane)], k[_at(18, lane)], k[_at(19, lane)], k[_at(20, lane)], k[_at(21,
            lane)], k[_at(22, lane)], k[_at(23, lane)], k[_at(24, lane)], k[_at(25,
            lane)], k[_at(26, lane)], k[_at(27, lane)], k[_at(28, lane)], k[_at(29,
            lane)], k[_at(30, lane)], k[_at(31, lane)], k[_at(32, lane)], k[_at(33,
            lane)], k[_at(34, lane)], k[_at(35, lane)], k[_at(36, lane)], k[_at(37,
            lane)], k[_at(38, lane)], k[_at(39, lane)], k[_at(40, lane)], k[_at(41,
            lane)], k[_at(42, lane)], k[_at(43, lane)], k[_at(44, lane)])  # fmt: skip


# Per-lane code has no inner loops and stores under no condition (selects instead): the
# loop vectoriser widens innermost, straight-line loops only.
@njit(**_RECORD)
def _torque_joint(acc, lane, j, initial, counts, tau_j) -> None:
    magnitude = abs(tau_j)
    acc[_at(PEAK_TORQUE + j, lane)] = maximum(acc[_at(PEAK_TORQUE + j, lane)], magnitude)
    peak_initial = acc[_at(PEAK_TORQUE_INITIAL + j, lane)]
    acc[_at(PEAK_TORQUE_INITIAL + j, lane)] = select(
        initial, maximum(peak_initial, magnitude), peak_initial
    )
    variation = abs(tau_j - acc[_at(PREVIOUS_TORQUE + j, lane)])
    acc[_at(VARIATION + j, lane)] = acc[_at(VARIATION + j, lane)] + select(counts, variation, 0.0)
    acc[_at(PREVIOUS_TORQUE + j, lane)] = tau_j


@njit(**_RECORD)
def _record_torque(acc: np.ndarray, lane: int, t: float, in_window: bool, tau) -> None:
    """`sims.metrics.record_torque` of one lane."""
    counts = in_window & (acc[_at(HAS_PREVIOUS, lane)] > 0.0)
    initial = t <= INITIAL_PERIOD
    _torque_joint(acc, lane, 0, initial, counts, tau[0])
    _torque_joint(acc, lane, 1, initial, counts, tau[1])
    _torque_joint(acc, lane, 2, initial, counts, tau[2])
    acc[_at(HAS_PREVIOUS, lane)] = 1.0


@njit(**_RECORD)
def _error_joint(acc, lane, j, in_window, e_j) -> None:
    largest = acc[_at(MAX_ERROR + j, lane)]
    acc[_at(MAX_ERROR + j, lane)] = select(in_window, maximum(largest, abs(e_j)), largest)
    squared = acc[_at(SQUARED_ERROR + j, lane)]
    acc[_at(SQUARED_ERROR + j, lane)] = squared + select(in_window, e_j * e_j, 0.0)


@njit(**_RECORD)
def _record_error(acc: np.ndarray, lane: int, step: int, in_window: bool, e) -> None:
    """`sims.metrics.record_error` of one lane."""
    worst = maximum(abs(e[0]), maximum(abs(e[1]), abs(e[2])))
    _error_joint(acc, lane, 0, in_window, e[0])
    _error_joint(acc, lane, 1, in_window, e[1])
    _error_joint(acc, lane, 2, in_window, e[2])
    acc[_at(WINDOW_SAMPLES, lane)] = acc[_at(WINDOW_SAMPLES, lane)] + select(in_window, 1.0, 0.0)
    unsettled = worst >= SETTLE_TOLERANCE
    last = acc[_at(LAST_UNSETTLED_STEP, lane)]
    acc[_at(LAST_UNSETTLED_STEP, lane)] = select(unsettled, float(step), last)


@njit(**_INLINE)
def _extend(extremes, row, lane, low, high, v) -> None:
    """The bucket's minima (rows row + low ..) and maxima (row + high ..) take in v; a NaN
    is ignored, as `app.views.envelope.envelope` does (the rows start at +inf and -inf)."""
    extremes[_at(row + low, lane)] = minimum(extremes[_at(row + low, lane)], v[0])
    extremes[_at(row + low + 1, lane)] = minimum(extremes[_at(row + low + 1, lane)], v[1])
    extremes[_at(row + low + 2, lane)] = minimum(extremes[_at(row + low + 2, lane)], v[2])
    extremes[_at(row + high, lane)] = maximum(extremes[_at(row + high, lane)], v[0])
    extremes[_at(row + high + 1, lane)] = maximum(extremes[_at(row + high + 1, lane)], v[1])
    extremes[_at(row + high + 2, lane)] = maximum(extremes[_at(row + high + 2, lane)], v[2])


@njit(**_INLINE)
def _finite(y) -> bool:
    inside = ((abs(y[0][0]) <= MAX_JOINT_ANGLE) & (abs(y[0][1]) <= MAX_JOINT_ANGLE)
              & (abs(y[0][2]) <= MAX_JOINT_ANGLE))  # fmt: skip
    total = 0.0
    for v in y:  # a tuple: unrolled by numba
        total += v[0] + v[1] + v[2]
    return inside & (total - total == 0.0)  # false for inf and NaN


@njit(**_INLINE)
def _state(a: np.ndarray, lane: int):
    return (_vec(a, 0, lane), _vec(a, 3, lane), _vec(a, 6, lane), _vec(a, 9, lane))


@njit(**_INLINE)
def _store_state(a: np.ndarray, lane: int, y) -> None:
    _store(a, 0, lane, y[0])
    _store(a, 3, lane, y[1])
    _store(a, 6, lane, y[2])
    _store(a, 9, lane, y[3])


# The model's rows in `model`: M's six entries (`vector3.Sym`'s order), then the bias.
MODEL_ROWS = 9


@njit(**_INLINE)
def _store_model(a: np.ndarray, lane: int, M, bias) -> None:
    for i in range(6):  # a tuple's items: unrolled
        a[_at(i, lane)] = M[i]
    _store(a, 6, lane, bias)


@njit(**_INLINE)
def _load_model(a: np.ndarray, lane: int):
    M = (a[_at(0, lane)], a[_at(1, lane)], a[_at(2, lane)], a[_at(3, lane)], a[_at(4, lane)],
         a[_at(5, lane)])  # fmt: skip
    return M, _vec(a, 6, lane)


# The law's passes are apart from the dynamics' (`_model_pass`, `_plant_pass`): with the
# vector laws each law is a specialisation of its own (a literal), and the dynamics, most
# of a compile, are then compiled once for every law.
@njit(**_KERNEL)
def _model_pass(n_active, measured_is_state, nominal_k, state, measured, model):
    """At a sample: the controllers' model (M and C qd + G, `nominal_k`) at the state as
    measured, into `model` (MODEL_ROWS rows)."""
    wide_vectors()
    for lane in range(n_active):
        q_meas = _select_vec(measured_is_state, _vec(state, 0, lane), _vec(measured, 0, lane))
        qd_meas = _select_vec(measured_is_state, _vec(state, 3, lane), _vec(measured, 3, lane))
        M, bias = laws.dynamics(q_meas, qd_meas, nominal_k)
        _store_model(model, lane, M, bias)


# Each pass below is one loop over the running lanes, compiled once: the loop is what LLVM
# vectorises, and the law and the math are inlined into it once (not once per RK4 stage).
@njit(**_KERNEL)
def _sample_pass(
    n_active,
    step,
    control_dt,
    digital,
    controller,
    has_states,
    case,
    eps,
    reference_now,
    measured_is_state,
    measured,
    model,
    gains,
    torque_limit,
    state,
    held,
    surface,
):
    """At a sample: the control on the model `_model_pass` made, its clip and the law's
    states stepped at the sample (digital), as `sims.integrator.run_steps`; `surface`
    gets what `sampled_state_rates` reads. (`step`: a user law's states start at step 0,
    `sims.batch.generate.USER_LAW_EDITS`.)"""
    q_des, qd_des, qdd_des = reference_now
    wide_vectors()
    for lane in range(n_active):
        y = _state(state, lane)
        noisy_q, noisy_qd = _vec(measured, 0, lane), _vec(measured, 3, lane)
        q_meas = _select_vec(measured_is_state, y[0], noisy_q)
        qd_meas = _select_vec(measured_is_state, y[1], noisy_qd)
        g = _gains(gains, lane)
        M, bias = _load_model(model, lane)
        tau, s, rates_input = laws.control(controller, g, case, eps, M, bias,
                                           sub(q_meas, q_des), sub(qd_meas, qd_des), qdd_des,
                                           y[2], y[3])  # fmt: skip
        limit = _vec(torque_limit, 0, lane)
        tau = (minimum(maximum(tau[0], -limit[0]), limit[0]),
               minimum(maximum(tau[1], -limit[1]), limit[1]),
               minimum(maximum(tau[2], -limit[2]), limit[2]))  # fmt: skip
        if has_states:  # digital: forward Euler at the sample
            rates = laws.sampled_state_rates(controller, g, rates_input, s)
            stepped = add(y[2], scale(rates[0], control_dt)), add(y[3], scale(rates[1], control_dt))
            _store(state, 6, lane, _select_vec(digital, stepped[0], y[2]))
            _store(state, 9, lane, _select_vec(digital, stepped[1], y[3]))
        _store(held, 0, lane, tau)
        _store(held, 3, lane, s)
        _store(surface, 0, lane, rates_input)


@njit(**_KERNEL)
def _sample_metrics_pass(n_active, step, t, in_window, q_des, state, held, acc):
    """At a sample, after the control: the metrics of its held torque and its error."""
    wide_vectors()
    for lane in range(n_active):
        _record_torque(acc, lane, t, in_window, _vec(held, 0, lane))
        _record_error(acc, lane, step, in_window, sub(_vec(state, 0, lane), q_des))


@njit(**_KERNEL)
def _error_pass(n_active, step, in_window, q_des, state, acc):
    wide_vectors()
    for lane in range(n_active):
        _record_error(acc, lane, step, in_window, sub(_vec(state, 0, lane), q_des))


@njit(**_KERNEL)
def _bucket_pass(n_active, q_des, state, held, bucket):
    """A recorded sample into its bucket's EXTREMES_ROWS rows: the tracking error
    q - q_des and the applied (clipped, held) torque, as the scalar kernel records them."""
    wide_vectors()
    for lane in range(n_active):
        _extend(bucket, 0, lane, ERROR_LOW, ERROR_HIGH, sub(_vec(state, 0, lane), q_des))
        _extend(bucket, 0, lane, TORQUE_LOW, TORQUE_HIGH, _vec(held, 0, lane))


@njit(**_KERNEL)
def _plant_pass(n_active, h, plant, disturbance, state, held, k_in, staged, keep_staged, k_out):
    """The plant's rates at y + h k_in under the held torque: q' and q'' into k_out's rows
    0-5, and y + h k_in into `staged` if `keep_staged` (the law's pass reads it)."""
    wide_vectors()
    for lane in range(n_active):
        y = laws.stage(_state(state, lane), _state(k_in, lane), h)
        M, bias = laws.dynamics(y[0], y[1], _coefficients(plant, lane))
        qdd = laws.acceleration(M, bias, y[1], _vec(held, 0, lane), disturbance[lane])
        _store(k_out, 0, lane, y[1])
        _store(k_out, 3, lane, qdd)
        if keep_staged:  # the same for every lane: a loop of each kind
            _store_state(staged, lane, y)


@njit(**_KERNEL)
def _sampled_law_pass(n_active, controller, gains, held, surface, k):
    """The law's states' rates at a sample whose measurement is the state, from the
    sample's `surface` and s, into k's rows 6-11."""
    wide_vectors()
    for lane in range(n_active):
        rates = laws.sampled_state_rates(controller, _gains(gains, lane), _vec(surface, 0, lane),
                                         _vec(held, 3, lane))  # fmt: skip
        _store(k, 6, lane, rates[0])
        _store(k, 9, lane, rates[1])


@njit(**_KERNEL)
def _law_pass(n_active, desired, controller, case, eps, gains, staged, k):
    """The law's states' rates at the staged state (`_plant_pass`) into k's rows 6-11."""
    wide_vectors()
    for lane in range(n_active):
        y = _state(staged, lane)
        rates = laws.state_rates(controller, _gains(gains, lane), case, eps, sub(y[0], desired[0]),
                                 sub(y[1], desired[1]), (y[2], y[3]))  # fmt: skip
        _store(k, 6, lane, rates[0])
        _store(k, 9, lane, rates[1])


@njit(**_KERNEL)
def _combine_pass(n_active, step, dt, state, k1, k2, k3, k4, diverged_step) -> int:
    """y += the RK4 combination; a lane whose result is not finite keeps its state and is
    marked diverged at `step`. Returns how many diverged."""
    diverged = 0
    wide_vectors()
    for lane in range(n_active):
        y = _state(state, lane)
        y_next = laws.rk4_combine(y, _state(k1, lane), _state(k2, lane), _state(k3, lane),
                                  _state(k4, lane), dt)  # fmt: skip
        finite = _finite(y_next)
        _store_state(
            state,
            lane,
            (
                _select_vec(finite, y_next[0], y[0]),
                _select_vec(finite, y_next[1], y[1]),
                _select_vec(finite, y_next[2], y[2]),
                _select_vec(finite, y_next[3], y[3]),
            ),
        )
        diverged_step[lane] = select(finite, diverged_step[lane], step)
        diverged += select(finite, 0, 1)
    return diverged


@njit(**_KERNEL)
def _noiseless(n_active: int, noise: np.ndarray) -> bool:
    """No running lane senses noise: the controllers see the state itself. (A function: its
    result is a run-time bool, where a literal True would compile the passes it reaches
    once more, for the literal.)"""
    for lane in range(n_active):
        if noise[_at(0, lane)] != 0.0 or noise[_at(1, lane)] != 0.0:
            return False
    return True


@njit(**_KERNEL)
def _swap(a: np.ndarray, i: int, j: int) -> None:
    for row in range(a.size // LANES):
        a[_at(row, i)], a[_at(row, j)] = a[_at(row, j)], a[_at(row, i)]


@njit(**_KERNEL)
def _swap_lanes(
    i,
    j,
    gains,
    plant,
    disturbance,
    noise,
    noise_seed,
    torque_limit,
    state,
    held,
    acc,
    extremes,
    lane_run,
    diverged_step,
) -> None:
    for a in (gains, plant, noise, torque_limit, state, held, acc, extremes):
        _swap(a, i, j)
    disturbance[i], disturbance[j] = disturbance[j], disturbance[i]
    noise_seed[i], noise_seed[j] = noise_seed[j], noise_seed[i]
    lane_run[i], lane_run[j] = lane_run[j], lane_run[i]
    diverged_step[i], diverged_step[j] = diverged_step[j], diverged_step[i]


@njit(**{**_KERNEL, "nogil": True})
def advance(
    first_step,
    last_step,
    n_steps,
    dt,
    control_steps,
    digital,
    controller,
    case,
    eps,
    trajectory_kind,
    trajectory_params,
    nominal,
    gains,
    plant,
    disturbance,
    noise,
    noise_seed,
    torque_limit,
    window_start,
    state,
    held,
    acc,
    lane_run,
    diverged_step,
    n_active,
    step_bucket,
    extremes,
):
    """Advance the running lanes 0 .. n_active - 1 through steps first_step ..
    last_step - 1 (step n_steps only samples and records its metrics).

    Args:
        controller: the law's kernel code (with the vector laws a compile-time constant:
            one specialisation per law; with libm the scalar kernel's own calls).
        case, eps, dt, the trajectory and the window: shared by the batch.
        Every per-lane array is (rows, LANES) flattened (`_at`); n_active <= LANES.
        nominal: (45, LANES) the coefficients of the controllers' model in lane 0.
        gains (10,), plant (45: coefficients), noise (2: the angle and rate noise's
            standard deviations), torque_limit (3,) rows per lane; disturbance,
            noise_seed, lane_run (the run of each lane) and diverged_step (RUNNING or its
            step): one value per lane.
        state (12 rows), held (6), acc (21): as the scalar kernel's, per lane; updated.
        step_bucket: per step 0 .. n_steps, the bucket its recorded sample goes into, or
            NOT_RECORDED; empty: no buckets (the bucket pass is not run).
        extremes: (buckets * EXTREMES_ROWS rows) per lane, the minima from +inf and the
            maxima from -inf; updated (empty without buckets).

    Returns:
        The number of lanes still running (they come first).
    """
    literally(controller)  # one specialisation per law, its dispatch folded away: no branch
    has_states = _STATES[controller] > 0
    integrate_controller = has_states and not digital
    nominal_k = _coefficients(nominal, 0)
    measured_is_state = _noiseless(n_active, noise)
    measured = np.zeros(6 * LANES)
    surface = np.zeros(3 * LANES)
    zeros = np.zeros(12 * LANES)  # y + 0 * zeros is y: the stage of k1
    # The law's rows of the stages (6-11) stay zero unless its states ride along.
    k1, k2 = np.zeros(12 * LANES), np.zeros(12 * LANES)
    k3, k4 = np.zeros(12 * LANES), np.zeros(12 * LANES)
    model = np.zeros(MODEL_ROWS * LANES)
    staged = np.zeros(12 * LANES)
    control_dt = control_steps * dt
    bucketed = step_bucket.size > 0
    for step in range(first_step, last_step):
        t = step * dt
        in_window = t >= window_start - 1e-12
        sampled = step % control_steps == 0
        final = step == n_steps
        if sampled and not measured_is_state:
            sample = step // control_steps
            for lane in range(n_active):
                _store(measured, 0, lane, _noisy(_vec(state, 0, lane), noise[_at(0, lane)],
                                                 noise_seed[lane], sample, 0))  # fmt: skip
                _store(measured, 3, lane, _noisy(_vec(state, 3, lane), noise[_at(1, lane)],
                                                 noise_seed[lane], sample, 3))  # fmt: skip
        now = reference(trajectory_kind, trajectory_params, t)
        if sampled:
            _model_pass(n_active, measured_is_state, nominal_k, state, measured, model)
            _sample_pass(
                n_active,
                step,
                control_dt,
                digital,
                controller,
                has_states,
                case,
                eps,
                now,
                measured_is_state,
                measured,
                model,
                gains,
                torque_limit,
                state,
                held,
                surface,
            )
            _sample_metrics_pass(n_active, step, t, in_window, now[0], state, held, acc)
        else:
            _error_pass(n_active, step, in_window, now[0], state, acc)
        if bucketed and step_bucket[step] != NOT_RECORDED:
            # The bucket's rows as an array of their own: their offsets are then constants,
            # and the pass is vectorised (with a run-time row offset it is not).
            first_row = step_bucket[step] * EXTREMES_ROWS * LANES
            _bucket_pass(
                n_active,
                now[0],
                state,
                held,
                extremes[first_row : first_row + EXTREMES_ROWS * LANES],
            )
        if final:  # the last step only samples and records its metrics
            break
        half = reference(trajectory_kind, trajectory_params, t + 0.5 * dt)
        following = reference(trajectory_kind, trajectory_params, (step + 1) * dt)
        # k1 .. k4: the plant's rates at each stage, then the law's if its states ride along.
        _plant_pass(n_active, 0.0, plant, disturbance, state, held, zeros, staged,
                    integrate_controller, k1)  # fmt: skip
        if integrate_controller:
            if sampled and measured_is_state:  # the law's rates are the sample's
                _sampled_law_pass(n_active, controller, gains, held, surface, k1)
            else:
                _law_pass(n_active, (now[0], now[1]), controller, case, eps, gains, staged, k1)
        _plant_pass(n_active, 0.5 * dt, plant, disturbance, state, held, k1, staged,
                    integrate_controller, k2)  # fmt: skip
        if integrate_controller:
            _law_pass(n_active, (half[0], half[1]), controller, case, eps, gains, staged, k2)
        _plant_pass(n_active, 0.5 * dt, plant, disturbance, state, held, k2, staged,
                    integrate_controller, k3)  # fmt: skip
        if integrate_controller:
            _law_pass(n_active, (half[0], half[1]), controller, case, eps, gains, staged, k3)
        _plant_pass(n_active, dt, plant, disturbance, state, held, k3, staged,
                    integrate_controller, k4)  # fmt: skip
        if integrate_controller:
            _law_pass(n_active, (following[0], following[1]), controller, case, eps, gains,
                      staged, k4)  # fmt: skip
        diverged = _combine_pass(n_active, step, dt, state, k1, k2, k3, k4, diverged_step)
        if diverged:
            for lane in range(n_active - 1, -1, -1):
                if diverged_step[lane] == step:
                    _swap_lanes(
                        lane,
                        n_active - 1,
                        gains,
                        plant,
                        disturbance,
                        noise,
                        noise_seed,
                        torque_limit,
                        state,
                        held,
                        acc,
                        extremes,
                        lane_run,
                        diverged_step,
                    )
                    _swap(measured, lane, n_active - 1)
                    n_active -= 1
    return n_active


KERNEL_MODULES = (sys.modules[__name__], *laws.SOURCES)
kernel_cache.cover(KERNEL_MODULES)
