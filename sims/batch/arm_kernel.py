"""The n-joint batch kernel: many runs of one robot under one controller, case, step and
horizon advanced in lockstep, one RK4 step of every run at a time; the arm kernel
(`sims.arm.integrator`) over a block of LANES runs.

Each run ("lane") may have its own plant (its bodies, from the Monte Carlo's mismatch),
gains, disturbance scale, noise levels and seed, torque limits and initial state; the
nominal model, the friction and the sidecar's sines are the robot's, shared. Every per-lane
quantity is an array (rows, LANES) flattened, `a[_at(row, lane)]` being the arm kernel's
`a[row]` of that run: the plant (n * BODY_COLUMNS rows, body i's column c in row
i * BODY_COLUMNS + c), the state (4n: q, qd, x1, x2), the held torque and sliding variable
(2n), the metric accumulators (`sims.metrics.layout(n)`), the gains (N_GAINS), the torque
limits (n) and the noise levels (2).

The loops over the joints (the bodies of the Newton-Euler and composite-inertia passes,
the rows of the L D L^T factor) are outside; each innermost loop runs over the lanes,
contiguous and straight-line (selects, not branches), so that LLVM vectorises it.

The arithmetic is the arm kernel's, operation for operation (the same vector algebra,
`sims.robots.compiled`'s own helpers, no fast-math); only the math differs with
`vector_math`: True takes the cosines and sines of the angles, the friction's sines of
the rates and the laws' fractional powers from `sims.batch.vector_math` (branch-free
polynomials within 2 ulp, vectorised with the loop), False takes libm's, as the arm
kernel does, and then every run equals the arm kernel's bit for bit (its lanes' libm calls
are not vectorised: the checking twin, not the fast one).

A run whose step gives a non-finite state or an angle beyond MAX_JOINT_ANGLE stops there,
as in `sims.arm.integrator.run_steps`: its diverged step is recorded, its state is the one
before that step, and its lane is swapped with the last running lane, so the loops run
over the running lanes only. `lane_run` follows the swaps: the run each lane holds.

Asked for (`step_bucket` not empty), a pass after each recorded sample keeps, per lane,
the minimum and maximum of the sample's tracking error and applied torque of each joint in
its time bucket (`extremes`, `extremes_rows(n)` rows a bucket), as the PUMA560's batch
kernel does (`sims.batch.kernel`): what the dashboard's robustness bands read
(`sims.batch.runner.run_batch(..., bucket_edges=...)`). Without buckets the arrays are
empty and the pass is not run: one compiled kernel serves both.

The built-in laws only: a user law's per-joint function may branch, and runs on the arm
kernel (`sims.simulate`).
"""

from __future__ import annotations

import math
import sys

import numpy as np
from numba import njit

from sims.arm import integrator as arm_integrator
from sims.arm.integrator import PLANT_NOISE_SEED_OFFSET, disturbance_rows
from sims.arm.laws import has_states, joint_law
from sims.arm.reference import reference_into
from sims.batch import vector_laws
from sims.batch.vector_math import cos as vector_cos
from sims.batch.vector_math import maximum, minimum, select, wide_vectors
from sims.batch.vector_math import sin as vector_sin
from sims.controllers import ANTSMC, CTPD, NTSMC, SMC, STA
from sims.metrics import INITIAL_PERIOD, SETTLE_TOLERANCE, layout
from sims.parameters import MAX_JOINT_ANGLE
from sims.plumbing import kernel_cache
from sims.plumbing.vector3 import add
from sims.robots.compiled import (
    ARMATURE,
    AXIS_SIGN,
    BODY_COLUMNS,
    FIRST_MOMENT,
    INERTIA,
    MASS,
    TRANSLATION,
    _body_rotation,  # the arm kernel's own arithmetic, so that the lanes round as it does
    _body_vec,
    _inertia_in_parent,
    _transmit,
    body_vec2,
    outward_body,
    plane_gravity,
    plane_inertia_in_parent,
    plane_outward_body,
    plane_rotation,
    plane_transmit,
    plane_turned,
    sym_sum,
    turned,
)
from sims.robots.puma560.friction import gaussian

RUNNING = -1  # diverged_step of a run that has not diverged
NOT_RECORDED = -1  # step_bucket of a step that records no sample in a bucket (the PUMA's too)
# Blocks of n rows of a bucket in `extremes`: the error's minima and maxima, the torque's.
ERROR_LOW, ERROR_HIGH, TORQUE_LOW, TORQUE_HIGH = 0, 1, 2, 3
EXTREMES_PER_JOINT = 4
VECTOR_LAWS = (ANTSMC, SMC, NTSMC, STA, CTPD)  # the codes of the laws `_law` has vector forms of
# Lanes of a block: with the row length a constant, the offsets of an array's rows are
# multiples of it that LLVM can reason about (32 and 128 ran no faster on puma560_6dof).
LANES = 64
_KERNEL = {"cache": True, "error_model": "numpy"}  # no fast-math: each operation rounds as written
_INLINE = {**_KERNEL, "inline": "always"}

# Rows of a body's scratch (the arm kernel's `work`): its rotation into its parent, and the
# force and moment its motion needs, from the outward pass for the inward one.
_BODY_ROTATION, _BODY_FORCE, _BODY_MOMENT = 0, 9, 12
_PER_BODY = 15
# The same of a planar chain's body: the rotation's in-plane block, the in-plane force, the
# moment about z.
_PLANE_ROTATION, _PLANE_FORCE, _PLANE_MOMENT = 0, 4, 6
# Rows of `carried`: what the outward pass hands from a body to its child (angular
# velocity and acceleration, the origin's acceleration), and the inward pass from a body
# to its parent (force, moment, composite mass, first moment, inertia) and along the
# column of M it builds (force and moment).
_ANGULAR_VELOCITY, _ANGULAR_ACCELERATION, _ACCELERATION = 0, 3, 6
_OUTER_FORCE, _OUTER_MOMENT, _OUTER_MASS, _OUTER_FIRST_MOMENT, _OUTER_INERTIA = 9, 12, 15, 16, 19
_COLUMN_FORCE, _COLUMN_MOMENT = 25, 28
_CARRIED_ROWS = 31
# A planar chain's passes use the first rows of each: the in-plane parts (x, y) of the
# vectors, the z parts of the angular velocity and acceleration, the moments and inertia.


def extremes_rows(n: int) -> int:
    """Rows of a bucket in `extremes` for n joints: EXTREMES_PER_JOINT blocks of n rows,
    joint j in row block * n + j (the blocks ERROR_LOW .. TORQUE_HIGH)."""
    return EXTREMES_PER_JOINT * n


