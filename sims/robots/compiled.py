"""Compiled M(q), C(q, qd) qd + G(q) and M^-1 b of any `Chain`, for the n-joint kernel.

`pack(chain, armature)` turns a chain into one float array, a row per body, that the
`@njit` functions read: `mass_and_bias` (both from one kinematics pass) and `solve_spd`.
They allocate nothing: the caller passes the outputs and a scratch array (`new_work`).
They equal `sims.robots.rigid_body` plus the armature to rounding
(tests/test_robots_compiled.py).

The algorithms are Featherstone's (Rigid Body Dynamics Algorithms, 2008): recursive
Newton-Euler (Table 5.1) for the bias and composite rigid bodies (Table 6.2) for M, written
with 3-D vectors (angular and linear parts apart, accelerations of the frame origins, as
Craig's Newton-Euler) rather than 6x6 matrices. Each body lives in its joint-aligned frame:
joint i's frame turned by a constant rotation that makes the joint axis z (the identity
when it already is). A joint's motion is then Rz(q_i): one sine, one cosine and 12 products
per body, shared by both passes; `pack` folds the constant rotations into the rows.

A planar chain (every joint axis parallel: each body's frame turns about its parent's z)
takes the same passes in the plane (`_plane_mass_and_bias`): every angular velocity and
acceleration is then along z, and the joint torques, M and the bias need only the in-plane
parts of the accelerations, forces and first moments, the z part of the moments and
inertias (the rest is the load on the bearings). `pack` marks such a chain (AXIS_SIGN).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from sims.plumbing.vector3 import ZERO, Rot, Sym, Vec, add, cross, rotate, rotate_sym, sym_times
from sims.robots.chain import Chain

# Columns of a packed body row; vectors and tensors in the body's joint-aligned frame.
ROTATION = 0  # 9: the frame at q_i = 0 in the parent body's frame (row-major)
TRANSLATION = 9  # 3: its origin, on joint i's axis, in the parent body's frame (m)
MASS = 12  # kg
FIRST_MOMENT = 13  # 3: mass times centre of mass (kg m)
INERTIA = 16  # 6: about the frame's origin (not the centre), xx, yy, zz, xy, xz, yz (kg m^2)
ARMATURE = 22  # J_m G^2 (kg m^2), on M's diagonal
# In a planar chain, +1 or -1 as the body's joint axis lies along or against its parent
# body's (body 0: +1); 0 in every row of a chain that is not planar.
AXIS_SIGN = 23
BODY_COLUMNS = 24
# A rotation entry this close to zero counts as zero in deciding that a chain is planar:
# a few roundings of a unit vector's, as an axis off the coordinate axes leaves them.
_PLANAR_TOLERANCE = 1e-15

# Scratch per body in `work`: the body's rotation into its parent (9), and the force (3) and
# moment (3) its own motion needs, from the outward pass for the inward one.
_SCRATCH_ROTATION, _SCRATCH_FORCE, _SCRATCH_MOMENT = 0, 9, 12
_SCRATCH_PER_BODY = 15
# The same in the plane: the in-plane block of the rotation (4), the force (2), the moment
# about z (1).
_PLANE_ROTATION, _PLANE_FORCE, _PLANE_MOMENT = 0, 4, 6
_PLANE_SCRATCH_PER_BODY = 7

Vec2 = tuple[float, float]
Rot2 = tuple[float, float, float, float]  # a rotation in the plane (x, y), row-major


def _aligning_rotation(axis: np.ndarray) -> np.ndarray:
    """A rotation (3, 3) whose z column is the unit `axis`: the joint-aligned frame in the
    joint frame; exact for a coordinate axis, the identity for +z."""
    largest = int(np.argmax(np.abs(axis)))
    x = np.cross(np.eye(3)[(largest + 2) % 3], axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def pack(chain: Chain, armature: np.ndarray) -> np.ndarray:
    """The chain as a C-contiguous (n, BODY_COLUMNS) float64 array, one row per body (the
    columns are this module's constants), with `armature` (n,) on M's diagonal."""
    n = chain.dof
    armature = np.asarray(armature, dtype=float)
    if armature.shape != (n,):
        raise ValueError(f"armature must have {n} entries, got shape {armature.shape}")
    bodies = np.zeros((n, BODY_COLUMNS))
    parent_alignment = np.eye(3)  # the root link's own frame
    for i in range(n):
        alignment = _aligning_rotation(chain.axis[i])
        origin = chain.joint_origin[i]
        com = alignment.T @ chain.com[i]
        mass = chain.mass[i]
        # Parallel-axis theorem: the inertia about the frame's origin.
        inertia = alignment.T @ chain.inertia[i] @ alignment
        inertia += mass * (com @ com * np.eye(3) - np.outer(com, com))
        row = bodies[i]
        row[ROTATION : ROTATION + 9] = (parent_alignment.T @ origin[:3, :3] @ alignment).ravel()
        row[TRANSLATION : TRANSLATION + 3] = parent_alignment.T @ origin[:3, 3]
        row[MASS] = mass
        row[FIRST_MOMENT : FIRST_MOMENT + 3] = mass * com
        row[INERTIA : INERTIA + 6] = inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
        row[ARMATURE] = armature[i]
        parent_alignment = alignment
    bodies[:, AXIS_SIGN] = axis_signs(bodies)
    return bodies


def axis_signs(bodies: np.ndarray) -> np.ndarray:
    """(n,) +1 or -1 per body as its joint axis lies along or against its parent body's,
    if the chain is planar (every body after the first turns about an axis parallel to
    its parent's: its rotation into the parent keeps z, to _PLANAR_TOLERANCE), else zeros.
    Body 0's frame at q = 0 may be any: the root does not move."""
    rotations = bodies[:, ROTATION : ROTATION + 9].reshape(-1, 3, 3)
    out_of_plane = np.concatenate([rotations[1:, :2, 2], rotations[1:, 2, :2]], axis=1)
    if np.any(np.abs(out_of_plane) > _PLANAR_TOLERANCE):
        return np.zeros(bodies.shape[0])
    return np.concatenate([[1.0], np.sign(rotations[1:, 2, 2])])


def work_size(n: int) -> int:
    """The length of the scratch array `mass_and_bias` and `solve_spd` of an n-joint chain
    need (one array serves both, in turn)."""
    return max(_SCRATCH_PER_BODY * n, n * n)


def new_work(n: int) -> np.ndarray:
    """A scratch array for an n-joint chain."""
    return np.zeros(work_size(n))


@njit(cache=True, inline="always")
def _vec(array: np.ndarray, start: int) -> Vec:
    return (array[start], array[start + 1], array[start + 2])


@njit(cache=True, inline="always")
def _body_vec(bodies: np.ndarray, i: int, column: int) -> Vec:
    return (bodies[i, column], bodies[i, column + 1], bodies[i, column + 2])


@njit(cache=True, inline="always")
def _body_sym(bodies: np.ndarray, i: int) -> Sym:
    return (
        bodies[i, INERTIA],
        bodies[i, INERTIA + 1],
        bodies[i, INERTIA + 2],
        bodies[i, INERTIA + 3],
        bodies[i, INERTIA + 4],
        bodies[i, INERTIA + 5],
    )


@njit(cache=True, inline="always")
def _body_rotation(bodies: np.ndarray, i: int) -> Rot:
    return (
        bodies[i, ROTATION],
        bodies[i, ROTATION + 1],
        bodies[i, ROTATION + 2],
        bodies[i, ROTATION + 3],
        bodies[i, ROTATION + 4],
        bodies[i, ROTATION + 5],
        bodies[i, ROTATION + 6],
        bodies[i, ROTATION + 7],
        bodies[i, ROTATION + 8],
    )


@njit(cache=True, inline="always")
def _stored_rotation(work: np.ndarray, i: int) -> Rot:
    k = _SCRATCH_PER_BODY * i + _SCRATCH_ROTATION
    return (
        work[k],
        work[k + 1],
        work[k + 2],
        work[k + 3],
        work[k + 4],
        work[k + 5],
        work[k + 6],
        work[k + 7],
        work[k + 8],
    )


@njit(cache=True, inline="always")
def _rotate_back(R: Rot, v: Vec) -> Vec:
    """R^T v."""
    return (
        R[0] * v[0] + R[3] * v[1] + R[6] * v[2],
        R[1] * v[0] + R[4] * v[1] + R[7] * v[2],
        R[2] * v[0] + R[5] * v[1] + R[8] * v[2],
    )


@njit(cache=True, inline="always")
def sym_sum(a: Sym, b: Sym) -> Sym:
    """a + b of two symmetric tensors (xx, yy, zz, xy, xz, yz): a body's inertia and that of
    the bodies beyond it, the composite's."""
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@njit(cache=True, inline="always")
def _transmit(R: Rot, origin: Vec, force: Vec, moment: Vec) -> tuple[Vec, Vec]:
    """A force and a moment about a body's origin, in its parent's frame and about the
    parent's origin."""
    parent_force = rotate(R, force)
    return parent_force, add(rotate(R, moment), cross(origin, parent_force))


@njit(cache=True, inline="always")
def _inertia_in_parent(
    R: Rot, origin: Vec, mass: float, first_moment: Vec, inertia: Sym
) -> tuple[Vec, Sym]:
    """A body's first moment and inertia about its origin, moved into its parent's frame
    and about the parent's origin.

    I_parent = R I R^T + 2 (p . u) 1 - (p u^T + u p^T), u = R h + (m / 2) p: the
    parallel-axis theorem for a body whose first moment R h is not zero."""
    h = rotate(R, first_moment)
    turned = rotate_sym(R, inertia)
    px, py, pz = origin
    ux, uy, uz = h[0] + 0.5 * mass * px, h[1] + 0.5 * mass * py, h[2] + 0.5 * mass * pz
    twice_pu = 2.0 * (px * ux + py * uy + pz * uz)
    moved = (
        turned[0] + twice_pu - 2.0 * px * ux,
        turned[1] + twice_pu - 2.0 * py * uy,
        turned[2] + twice_pu - 2.0 * pz * uz,
        turned[3] - (px * uy + ux * py),
        turned[4] - (px * uz + ux * pz),
        turned[5] - (py * uz + uy * pz),
    )
    return (h[0] + mass * px, h[1] + mass * py, h[2] + mass * pz), moved


@njit(cache=True, inline="always")
def turned(B: Rot, c: float, s: float) -> Rot:
    """R = B Rz(q): a body's frame at q = 0 (B, in its parent's frame) turned about its z
    axis by q (cos c, sin s)."""
    return (
        c * B[0] + s * B[1], c * B[1] - s * B[0], B[2],
        c * B[3] + s * B[4], c * B[4] - s * B[3], B[5],
        c * B[6] + s * B[7], c * B[7] - s * B[6], B[8],
    )  # fmt: skip


@njit(cache=True, inline="always")
def outward_body(
    R: Rot, origin: Vec, rate: float, mass: float, first_moment: Vec, inertia: Sym,
    acceleration: Vec, angular_velocity: Vec, angular_acceleration: Vec,
) -> tuple[Vec, Vec, Vec, Vec, Vec]:  # fmt: skip
    """One body of the outward pass (Featherstone Table 5.1), at qdd = 0: from its parent
    origin's acceleration and angular velocity and acceleration (parent's frame), this
    body's, in its frame R (`turned`) whose origin is `origin`, with its joint's `rate`;
    and the force and moment about its origin that its motion needs. Both kernels' (the
    scalar `_outward_pass` and the batch kernel's lanes), so that they round alike.

    Returns:
        (acceleration, angular_velocity, angular_acceleration, force, moment).
    """
    # The origin's acceleration, from the parent's origin's, then in this frame.
    acceleration = _rotate_back(
        R,
        add(
            add(acceleration, cross(angular_acceleration, origin)),
            cross(angular_velocity, cross(angular_velocity, origin)),
        ),
    )
    inherited = _rotate_back(R, angular_velocity)
    angular_velocity = (inherited[0], inherited[1], inherited[2] + rate)
    # inherited x (rate z): the joint's axis carried round by the parent's rotation.
    angular_acceleration = add(
        _rotate_back(R, angular_acceleration), (rate * inherited[1], -rate * inherited[0], 0.0)
    )
    # Newton-Euler about the origin: f = m a + wd x h + w x (w x h),
    # n = I wd + w x (I w) + h x a.
    force = add(
        (mass * acceleration[0], mass * acceleration[1], mass * acceleration[2]),
        add(
            cross(angular_acceleration, first_moment),
            cross(angular_velocity, cross(angular_velocity, first_moment)),
        ),
    )
    moment = add(
        add(
            sym_times(inertia, angular_acceleration),
            cross(angular_velocity, sym_times(inertia, angular_velocity)),
        ),
        cross(first_moment, acceleration),
    )
    return acceleration, angular_velocity, angular_acceleration, force, moment


@njit(cache=True)
def _outward_pass(state: np.ndarray, bodies: np.ndarray, gravity: float, work: np.ndarray) -> None:
    """Per body: its rotation into its parent and the force and moment about its origin
    that its motion at (q, qd, qdd = 0) = (state[0], state[1]) needs, gravity as an upward
    acceleration of the base (Featherstone Table 5.1, outward loop); into `work`."""
    angular_velocity = ZERO
    angular_acceleration = ZERO
    acceleration = (0.0, 0.0, gravity)  # of the parent's origin
    for i in range(bodies.shape[0]):
        R = turned(_body_rotation(bodies, i), math.cos(state[0, i]), math.sin(state[0, i]))
        acceleration, angular_velocity, angular_acceleration, force, moment = outward_body(
            R,
            _body_vec(bodies, i, TRANSLATION),
            state[1, i],
            bodies[i, MASS],
            _body_vec(bodies, i, FIRST_MOMENT),
            _body_sym(bodies, i),
            acceleration,
            angular_velocity,
            angular_acceleration,
        )
        k = _SCRATCH_PER_BODY * i
        for j in range(9):
            work[k + _SCRATCH_ROTATION + j] = R[j]
        for j in range(3):
            work[k + _SCRATCH_FORCE + j] = force[j]
            work[k + _SCRATCH_MOMENT + j] = moment[j]


@njit(cache=True)
def mass_and_bias(
    state: np.ndarray,
    bodies: np.ndarray,
    gravity: float,
    M: np.ndarray,
    bias: np.ndarray,
    work: np.ndarray,
) -> None:
    """M(q) (n, n), armature included, into `M`, and C(q, qd) qd + G(q) (n,) into `bias`,
    at q = state[0], qd = state[1] (`state` of 2 rows or more, n columns; its rows are read,
    not sliced, as the kernels hold their states), gravity `gravity` (m/s^2) along -z of
    the root link; `work` from `new_work(n)`. A chain `pack` marked planar (AXIS_SIGN)
    takes the passes in the plane."""
    if bodies[0, AXIS_SIGN] != 0.0:
        _plane_mass_and_bias(state, bodies, gravity, M, bias, work)
    else:
        _spatial_mass_and_bias(state, bodies, gravity, M, bias, work)


@njit(cache=True, inline="always")
def _spatial_mass_and_bias(
    state: np.ndarray,
    bodies: np.ndarray,
    gravity: float,
    M: np.ndarray,
    bias: np.ndarray,
    work: np.ndarray,
) -> None:
    """`mass_and_bias` of any chain, in 3-D."""
    _outward_pass(state, bodies, gravity, work)
    # Carried inward: what bodies i+1.. put on body i through joint i+1 (force, moment
    # about body i's origin) and their composite first moment and inertia, in i's frame.
    outer_force, outer_moment = ZERO, ZERO
    outer_mass, outer_first_moment = 0.0, ZERO
    outer_inertia = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    for i in range(bodies.shape[0] - 1, -1, -1):
        k = _SCRATCH_PER_BODY * i
        force = add(_vec(work, k + _SCRATCH_FORCE), outer_force)
        moment = add(_vec(work, k + _SCRATCH_MOMENT), outer_moment)
        bias[i] = moment[2]
        mass = bodies[i, MASS] + outer_mass
        first_moment = add(_body_vec(bodies, i, FIRST_MOMENT), outer_first_moment)
        inertia = sym_sum(_body_sym(bodies, i), outer_inertia)
        M[i, i] = inertia[2] + bodies[i, ARMATURE]
        # Column i (Table 6.2): the composite's momentum under a unit rate of joint i,
        # z x h and I z, carried inward joint by joint.
        column_force = (-first_moment[1], first_moment[0], 0.0)
        column_moment = (inertia[4], inertia[5], inertia[2])
        for j in range(i - 1, -1, -1):
            column_force, column_moment = _transmit(
                _stored_rotation(work, j + 1),
                _body_vec(bodies, j + 1, TRANSLATION),
                column_force,
                column_moment,
            )
            M[i, j] = column_moment[2]
            M[j, i] = column_moment[2]
        if i > 0:
            R = _stored_rotation(work, i)
            origin = _body_vec(bodies, i, TRANSLATION)
            outer_force, outer_moment = _transmit(R, origin, force, moment)
            outer_mass = mass
            outer_first_moment, outer_inertia = _inertia_in_parent(
                R, origin, mass, first_moment, inertia
            )


# --- The planar chain's passes: `outward_body`, `_transmit` and `_inertia_in_parent` with
# every angular velocity and acceleration along z, in-plane vectors (x, y) and z scalars.


@njit(cache=True, inline="always")
def body_vec2(bodies: np.ndarray, i: int, column: int) -> Vec2:
    """The in-plane part (x, y) of body i's 3-vector at `column`."""
    return (bodies[i, column], bodies[i, column + 1])


@njit(cache=True, inline="always")
def plane_rotation(bodies: np.ndarray, i: int) -> Rot2:
    """The in-plane block of body i's frame at q = 0 in its parent body's; for body 0, the
    identity: it turns in its own frame at q = 0, where `plane_gravity` gives gravity."""
    if i == 0:
        return (1.0, 0.0, 0.0, 1.0)
    return (bodies[i, ROTATION], bodies[i, ROTATION + 1],
            bodies[i, ROTATION + 3], bodies[i, ROTATION + 4])  # fmt: skip


@njit(cache=True, inline="always")
def plane_gravity(bodies: np.ndarray, gravity: float) -> Vec2:
    """The base's upward acceleration `gravity` in body 0's frame at q = 0, in-plane: the
    x, y of B^T (0, 0, g), B that frame in the root link's (its z part loads the bearings)."""
    return (gravity * bodies[0, ROTATION + 6], gravity * bodies[0, ROTATION + 7])


@njit(cache=True, inline="always")
def plane_turned(B: Rot2, c: float, s: float) -> Rot2:
    """`turned` in the plane: B Rz(q) (cos c, sin s)."""
    return (c * B[0] + s * B[1], c * B[1] - s * B[0], c * B[2] + s * B[3], c * B[3] - s * B[2])


@njit(cache=True, inline="always")
def plane_outward_body(
    R: Rot2, origin: Vec2, sign: float, rate: float, mass: float, first_moment: Vec2,
    inertia: float, acceleration: Vec2, angular_velocity: float, angular_acceleration: float,
) -> tuple[Vec2, float, float, Vec2, float]:  # fmt: skip
    """`outward_body` in the plane: `inertia` is I_zz about the origin, `sign` the body's
    AXIS_SIGN, the angular velocity and acceleration their z parts. Both kernels'.

    Returns:
        (acceleration, angular_velocity, angular_acceleration, force, moment about z).
    """
    w, wd = angular_velocity, angular_acceleration
    px, py = origin
    # a + wd x p + w x (w x p) at this origin, then in this frame (R^T).
    vx = acceleration[0] - wd * py - w * w * px
    vy = acceleration[1] + wd * px - w * w * py
    ax, ay = R[0] * vx + R[2] * vy, R[1] * vx + R[3] * vy
    # The parent's rotation about z, seen along this z (R^T z_parent = sign z), plus the
    # joint's; the parent's w x (rate z) is zero, both along z.
    w, wd = sign * w + rate, sign * wd
    hx, hy = first_moment
    # f = m a + wd x h + w x (w x h) and n_z = I_zz wd + (h x a)_z: (w x I w)_z is zero.
    force = (mass * ax - wd * hy - w * w * hx, mass * ay + wd * hx - w * w * hy)
    return (ax, ay), w, wd, force, inertia * wd + (hx * ay - hy * ax)


@njit(cache=True, inline="always")
def plane_transmit(R: Rot2, origin: Vec2, sign: float, force: Vec2,
                   moment: float) -> tuple[Vec2, float]:  # fmt: skip
    """`_transmit` in the plane: the in-plane force and the moment about z in the parent's
    frame, about its origin."""
    fx = R[0] * force[0] + R[1] * force[1]
    fy = R[2] * force[0] + R[3] * force[1]
    return (fx, fy), sign * moment + (origin[0] * fy - origin[1] * fx)


@njit(cache=True, inline="always")
def plane_inertia_in_parent(R: Rot2, origin: Vec2, mass: float, first_moment: Vec2,
                            inertia: float) -> tuple[Vec2, float]:  # fmt: skip
    """`_inertia_in_parent` in the plane: the in-plane first moment and I_zz (the z row of
    R I R^T is I_zz's, R keeping z)."""
    hx = R[0] * first_moment[0] + R[1] * first_moment[1]
    hy = R[2] * first_moment[0] + R[3] * first_moment[1]
    px, py = origin
    ux, uy = hx + 0.5 * mass * px, hy + 0.5 * mass * py
    return (hx + mass * px, hy + mass * py), inertia + 2.0 * (px * ux + py * uy)


@njit(cache=True, inline="always")
def _plane_mass_and_bias(
    state: np.ndarray,
    bodies: np.ndarray,
    gravity: float,
    M: np.ndarray,
    bias: np.ndarray,
    work: np.ndarray,
) -> None:
    """`mass_and_bias` of a planar chain, the passes of `_spatial_mass_and_bias` in the
    plane."""
    n = bodies.shape[0]
    acceleration, angular_velocity, angular_acceleration = plane_gravity(bodies, gravity), 0.0, 0.0
    for i in range(n):  # outward (Table 5.1); body 0's origin is not read, the root at rest
        R = plane_turned(plane_rotation(bodies, i), math.cos(state[0, i]), math.sin(state[0, i]))
        acceleration, angular_velocity, angular_acceleration, force, moment = plane_outward_body(
            R,
            body_vec2(bodies, i, TRANSLATION),
            bodies[i, AXIS_SIGN],
            state[1, i],
            bodies[i, MASS],
            body_vec2(bodies, i, FIRST_MOMENT),
            bodies[i, INERTIA + 2],
            acceleration,
            angular_velocity,
            angular_acceleration,
        )
        k = _PLANE_SCRATCH_PER_BODY * i
        for j in range(4):
            work[k + _PLANE_ROTATION + j] = R[j]
        work[k + _PLANE_FORCE], work[k + _PLANE_FORCE + 1] = force
        work[k + _PLANE_MOMENT] = moment
    outer_force, outer_moment = (0.0, 0.0), 0.0
    outer_mass, outer_first_moment, outer_inertia = 0.0, (0.0, 0.0), 0.0
    for i in range(n - 1, -1, -1):  # inward, and M's columns (Table 6.2)
        k = _PLANE_SCRATCH_PER_BODY * i
        force = (work[k + _PLANE_FORCE] + outer_force[0],
                 work[k + _PLANE_FORCE + 1] + outer_force[1])  # fmt: skip
        moment = work[k + _PLANE_MOMENT] + outer_moment
        bias[i] = moment
        mass = bodies[i, MASS] + outer_mass
        first_moment = (bodies[i, FIRST_MOMENT] + outer_first_moment[0],
                        bodies[i, FIRST_MOMENT + 1] + outer_first_moment[1])  # fmt: skip
        inertia = bodies[i, INERTIA + 2] + outer_inertia
        M[i, i] = inertia + bodies[i, ARMATURE]
        column_force, column_moment = (-first_moment[1], first_moment[0]), inertia  # z x h, I z
        for j in range(i - 1, -1, -1):
            column_force, column_moment = plane_transmit(
                _stored_plane_rotation(work, j + 1),
                body_vec2(bodies, j + 1, TRANSLATION),
                bodies[j + 1, AXIS_SIGN],
                column_force,
                column_moment,
            )
            M[i, j] = column_moment
            M[j, i] = column_moment
        if i > 0:
            R = _stored_plane_rotation(work, i)
            origin = body_vec2(bodies, i, TRANSLATION)
            outer_force, outer_moment = plane_transmit(R, origin, bodies[i, AXIS_SIGN], force,
                                                       moment)  # fmt: skip
            outer_mass = mass
            outer_first_moment, outer_inertia = plane_inertia_in_parent(
                R, origin, mass, first_moment, inertia
            )


@njit(cache=True, inline="always")
def _stored_plane_rotation(work: np.ndarray, i: int) -> Rot2:
    k = _PLANE_SCRATCH_PER_BODY * i + _PLANE_ROTATION
    return (work[k], work[k + 1], work[k + 2], work[k + 3])


@njit(cache=True)
def solve_spd(M: np.ndarray, rhs: np.ndarray, x: np.ndarray, work: np.ndarray) -> None:
    """x = M^-1 rhs for a symmetric positive-definite M (n, n), by M = L D L^T from M's
    lower triangle (M is left as it is; `x` may be `rhs`). An M that is not positive
    definite (a pivot d_i <= 0) gives x all NaN.

    L D L^T rather than Cholesky L L^T (Golub & Van Loan, Matrix Computations, ch. 4): no
    square root, so each pivot waits on one division, not on a square root and a division
    (the arm kernel on `planar2` ran 10 % faster, docs/performance.md). In `work` (n * n):
    L's strict lower triangle, the reciprocal pivots 1 / d_i on the diagonal, and L D's
    entries of the row being built in the upper triangle, transposed."""
    n = M.shape[0]
    for i in range(n):
        for j in range(i):
            s = M[i, j]
            for k in range(j):
                s -= work[k * n + i] * work[j * n + k]  # (L D)_ik L_jk
            work[j * n + i] = s  # (L D)_ij
            work[i * n + j] = s * work[j * n + j]  # L_ij = (L D)_ij / d_j
        s = M[i, i]
        for k in range(i):
            s -= work[k * n + i] * work[i * n + k]  # (L D)_ik L_ik
        if not s > 0.0:
            for k in range(n):
                x[k] = np.nan
            return
        work[i * n + i] = 1.0 / s
    for i in range(n):  # L z = rhs
        s = rhs[i]
        for k in range(i):
            s -= work[i * n + k] * x[k]
        x[i] = s
    for i in range(n - 1, -1, -1):  # L^T x = D^-1 z
        s = x[i] * work[i * n + i]
        for k in range(i + 1, n):
            s -= work[k * n + i] * x[k]
        x[i] = s