@njit(**_INLINE)
def _at(row: int, lane: int) -> int:
    """The index of a row's lane, unsigned: numba then adds no wraparound of a negative
    index, whose select hides the address from LLVM's dependence analysis."""
    return np.uint64(row) * np.uint64(LANES) + np.uint64(lane)


@njit(**_INLINE)
def _vec(a: np.ndarray, row: int, lane: int):
    return (a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)])


@njit(**_INLINE)
def _store(a: np.ndarray, row: int, lane: int, v) -> None:
    a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)] = v[0], v[1], v[2]


@njit(**_INLINE)
def _vec2(a: np.ndarray, row: int, lane: int):
    return (a[_at(row, lane)], a[_at(row + 1, lane)])


@njit(**_INLINE)
def _store2(a: np.ndarray, row: int, lane: int, v) -> None:
    a[_at(row, lane)], a[_at(row + 1, lane)] = v[0], v[1]


@njit(**_INLINE)
def _sym(a: np.ndarray, row: int, lane: int):
    return (a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)],
            a[_at(row + 3, lane)], a[_at(row + 4, lane)], a[_at(row + 5, lane)])  # fmt: skip


@njit(**_INLINE)
def _rotation(a: np.ndarray, row: int, lane: int):
    return (a[_at(row, lane)], a[_at(row + 1, lane)], a[_at(row + 2, lane)],
            a[_at(row + 3, lane)], a[_at(row + 4, lane)], a[_at(row + 5, lane)],
            a[_at(row + 6, lane)], a[_at(row + 7, lane)], a[_at(row + 8, lane)])  # fmt: skip


@njit(**_INLINE)
def _gains(g: np.ndarray, lane: int):
    """The lane's N_GAINS (10) gains, as a tuple the laws index."""
    return (g[_at(0, lane)], g[_at(1, lane)], g[_at(2, lane)], g[_at(3, lane)], g[_at(4, lane)],
            g[_at(5, lane)], g[_at(6, lane)], g[_at(7, lane)], g[_at(8, lane)],
            g[_at(9, lane)])  # fmt: skip


@njit(**_KERNEL)
def _fill(a: np.ndarray, first_row: int, rows: int, n_active: int, value: float) -> None:
    wide_vectors()
    for row in range(first_row, first_row + rows):
        for lane in range(n_active):
            a[_at(row, lane)] = value


@njit(**_KERNEL)
def _copy(source: np.ndarray, first_source_row: int, rows: int, n_active: int,
          out: np.ndarray, first_row: int) -> None:  # fmt: skip
    wide_vectors()
    for row in range(rows):
        for lane in range(n_active):
            out[_at(first_row + row, lane)] = source[_at(first_source_row + row, lane)]


# --- The dynamics: `sims.robots.compiled.mass_and_bias` and `solve_spd`, lane by lane.


@njit(**_KERNEL)
def _trigonometry(n_active: int, n: int, y: np.ndarray, vector_math: bool, trig: np.ndarray):
    """cos q_i, sin q_i and sin qd_i (rows i, n + i, 2n + i of `trig`) of y's angles and
    rates (rows 0 .. n - 1 and n .. 2n - 1)."""
    wide_vectors()
    for i in range(n):
        if vector_math:
            for lane in range(n_active):
                q, qd = y[_at(i, lane)], y[_at(n + i, lane)]
                trig[_at(i, lane)] = vector_cos(q)
                trig[_at(n + i, lane)] = vector_sin(q)
                trig[_at(2 * n + i, lane)] = vector_sin(qd)
        else:
            for lane in range(n_active):
                q, qd = y[_at(i, lane)], y[_at(n + i, lane)]
                trig[_at(i, lane)] = math.cos(q)
                trig[_at(n + i, lane)] = math.sin(q)
                trig[_at(2 * n + i, lane)] = np.sin(qd)


@njit(**_KERNEL)
def _outward_body(
    n_active: int, i: int, n: int, y: np.ndarray, bodies: np.ndarray, geometry: np.ndarray,
    trig: np.ndarray, scratch: np.ndarray, carried: np.ndarray,
) -> None:  # fmt: skip
    """Body i of `sims.robots.compiled._outward_pass`: its rotation into its parent and the
    force and moment about its origin its motion needs, into `scratch`."""
    body, k = i * BODY_COLUMNS, i * _PER_BODY
    B = _body_rotation(geometry, i)
    origin = _body_vec(geometry, i, TRANSLATION)
    wide_vectors()
    for lane in range(n_active):
        R = turned(B, trig[_at(i, lane)], trig[_at(n + i, lane)])
        acceleration, angular_velocity, angular_acceleration, force, moment = outward_body(
            R,
            origin,
            y[_at(n + i, lane)],
            bodies[_at(body + MASS, lane)],
            _vec(bodies, body + FIRST_MOMENT, lane),
            _sym(bodies, body + INERTIA, lane),
            _vec(carried, _ACCELERATION, lane),
            _vec(carried, _ANGULAR_VELOCITY, lane),
            _vec(carried, _ANGULAR_ACCELERATION, lane),
        )
        _store(scratch, k + _BODY_ROTATION, lane, (R[0], R[1], R[2]))
        _store(scratch, k + _BODY_ROTATION + 3, lane, (R[3], R[4], R[5]))
        _store(scratch, k + _BODY_ROTATION + 6, lane, (R[6], R[7], R[8]))
        _store(scratch, k + _BODY_FORCE, lane, force)
        _store(scratch, k + _BODY_MOMENT, lane, moment)
        _store(carried, _ANGULAR_VELOCITY, lane, angular_velocity)
        _store(carried, _ANGULAR_ACCELERATION, lane, angular_acceleration)
        _store(carried, _ACCELERATION, lane, acceleration)


@njit(**_KERNEL)
def _inward_body(
    n_active: int, i: int, n: int, bodies: np.ndarray, geometry: np.ndarray,
    scratch: np.ndarray, carried: np.ndarray, M: np.ndarray, bias: np.ndarray,
) -> None:  # fmt: skip
    """Body i of `sims.robots.compiled.mass_and_bias`'s inward loop: bias_i, M[i, i], the
    start of M's column i (`_column_step` carries it inward) and what bodies i.. put on
    body i - 1 (computed for body 0 too, and not read)."""
    body, k = i * BODY_COLUMNS, i * _PER_BODY
    origin = _body_vec(geometry, i, TRANSLATION)
    armature = geometry[i, ARMATURE]
    wide_vectors()
    for lane in range(n_active):
        force = add(_vec(scratch, k + _BODY_FORCE, lane), _vec(carried, _OUTER_FORCE, lane))
        moment = add(_vec(scratch, k + _BODY_MOMENT, lane), _vec(carried, _OUTER_MOMENT, lane))
        bias[_at(i, lane)] = moment[2]
        mass = bodies[_at(body + MASS, lane)] + carried[_at(_OUTER_MASS, lane)]
        first_moment = add(_vec(bodies, body + FIRST_MOMENT, lane),
                           _vec(carried, _OUTER_FIRST_MOMENT, lane))  # fmt: skip
        inertia = sym_sum(_sym(bodies, body + INERTIA, lane), _sym(carried, _OUTER_INERTIA, lane))
        M[_at(i * n + i, lane)] = inertia[2] + armature
        _store(carried, _COLUMN_FORCE, lane, (-first_moment[1], first_moment[0], 0.0))
        _store(carried, _COLUMN_MOMENT, lane, (inertia[4], inertia[5], inertia[2]))
        R = _rotation(scratch, k + _BODY_ROTATION, lane)
        outer_force, outer_moment = _transmit(R, origin, force, moment)
        outer_first_moment, moved = _inertia_in_parent(R, origin, mass, first_moment, inertia)
        _store(carried, _OUTER_FORCE, lane, outer_force)
        _store(carried, _OUTER_MOMENT, lane, outer_moment)
        carried[_at(_OUTER_MASS, lane)] = mass
        _store(carried, _OUTER_FIRST_MOMENT, lane, outer_first_moment)
        _store(carried, _OUTER_INERTIA, lane, (moved[0], moved[1], moved[2]))
        _store(carried, _OUTER_INERTIA + 3, lane, (moved[3], moved[4], moved[5]))


# Each loop over the lanes is a function of its own, its arrays its arguments: nested in a
# loop over the joints in the same function, LLVM did not vectorise it.
@njit(**_KERNEL)
def _column_step(
    n_active: int, i: int, j: int, n: int, geometry: np.ndarray, scratch: np.ndarray,
    carried: np.ndarray, M: np.ndarray,
) -> None:  # fmt: skip
    """Column i of M (Table 6.2) carried inward through joint j + 1: M[i, j]."""
    child = (j + 1) * _PER_BODY
    child_origin = _body_vec(geometry, j + 1, TRANSLATION)
    wide_vectors()
    for lane in range(n_active):
        column_force, column_moment = _transmit(
            _rotation(scratch, child + _BODY_ROTATION, lane), child_origin,
            _vec(carried, _COLUMN_FORCE, lane), _vec(carried, _COLUMN_MOMENT, lane),
        )  # fmt: skip
        M[_at(i * n + j, lane)] = column_moment[2]
        _store(carried, _COLUMN_FORCE, lane, column_force)
        _store(carried, _COLUMN_MOMENT, lane, column_moment)


@njit(**_KERNEL)
def _mass_and_bias(
    n_active: int, n: int, y: np.ndarray, bodies: np.ndarray, geometry: np.ndarray,
    gravity: float, M: np.ndarray, bias: np.ndarray, work,
) -> None:  # fmt: skip
    """`sims.robots.compiled.mass_and_bias` of every lane at y's angles and rates, whose
    cosines and sines `_trigonometry` has put in work[0]: M's lower triangle (row i * n + j,
    j <= i) and bias (n rows). `bodies`' inertial columns are the lanes' own; `geometry`
    (n, BODY_COLUMNS), the robot's, gives the rotations, translations and armatures (the
    mismatch moves no joint)."""
    if geometry[0, AXIS_SIGN] != 0.0:
        _plane_mass_and_bias(n_active, n, y, bodies, geometry, gravity, M, bias, work)
        return
    trig, scratch, carried = work[0], work[1], work[2]
    _fill(carried, 0, _OUTER_FORCE, n_active, 0.0)
    _fill(carried, _ACCELERATION + 2, 1, n_active, gravity)  # upward, as the base's
    for i in range(n):
        _outward_body(n_active, i, n, y, bodies, geometry, trig, scratch, carried)
    _fill(carried, _OUTER_FORCE, _COLUMN_FORCE - _OUTER_FORCE, n_active, 0.0)
    for i in range(n - 1, -1, -1):
        _inward_body(n_active, i, n, bodies, geometry, scratch, carried, M, bias)
        for j in range(i - 1, -1, -1):
            _column_step(n_active, i, j, n, geometry, scratch, carried, M)


# A planar chain's: `sims.robots.compiled._plane_mass_and_bias`, lane by lane.


@njit(**_KERNEL)
def _plane_outward_body(
    n_active: int, i: int, n: int, y: np.ndarray, bodies: np.ndarray, geometry: np.ndarray,
    trig: np.ndarray, scratch: np.ndarray, carried: np.ndarray,
) -> None:  # fmt: skip
    """Body i of the planar outward loop: its rotation's in-plane block and the in-plane
    force and moment about z its motion needs, into `scratch`."""
    body, k = i * BODY_COLUMNS, i * _PER_BODY
    B = plane_rotation(geometry, i)
    origin = body_vec2(geometry, i, TRANSLATION)
    sign = geometry[i, AXIS_SIGN]
    wide_vectors()
    for lane in range(n_active):
        R = plane_turned(B, trig[_at(i, lane)], trig[_at(n + i, lane)])
        acceleration, angular_velocity, angular_acceleration, force, moment = plane_outward_body(
            R,
            origin,
            sign,
            y[_at(n + i, lane)],
            bodies[_at(body + MASS, lane)],
            _vec2(bodies, body + FIRST_MOMENT, lane),
            bodies[_at(body + INERTIA + 2, lane)],
            _vec2(carried, _ACCELERATION, lane),
            carried[_at(_ANGULAR_VELOCITY, lane)],
            carried[_at(_ANGULAR_ACCELERATION, lane)],
        )
        _store2(scratch, k + _PLANE_ROTATION, lane, (R[0], R[1]))
        _store2(scratch, k + _PLANE_ROTATION + 2, lane, (R[2], R[3]))
        _store2(scratch, k + _PLANE_FORCE, lane, force)
        scratch[_at(k + _PLANE_MOMENT, lane)] = moment
        _store2(carried, _ACCELERATION, lane, acceleration)
        carried[_at(_ANGULAR_VELOCITY, lane)] = angular_velocity
        carried[_at(_ANGULAR_ACCELERATION, lane)] = angular_acceleration


@njit(**_INLINE)
def _plane_rotation_at(scratch: np.ndarray, k: int, lane: int):
    return (scratch[_at(k + _PLANE_ROTATION, lane)], scratch[_at(k + _PLANE_ROTATION + 1, lane)],
            scratch[_at(k + _PLANE_ROTATION + 2, lane)],
            scratch[_at(k + _PLANE_ROTATION + 3, lane)])  # fmt: skip


@njit(**_KERNEL)
def _plane_inward_body(
    n_active: int, i: int, n: int, bodies: np.ndarray, geometry: np.ndarray,
    scratch: np.ndarray, carried: np.ndarray, M: np.ndarray, bias: np.ndarray,
) -> None:  # fmt: skip
    """Body i of the planar inward loop (`_inward_body` in the plane)."""
    body, k = i * BODY_COLUMNS, i * _PER_BODY
    origin = body_vec2(geometry, i, TRANSLATION)
    sign, armature = geometry[i, AXIS_SIGN], geometry[i, ARMATURE]
    wide_vectors()
    for lane in range(n_active):
        own, outer = _vec2(scratch, k + _PLANE_FORCE, lane), _vec2(carried, _OUTER_FORCE, lane)
        force = (own[0] + outer[0], own[1] + outer[1])
        moment = scratch[_at(k + _PLANE_MOMENT, lane)] + carried[_at(_OUTER_MOMENT, lane)]
        bias[_at(i, lane)] = moment
        mass = bodies[_at(body + MASS, lane)] + carried[_at(_OUTER_MASS, lane)]
        own, outer = (
            _vec2(bodies, body + FIRST_MOMENT, lane),
            _vec2(carried, _OUTER_FIRST_MOMENT, lane),
        )
        first_moment = (own[0] + outer[0], own[1] + outer[1])
        inertia = bodies[_at(body + INERTIA + 2, lane)] + carried[_at(_OUTER_INERTIA, lane)]
        M[_at(i * n + i, lane)] = inertia + armature
        _store2(carried, _COLUMN_FORCE, lane, (-first_moment[1], first_moment[0]))
        carried[_at(_COLUMN_MOMENT, lane)] = inertia
        R = _plane_rotation_at(scratch, k, lane)
        outer_force, outer_moment = plane_transmit(R, origin, sign, force, moment)
        outer_first_moment, moved = plane_inertia_in_parent(R, origin, mass, first_moment,
                                                            inertia)  # fmt: skip
        _store2(carried, _OUTER_FORCE, lane, outer_force)
        carried[_at(_OUTER_MOMENT, lane)] = outer_moment
        carried[_at(_OUTER_MASS, lane)] = mass
        _store2(carried, _OUTER_FIRST_MOMENT, lane, outer_first_moment)
        carried[_at(_OUTER_INERTIA, lane)] = moved


@njit(**_KERNEL)
def _plane_column_step(
    n_active: int, i: int, j: int, n: int, geometry: np.ndarray, scratch: np.ndarray,
    carried: np.ndarray, M: np.ndarray,
) -> None:  # fmt: skip
    """Column i of M carried inward through joint j + 1, in the plane: M[i, j]."""
    child = (j + 1) * _PER_BODY
    child_origin = body_vec2(geometry, j + 1, TRANSLATION)
    sign = geometry[j + 1, AXIS_SIGN]
    wide_vectors()
    for lane in range(n_active):
        column_force, column_moment = plane_transmit(
            _plane_rotation_at(scratch, child, lane), child_origin, sign,
            _vec2(carried, _COLUMN_FORCE, lane), carried[_at(_COLUMN_MOMENT, lane)],
        )  # fmt: skip
        M[_at(i * n + j, lane)] = column_moment
        _store2(carried, _COLUMN_FORCE, lane, column_force)
        carried[_at(_COLUMN_MOMENT, lane)] = column_moment


@njit(**_KERNEL)
def _plane_mass_and_bias(
    n_active: int, n: int, y: np.ndarray, bodies: np.ndarray, geometry: np.ndarray,
    gravity: float, M: np.ndarray, bias: np.ndarray, work,
) -> None:  # fmt: skip
    """`_mass_and_bias` of a planar chain (geometry's AXIS_SIGN not zero)."""
    trig, scratch, carried = work[0], work[1], work[2]
    up = plane_gravity(geometry, gravity)
    _fill(carried, 0, _OUTER_FORCE, n_active, 0.0)
    _fill(carried, _ACCELERATION, 1, n_active, up[0])
    _fill(carried, _ACCELERATION + 1, 1, n_active, up[1])
    for i in range(n):
        _plane_outward_body(n_active, i, n, y, bodies, geometry, trig, scratch, carried)
    _fill(carried, _OUTER_FORCE, _COLUMN_FORCE - _OUTER_FORCE, n_active, 0.0)
    for i in range(n - 1, -1, -1):
        _plane_inward_body(n_active, i, n, bodies, geometry, scratch, carried, M, bias)
        for j in range(i - 1, -1, -1):
            _plane_column_step(n_active, i, j, n, geometry, scratch, carried, M)


@njit(**_KERNEL)
def _solve_spd(
    n_active: int, n: int, M: np.ndarray, rhs: np.ndarray, x: np.ndarray, first_row: int,
    factor: np.ndarray, valid: np.ndarray,
) -> None:  # fmt: skip
    """`sims.robots.compiled.solve_spd` of every lane: x (rows first_row ..) = M^-1 rhs by
    M = L D L^T (row by row: L's strict lower triangle, the reciprocal pivots on the
    diagonal, L D's entries of the row in the upper triangle); a lane whose M is not
    positive definite gets x all NaN."""
    wide_vectors()
    for lane in range(n_active):
        valid[lane] = True
    for i in range(n):
        for j in range(i):
            ij, ji = i * n + j, j * n + i
            for lane in range(n_active):
                factor[_at(ji, lane)] = M[_at(ij, lane)]
            for k in range(j):
                ki, jk = k * n + i, j * n + k
                for lane in range(n_active):
                    factor[_at(ji, lane)] -= factor[_at(ki, lane)] * factor[_at(jk, lane)]
            jj = j * n + j
            for lane in range(n_active):
                factor[_at(ij, lane)] = factor[_at(ji, lane)] * factor[_at(jj, lane)]
        ii = i * n + i
        for lane in range(n_active):
            factor[_at(ii, lane)] = M[_at(ii, lane)]
        for k in range(i):
            ki, ik = k * n + i, i * n + k
            for lane in range(n_active):
                factor[_at(ii, lane)] -= factor[_at(ki, lane)] * factor[_at(ik, lane)]
        for lane in range(n_active):
            s = factor[_at(ii, lane)]
            valid[lane] = valid[lane] & (s > 0.0)
            factor[_at(ii, lane)] = 1.0 / s
    for i in range(n):  # L z = rhs
        xi = first_row + i
        for lane in range(n_active):
            x[_at(xi, lane)] = rhs[_at(i, lane)]
        for k in range(i):
            for lane in range(n_active):
                x[_at(xi, lane)] -= factor[_at(i * n + k, lane)] * x[_at(first_row + k, lane)]
    for i in range(n - 1, -1, -1):  # L^T x = D^-1 z
        xi = first_row + i
        for lane in range(n_active):
            x[_at(xi, lane)] = x[_at(xi, lane)] * factor[_at(i * n + i, lane)]
        for k in range(i + 1, n):
            for lane in range(n_active):
                x[_at(xi, lane)] -= factor[_at(k * n + i, lane)] * x[_at(first_row + k, lane)]
    for i in range(n):  # NaN in every entry, as the arm kernel's
        for lane in range(n_active):
            x[_at(first_row + i, lane)] = select(valid[lane], x[_at(first_row + i, lane)], np.nan)


@njit(**_KERNEL)
def _driving_torque(
    n_active: int, n: int, y: np.ndarray, held: np.ndarray, bias: np.ndarray,
    trig: np.ndarray, friction: np.ndarray, disturbance: np.ndarray, scale: np.ndarray,
    torque_noise: np.ndarray, rhs: np.ndarray,
) -> None:  # fmt: skip
    """rhs = tau - (C qd + G) - F(qd, t): `sims.arm.integrator._friction` and
    `_acceleration`'s right-hand side, with the sines' torque at the stage's time
    `disturbance` (n,), shared by the lanes (`sims.arm.integrator.disturbance_rows`)."""
    wide_vectors()
    for j in range(n):
        viscous, coulomb, sine = friction[j, 0], friction[j, 1], friction[j, 2]
        for lane in range(n_active):
            qd = y[_at(n + j, lane)]
            f = (viscous * qd + coulomb * np.sign(qd) + sine * trig[_at(2 * n + j, lane)]
                 + torque_noise[_at(j, lane)] + disturbance[j]) * scale[lane]  # fmt: skip
            rhs[_at(j, lane)] = held[_at(j, lane)] - bias[_at(j, lane)] - f


# --- The laws.


# The laws on the vector math of `sims.batch.vector_laws` (selects for the switching), each
# `sims.arm.laws.joint_law`'s branch of its law, with joint_law's signature (the law's code
# unused): v, s and the rates of the law's states (x1, x2) of one joint at e, e'.
@njit(**_INLINE)
def _vector_antsmc(controller, gains, case, eps, e, ed, qdd_ref, x1, x2):
    surface = vector_laws.antsmc_surface_rate(gains, e, ed)
    v, s = vector_laws.antsmc_acceleration(gains, case, eps, ed, qdd_ref, x1, x2, surface)
    return v, s, surface, vector_laws.antsmc_adaptation_rate(gains, s)


@njit(**_INLINE)
def _vector_smc(controller, gains, case, eps, e, ed, qdd_ref, x1, x2):
    v, s = vector_laws.smc_acceleration(gains, case, eps, e, ed, qdd_ref)
    return v, s, 0.0, 0.0


@njit(**_INLINE)
def _vector_ntsmc(controller, gains, case, eps, e, ed, qdd_ref, x1, x2):
    v, s = vector_laws.ntsmc_acceleration(gains, case, eps, e, ed, qdd_ref)
    return v, s, 0.0, 0.0


@njit(**_INLINE)
def _vector_sta(controller, gains, case, eps, e, ed, qdd_ref, x1, x2):
    v, s, w_rate = vector_laws.sta_acceleration(gains, case, eps, e, ed, qdd_ref, x2)
    return v, s, 0.0, w_rate


@njit(**_INLINE)
def _vector_ctpd(controller, gains, case, eps, e, ed, qdd_ref, x1, x2):
    v, s = vector_laws.ctpd_acceleration(gains, e, ed, qdd_ref)
    return v, s, 0.0, 0.0


@njit(**_INLINE)
def _joint_law_lanes(law, controller: int, arguments) -> None:
    """Joint j's `law` (`joint_law` or one of the vector laws) over the lanes; `arguments`
    are `_law`'s but the law's."""
    n_active, n, j, gains, case, eps, measured, states, desired, out, out_rows = arguments
    q_des, qd_des, qdd_des = desired[0][j], desired[1][j], desired[2][j]
    v_row, s_row, x1_row, x2_row = out_rows
    for lane in range(n_active):
        e, ed = measured[_at(j, lane)] - q_des, measured[_at(n + j, lane)] - qd_des
        x1, x2 = states[_at(2 * n + j, lane)], states[_at(3 * n + j, lane)]
        v, s, r1, r2 = law(controller, _gains(gains, lane), case, eps, e, ed, qdd_des, x1, x2)
        out[_at(v_row, lane)], out[_at(s_row, lane)] = v, s
        out[_at(x1_row, lane)], out[_at(x2_row, lane)] = r1, r2


@njit(**_KERNEL)
def _law(
    n_active: int, n: int, j: int, controller: int, vector_math: bool, gains: np.ndarray,
    case: int, eps: float, measured: np.ndarray, states: np.ndarray, desired,
    out: np.ndarray, out_rows,
) -> None:  # fmt: skip
    """Joint j's law at the errors of `measured` (its angles and rates) and the law's
    states of `states`: v, s and the two states' rates into out's rows `out_rows`.

    With the vector math, a loop per law, the law's function inlined into it: with the
    law's code read in the loop (`joint_law`'s dispatch), LLVM computed every law and
    selected one (the SMC 5x slower)."""
    arguments = (n_active, n, j, gains, case, eps, measured, states, desired, out, out_rows)
    wide_vectors()
    if not vector_math:  # libm's calls: not vectorised whatever the law
        _joint_law_lanes(joint_law, controller, arguments)
    elif controller == ANTSMC:
        _joint_law_lanes(_vector_antsmc, controller, arguments)
    elif controller == SMC:
        _joint_law_lanes(_vector_smc, controller, arguments)
    elif controller == NTSMC:
        _joint_law_lanes(_vector_ntsmc, controller, arguments)
    elif controller == STA:
        _joint_law_lanes(_vector_sta, controller, arguments)
    elif controller == CTPD:
        _joint_law_lanes(_vector_ctpd, controller, arguments)
    else:
        raise ValueError("the n-joint batch kernel has no vector form of this law")


# --- The metrics: `sims.metrics.record_torque` and `record_error`, lane by lane. Their
# max(a, b) is `b if b > a else a`, as `maximum` (a select) is; the builtin is a call.


@njit(**_KERNEL)
def _record_torque(n_active: int, n: int, t: float, in_window: bool, held: np.ndarray,
                   acc: np.ndarray) -> None:  # fmt: skip
    _, _, _, peak, initial, variation, previous, has_previous, _ = layout(n)
    is_initial = t <= INITIAL_PERIOD
    wide_vectors()
    for j in range(n):
        for lane in range(n_active):
            tau = held[_at(j, lane)]
            magnitude = abs(tau)
            acc[_at(peak + j, lane)] = maximum(acc[_at(peak + j, lane)], magnitude)
            largest = acc[_at(initial + j, lane)]
            acc[_at(initial + j, lane)] = select(is_initial, maximum(largest, magnitude), largest)
            counts = in_window & (acc[_at(has_previous, lane)] > 0.0)
            total = acc[_at(variation + j, lane)]
            step_variation = abs(tau - acc[_at(previous + j, lane)])
            acc[_at(variation + j, lane)] = select(counts, total + step_variation, total)
            acc[_at(previous + j, lane)] = tau
    for lane in range(n_active):
        acc[_at(has_previous, lane)] = 1.0


@njit(**_KERNEL)
def _record_error(n_active: int, n: int, step: int, in_window: bool, state: np.ndarray,
                  q_des: np.ndarray, acc: np.ndarray, worst: np.ndarray) -> None:  # fmt: skip
    max_error, squared, samples, _, _, _, _, _, unsettled = layout(n)
    wide_vectors()
    for lane in range(n_active):
        worst[lane] = 0.0
    for j in range(n):
        for lane in range(n_active):
            e = state[_at(j, lane)] - q_des[j]
            magnitude = abs(e)
            worst[lane] = maximum(worst[lane], magnitude)
            largest = acc[_at(max_error + j, lane)]
            acc[_at(max_error + j, lane)] = select(in_window, maximum(largest, magnitude), largest)
            total = acc[_at(squared + j, lane)]
            acc[_at(squared + j, lane)] = select(in_window, total + e * e, total)
    for lane in range(n_active):
        count = acc[_at(samples, lane)]
        acc[_at(samples, lane)] = select(in_window, count + 1.0, count)
        last = acc[_at(unsettled, lane)]
        acc[_at(unsettled, lane)] = select(worst[lane] >= SETTLE_TOLERANCE, float(step), last)


@njit(**_KERNEL)
def _bucket_pass(n_active: int, n: int, q_des: np.ndarray, state: np.ndarray,
                 held: np.ndarray, bucket: np.ndarray) -> None:  # fmt: skip
    """A recorded sample into its bucket's `extremes_rows(n)` rows (`bucket`, a slice of
    them): each joint's tracking error q - q_des and applied (clipped, held) torque, as the
    arm kernel records them; a NaN is ignored, as `app.views.envelope.envelope` does (the
    minima start at +inf, the maxima at -inf)."""
    wide_vectors()
    for j in range(n):
        for lane in range(n_active):
            e = state[_at(j, lane)] - q_des[j]
            low, high = ERROR_LOW * n + j, ERROR_HIGH * n + j
            bucket[_at(low, lane)] = minimum(bucket[_at(low, lane)], e)
            bucket[_at(high, lane)] = maximum(bucket[_at(high, lane)], e)
        for lane in range(n_active):
            tau = held[_at(j, lane)]
            low, high = TORQUE_LOW * n + j, TORQUE_HIGH * n + j
            bucket[_at(low, lane)] = minimum(bucket[_at(low, lane)], tau)
            bucket[_at(high, lane)] = maximum(bucket[_at(high, lane)], tau)


# --- A step's pieces.


@njit(**_KERNEL)
def _measure(n_active: int, n: int, sample: int, state: np.ndarray, noise: np.ndarray,
             noise_seed: np.ndarray, measured: np.ndarray) -> None:  # fmt: skip
    """The sampled angles and rates with the measurement noise, as the arm kernel draws it
    (q's draws, then qd's: channels j of two keys)."""
    for lane in range(n_active):
        q_std, qd_std, seed = noise[_at(0, lane)], noise[_at(1, lane)], noise_seed[lane]
        for j in range(n):
            q, qd = state[_at(j, lane)], state[_at(n + j, lane)]
            if q_std != 0.0:
                q += q_std * gaussian(seed, 2 * sample, j)
            if qd_std != 0.0:
                qd += qd_std * gaussian(seed, 2 * sample + 1, j)
            measured[_at(j, lane)], measured[_at(n + j, lane)] = q, qd


@njit(**_KERNEL)
def _plant_noise(n_active: int, n: int, step: int, friction: np.ndarray,
                 noise_seed: np.ndarray, torque_noise: np.ndarray) -> None:  # fmt: skip
    """The friction's Gaussian torque of the step, in its own key space (the measurement
    noise's seed moved by PLANT_NOISE_SEED_OFFSET), as the arm kernel draws it."""
    for lane in range(n_active):
        for j in range(n):
            draw = gaussian(noise_seed[lane] + PLANT_NOISE_SEED_OFFSET, step, j)
            torque_noise[_at(j, lane)] = friction[j, 3] * draw


@njit(**_KERNEL)
def _applied_torque(n_active: int, n: int, M: np.ndarray, bias: np.ndarray, v: np.ndarray,
                    torque_limit: np.ndarray, held: np.ndarray) -> None:  # fmt: skip
    """tau = C qd + G + M v, clipped to the limit, into held's rows 0 .. n - 1."""
    wide_vectors()
    for i in range(n):
        for lane in range(n_active):
            held[_at(i, lane)] = bias[_at(i, lane)]
        for j in range(n):
            row = i * n + j if j <= i else j * n + i  # M's lower triangle
            for lane in range(n_active):
                held[_at(i, lane)] += M[_at(row, lane)] * v[_at(j, lane)]
        for lane in range(n_active):
            limit = torque_limit[_at(i, lane)]
            held[_at(i, lane)] = minimum(maximum(held[_at(i, lane)], -limit), limit)


@njit(**_KERNEL)
def _euler_states(n_active: int, n: int, control_dt: float, sampled_law: np.ndarray,
                  state: np.ndarray) -> None:  # fmt: skip
    """The law's states stepped by forward Euler at the sample (digital): their rates are
    sampled_law's rows 2n .. 4n - 1, as the states are the state's."""
    wide_vectors()
    for row in range(2 * n, 4 * n):
        for lane in range(n_active):
            state[_at(row, lane)] += sampled_law[_at(row, lane)] * control_dt


@njit(**_KERNEL)
def _stage(n_active: int, rows: int, y: np.ndarray, k: np.ndarray, h: float,
           out: np.ndarray) -> None:  # fmt: skip
    wide_vectors()
    for row in range(rows):
        for lane in range(n_active):
            out[_at(row, lane)] = y[_at(row, lane)] + h * k[_at(row, lane)]


@njit(**_KERNEL)
def _rates(n_active: int, n: int, disturbance: np.ndarray, y: np.ndarray, desired, law, arm,
           held: np.ndarray, dynamics, out: np.ndarray) -> None:  # fmt: skip
    """`sims.arm.integrator._rates`: the time derivative of y = (q, qd, x1, x2) with the
    torque held, into `out`.

    Args:
        disturbance: (n,) the sidecar's sines at the stage's time.
        desired: (q_des, qd_des, qdd_des) at t; read when the law's states ride along.
        law: (integrate its states, code, vector math, gains, case, eps).
        arm: (plant, geometry, gravity, friction, disturbance scale, the step's friction
            noise), as `advance` takes them.
    """
    integrate, controller, vector_math, gains, case, eps = law
    plant, geometry, gravity, friction, scale, torque_noise = arm
    M, bias, rhs, factor, valid, work = dynamics
    _trigonometry(n_active, n, y, vector_math, work[0])
    _mass_and_bias(n_active, n, y, plant, geometry, gravity, M, bias, work)
    _driving_torque(n_active, n, y, held, bias, work[0], friction, disturbance, scale,
                    torque_noise, rhs)  # fmt: skip
    _solve_spd(n_active, n, M, rhs, out, n, factor, valid)
    _copy(y, n, n, n_active, out, 0)
    if integrate:
        for j in range(n):  # v and s into rhs's rows j and n + j, not read
            _law(n_active, n, j, controller, vector_math, gains, case, eps, y, y, desired, rhs,
                 (j, n + j, 2 * n + j, 3 * n + j))  # fmt: skip
        _copy(rhs, 2 * n, 2 * n, n_active, out, 2 * n)
    else:
        _fill(out, 2 * n, 2 * n, n_active, 0.0)


@njit(**_KERNEL)
def _combine(n_active: int, n: int, step: int, dt: float, state: np.ndarray, k1, k2, k3, k4,
             y_next: np.ndarray, finite: np.ndarray, total: np.ndarray,
             diverged_step: np.ndarray) -> int:  # fmt: skip
    """state += the RK4 combination; a lane whose result is not finite or has an angle
    beyond MAX_JOINT_ANGLE keeps its state and is marked diverged at `step` (the arm
    kernel's `_finite`: the same sum, in its order). Returns how many diverged."""
    sixth = dt / 6.0
    wide_vectors()
    for row in range(4 * n):
        for lane in range(n_active):
            at = _at(row, lane)
            y_next[at] = state[at] + ((k1[at] + k4[at]) + (k2[at] + k3[at]) * 2.0) * sixth
    for lane in range(n_active):
        finite[lane], total[lane] = True, 0.0
    for j in range(n):
        for lane in range(n_active):
            q = y_next[_at(j, lane)]
            finite[lane] = finite[lane] & (abs(q) <= MAX_JOINT_ANGLE)  # NaN: the sum's
            total[lane] += (q + y_next[_at(n + j, lane)] + y_next[_at(2 * n + j, lane)]
                            + y_next[_at(3 * n + j, lane)])  # fmt: skip
    diverged = 0
    for lane in range(n_active):
        ok = finite[lane] & (total[lane] - total[lane] == 0.0)  # false for inf and NaN
        finite[lane] = ok
        diverged_step[lane] = select(ok, diverged_step[lane], step)
        diverged += select(ok, 0, 1)
    for row in range(4 * n):
        for lane in range(n_active):
            at = _at(row, lane)
            state[at] = select(finite[lane], y_next[at], state[at])
    return diverged


@njit(**_KERNEL)
def _swap(a: np.ndarray, i: int, j: int) -> None:
    for row in range(a.size // LANES):
        a[_at(row, i)], a[_at(row, j)] = a[_at(row, j)], a[_at(row, i)]


@njit(**_KERNEL)
def _swap_lanes(i, j, plant, gains, disturbance_scale, noise, noise_seed, torque_limit, state,
                held, acc, extremes, lane_run, diverged_step) -> None:  # fmt: skip
    for a in (plant, gains, noise, torque_limit, state, held, acc, extremes):
        _swap(a, i, j)
    disturbance_scale[i], disturbance_scale[j] = disturbance_scale[j], disturbance_scale[i]
    noise_seed[i], noise_seed[j] = noise_seed[j], noise_seed[i]
    lane_run[i], lane_run[j] = lane_run[j], lane_run[i]
    diverged_step[i], diverged_step[j] = diverged_step[j], diverged_step[i]


@njit(**_KERNEL)
def _new_dynamics_work(n: int):
    """The scratch of one evaluation of the dynamics for n joints: M, bias, the driving
    torque, the L D L^T factor, its validity, and (trig, body scratch, carried)."""
    return (
        np.zeros(n * n * LANES),
        np.zeros(n * LANES),
        np.zeros(4 * n * LANES),
        np.zeros(n * n * LANES),
        np.zeros(LANES, dtype=np.bool_),
        (np.zeros(3 * n * LANES), np.zeros(_PER_BODY * n * LANES), np.zeros(_CARRIED_ROWS * LANES)),
    )


@njit(cache=True, nogil=True, error_model="numpy")
def advance(
    first_step: int,
    last_step: int,
    n_steps: int,
    dt: float,
    control_steps: int,
    digital: bool,
    controller: int,
    case: int,
    eps: float,
    vector_math: bool,
    trajectory_kind: int,
    trajectory_params: np.ndarray,
    nominal: np.ndarray,
    plant: np.ndarray,
    plant_is_nominal: bool,
    gravity: float,
    friction: np.ndarray,
    disturbances: np.ndarray,
    gains: np.ndarray,
    disturbance_scale: np.ndarray,
    noise: np.ndarray,
    noise_seed: np.ndarray,
    torque_limit: np.ndarray,
    window_start: float,
    state: np.ndarray,
    held: np.ndarray,
    acc: np.ndarray,
    lane_run: np.ndarray,
    diverged_step: np.ndarray,
    n_active: int,
    step_bucket: np.ndarray,
    extremes: np.ndarray,
) -> int:
    """Advance the running lanes 0 .. n_active - 1 through steps first_step ..
    last_step - 1 (step n_steps only samples and records its metrics), as
    `sims.arm.integrator.run_steps` advances one run.

    Args:
        controller, case, eps, dt, the trajectory (`sims.arm.reference.pack`), the window:
            shared by the block.
        vector_math: the vector math (fast) or libm (the arm kernel's bits).
        nominal: (n, BODY_COLUMNS) the controllers' model (`sims.robots.compiled.pack`),
            whose rotations, translations and armatures every plant shares; plant: each
            lane's bodies (n * BODY_COLUMNS rows per lane); plant_is_nominal: every
            lane's plant is the nominal (the sample's model then serves RK4's first stage).
        friction: (n, 4) and disturbances: (k, AMPLITUDE + n), the robot's
            (`sims.arm.plant`).
        gains (N_GAINS rows), noise (2: the angle and rate noise's standard deviations),
            torque_limit (n): rows per lane; disturbance_scale, noise_seed, lane_run (the
            run each lane holds) and diverged_step (RUNNING or its step): one per lane.
        state (4n rows), held (2n), acc (`sims.metrics.layout(n)`): as the arm kernel's,
            per lane; updated.
        step_bucket: per step 0 .. n_steps, the bucket its recorded sample goes into, or
            NOT_RECORDED (`sims.batch.runner.sample_buckets`); empty: no buckets (the
            bucket pass is not run).
        extremes: (buckets * extremes_rows(n) rows) per lane, the minima from +inf and the
            maxima from -inf; updated (empty without buckets).

    Returns:
        The number of lanes still running (they come first).
    """
    n = friction.shape[0]
    geometry = nominal
    nominal_lanes = np.empty(n * BODY_COLUMNS * LANES)
    for row in range(n * BODY_COLUMNS):
        nominal_lanes[_at(row, 0) : _at(row + 1, 0)] = nominal[row // BODY_COLUMNS,
                                                             row % BODY_COLUMNS]  # fmt: skip
    controller_has_states = has_states(controller)  # raises for an unknown code
    integrate = controller_has_states and not digital
    measured_is_state = True
    for lane in range(n_active):
        noiseless = noise[_at(0, lane)] == 0.0 and noise[_at(1, lane)] == 0.0
        measured_is_state = measured_is_state and noiseless
    noisy_plant = np.any(friction[:, 3] != 0.0)
    dynamics = _new_dynamics_work(n)
    M, bias = dynamics[0], dynamics[1]
    torque_noise = np.zeros(n * LANES)  # the friction's Gaussian torque, held over a step
    law = (integrate, controller, vector_math, gains, case, eps)
    arm = (plant, geometry, gravity, friction, disturbance_scale, torque_noise)
    # The sidecar's sines at a step's start, midpoint and end, shared by the lanes.
    disturbance = np.zeros((3, n))
    at_start, at_midpoint, at_end = disturbance[0], disturbance[1], disturbance[2]
    measured = np.zeros(2 * n * LANES)
    sampled_law = np.zeros(4 * n * LANES)  # v, s and the states' rates at the sample
    y_stage, y_next = np.zeros(4 * n * LANES), np.zeros(4 * n * LANES)
    k1, k2 = np.zeros(4 * n * LANES), np.zeros(4 * n * LANES)
    k3, k4 = np.zeros(4 * n * LANES), np.zeros(4 * n * LANES)
    finite, total = np.zeros(LANES, dtype=np.bool_), np.zeros(LANES)
    now = (np.empty(n), np.empty(n), np.empty(n))
    half = (np.empty(n), np.empty(n), np.empty(n))
    following = (np.empty(n), np.empty(n), np.empty(n))
    control_dt = control_steps * dt
    half_dt = 0.5 * dt
    bucketed = step_bucket.size > 0
    bucket_rows = EXTREMES_PER_JOINT * n * LANES  # extremes_rows(n) lanes wide
    reference_into(trajectory_kind, trajectory_params, first_step * dt, now[0], now[1], now[2])
    for step in range(first_step, last_step):
        if n_active == 0:
            break
        t = step * dt
        in_window = t >= window_start - 1e-12
        sampled = step % control_steps == 0
        if sampled:
            sensed = state
            if not measured_is_state:
                _measure(n_active, n, step // control_steps, state, noise, noise_seed, measured)
                sensed = measured
            _trigonometry(n_active, n, sensed, vector_math, dynamics[5][0])
            _mass_and_bias(n_active, n, sensed, nominal_lanes, geometry, gravity, M, bias,
                           dynamics[5])  # fmt: skip
            for j in range(n):
                _law(n_active, n, j, controller, vector_math, gains, case, eps, sensed, state,
                     now, sampled_law, (j, n + j, 2 * n + j, 3 * n + j))  # fmt: skip
            _copy(sampled_law, n, n, n_active, held, n)
            _applied_torque(n_active, n, M, bias, sampled_law, torque_limit, held)
            _record_torque(n_active, n, t, in_window, held, acc)
            if digital and controller_has_states:
                _euler_states(n_active, n, control_dt, sampled_law, state)
        _record_error(n_active, n, step, in_window, state, now[0], acc, total)
        if bucketed and step_bucket[step] != NOT_RECORDED:
            first_row = step_bucket[step] * bucket_rows  # the bucket's rows, as an array
            _bucket_pass(n_active, n, now[0], state, held,
                         extremes[first_row : first_row + bucket_rows])  # fmt: skip
        if step == n_steps:
            break
        if noisy_plant:
            _plant_noise(n_active, n, step, friction, noise_seed, torque_noise)
        disturbance_rows(disturbances, t, disturbance)
        if sampled and measured_is_state:
            # The sample's model serves the first stage; the law's rates are the sample's.
            if not plant_is_nominal:  # at the sample's angles: its cosines and sines
                _mass_and_bias(n_active, n, state, plant, geometry, gravity, M, bias,
                               dynamics[5])  # fmt: skip
            _driving_torque(n_active, n, state, held, bias, dynamics[5][0], friction, at_start,
                            disturbance_scale, torque_noise, dynamics[2])  # fmt: skip
            _solve_spd(n_active, n, M, dynamics[2], k1, n, dynamics[3], dynamics[4])
            _copy(state, n, n, n_active, k1, 0)
            if integrate:
                _copy(sampled_law, 2 * n, 2 * n, n_active, k1, 2 * n)
            else:
                _fill(k1, 2 * n, 2 * n, n_active, 0.0)
        else:
            _rates(n_active, n, at_start, state, now, law, arm, held, dynamics, k1)
        if integrate:
            reference_into(trajectory_kind, trajectory_params, t + half_dt, half[0], half[1],
                           half[2])  # fmt: skip
        _stage(n_active, 4 * n, state, k1, half_dt, y_stage)
        _rates(n_active, n, at_midpoint, y_stage, half, law, arm, held, dynamics, k2)
        _stage(n_active, 4 * n, state, k2, half_dt, y_stage)
        _rates(n_active, n, at_midpoint, y_stage, half, law, arm, held, dynamics, k3)
        reference_into(trajectory_kind, trajectory_params, (step + 1) * dt, following[0],
                       following[1], following[2])  # fmt: skip
        _stage(n_active, 4 * n, state, k3, dt, y_stage)
        _rates(n_active, n, at_end, y_stage, following, law, arm, held, dynamics, k4)
        for j in range(n):
            now[0][j], now[1][j], now[2][j] = following[0][j], following[1][j], following[2][j]
        diverged = _combine(n_active, n, step, dt, state, k1, k2, k3, k4, y_next, finite, total,
                            diverged_step)  # fmt: skip
        if diverged:
            for lane in range(n_active - 1, -1, -1):
                if diverged_step[lane] == step:
                    _swap_lanes(lane, n_active - 1, plant, gains, disturbance_scale, noise,
                                noise_seed, torque_limit, state, held, acc, extremes,
                                lane_run, diverged_step)  # fmt: skip
                    n_active -= 1
    return n_active


# What it compiles from: the arm kernel's modules and the vector laws'.
KERNEL_MODULES = (sys.modules[__name__], *arm_integrator.KERNEL_MODULES, *vector_laws.SOURCES)
kernel_cache.cover(KERNEL_MODULES)
