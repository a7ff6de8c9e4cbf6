"""PUMA560 rigid-body dynamics, joints 1-3 (wrist locked): M(q), C(q, qd) qd, G(q).

The kernels read a packed model (see `sims.robots.puma560.parameters.packed_model`), so the
plant can carry a payload or mass errors the controllers do not know. Everything is
expressed in the base frame: the mass matrix from the bodies' Jacobians, the bias torque
C(q, qd) qd + G(q) from a recursive Newton-Euler pass.
`dynamics` returns both from one kinematics pass.

This generic code is the reference: the simulation kernel uses the closed form generated
from it (`sims.robots.puma560.dynamics`, checked against it by `tests/test_fast_dynamics.py`).

The public functions below take length-3 arrays (rad, rad/s) and use the nominal arm.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.plumbing.vector3 import (
    ZERO,
    Rot,
    Sym,
    Vec,
    add,
    compose,
    cross,
    dot,
    rotate,
    rotate_sym,
    scale,
    sub,
    sym_times,
)
from sims.robots.puma560 import parameters as p


@njit(cache=True, inline="always")
def _dh_rotation(ct: float, st: float, model: np.ndarray, joint: int) -> Rot:
    ca, sa = model[joint, p.COS_ALPHA], model[joint, p.SIN_ALPHA]
    return (ct, -st * ca, st * sa, st, ct * ca, -ct * sa, 0.0, sa, ca)


@njit(cache=True, inline="always")
def _dh_offset(ct: float, st: float, model: np.ndarray, joint: int) -> Vec:
    a = model[joint, p.A]
    return (a * ct, a * st, model[joint, p.D])


@njit(cache=True, inline="always")
def _body_inertia(model: np.ndarray, body: int) -> Sym:
    return (
        model[body, p.I_XX],
        model[body, p.I_YY],
        model[body, p.I_ZZ],
        model[body, p.I_XY],
        model[body, p.I_XZ],
        model[body, p.I_YZ],
    )


@njit(cache=True, inline="always")
def _body_com(model: np.ndarray, body: int) -> Vec:
    return (model[body, p.COM_X], model[body, p.COM_Y], model[body, p.COM_Z])


@njit(cache=True, inline="always")
def _kinematics(q0: float, q1: float, q2: float, model: np.ndarray):
    """Joint axes z0..z2, frame origins o1..o3, body centres c1..c3 and body inertias
    (about their centres) in the base frame."""
    c0, s0, c1, s1, c2, s2 = np.cos(q0), np.sin(q0), np.cos(q1), np.sin(q1), np.cos(q2), np.sin(q2)
    R1 = _dh_rotation(c0, s0, model, 0)
    o1 = _dh_offset(c0, s0, model, 0)
    R2 = compose(R1, _dh_rotation(c1, s1, model, 1))
    o2 = add(o1, rotate(R1, _dh_offset(c1, s1, model, 1)))
    R3 = compose(R2, _dh_rotation(c2, s2, model, 2))
    o3 = add(o2, rotate(R2, _dh_offset(c2, s2, model, 2)))
    z0 = (0.0, 0.0, 1.0)
    z1 = (R1[2], R1[5], R1[8])
    z2 = (R2[2], R2[5], R2[8])
    c1 = add(o1, rotate(R1, _body_com(model, 0)))
    c2 = add(o2, rotate(R2, _body_com(model, 1)))
    c3 = add(o3, rotate(R3, _body_com(model, 2)))
    I1 = rotate_sym(R1, _body_inertia(model, 0))
    I2 = rotate_sym(R2, _body_inertia(model, 1))
    I3 = rotate_sym(R3, _body_inertia(model, 2))
    return z0, z1, z2, o1, o2, c1, c2, c3, I1, I2, I3


@njit(cache=True, inline="always")
def _mass_matrix(kin, model: np.ndarray) -> Sym:
    """M = sum_i m_i Jv_i^T Jv_i + Jw_i^T I_i Jw_i, plus the motor armature."""
    z0, z1, z2, o1, o2, c1, c2, c3, I1, I2, I3 = kin
    origin = ZERO
    m1, m2, m3 = model[0, p.MASS], model[1, p.MASS], model[2, p.MASS]
    # Linear-velocity Jacobian columns of each body centre: z_j x (c_i - o_j).
    v10 = cross(z0, sub(c1, origin))
    v20 = cross(z0, sub(c2, origin))
    v21 = cross(z1, sub(c2, o1))
    v30 = cross(z0, sub(c3, origin))
    v31 = cross(z1, sub(c3, o1))
    v32 = cross(z2, sub(c3, o2))
    # Angular-velocity Jacobian columns are the axes z_j themselves.
    I1z0, I2z0, I2z1 = sym_times(I1, z0), sym_times(I2, z0), sym_times(I2, z1)
    I3z0, I3z1, I3z2 = sym_times(I3, z0), sym_times(I3, z1), sym_times(I3, z2)
    m00 = (
        m1 * dot(v10, v10)
        + m2 * dot(v20, v20)
        + m3 * dot(v30, v30)
        + dot(z0, I1z0)
        + dot(z0, I2z0)
        + dot(z0, I3z0)
    )
    m01 = m2 * dot(v20, v21) + m3 * dot(v30, v31) + dot(z0, I2z1) + dot(z0, I3z1)
    m02 = m3 * dot(v30, v32) + dot(z0, I3z2)
    m11 = m2 * dot(v21, v21) + m3 * dot(v31, v31) + dot(z1, I2z1) + dot(z1, I3z1)
    m12 = m3 * dot(v31, v32) + dot(z1, I3z2)
    m22 = m3 * dot(v32, v32) + dot(z2, I3z2)
    return (
        m00 + model[0, p.ARMATURE_COL],
        m11 + model[1, p.ARMATURE_COL],
        m22 + model[2, p.ARMATURE_COL],
        m01,
        m02,
        m12,
    )


@njit(cache=True, inline="always")
def _body_wrench(mass: float, inertia: Sym, w: Vec, wd: Vec, a_com: Vec):
    """Newton-Euler force and moment (about the centre) of one body."""
    force = scale(a_com, mass)
    moment = add(sym_times(inertia, wd), cross(w, sym_times(inertia, w)))
    return force, moment


@njit(cache=True, inline="always")
def _point_acceleration(a_ref: Vec, w: Vec, wd: Vec, offset: Vec) -> Vec:
    return add(a_ref, add(cross(wd, offset), cross(w, cross(w, offset))))


@njit(cache=True, inline="always")
def _inverse_dynamics(kin, model: np.ndarray, qd: Vec, qdd: Vec, gravity: float) -> Vec:
    """Recursive Newton-Euler in the base frame: M qdd + C qd + G (armature included).

    Gravity enters as an upward acceleration of the base. Moments n_i are taken about
    the origin o_{i-1} on the axis of joint i.
    """
    z0, z1, z2, o1, o2, c1, c2, c3, I1, I2, I3 = kin
    origin = ZERO
    a0 = (0.0, 0.0, gravity)
    # Outward pass: angular velocity/acceleration and accelerations of origins and centres.
    w1 = scale(z0, qd[0])
    wd1 = scale(z0, qdd[0])
    w2 = add(w1, scale(z1, qd[1]))
    wd2 = add(add(wd1, scale(z1, qdd[1])), cross(w1, scale(z1, qd[1])))
    w3 = add(w2, scale(z2, qd[2]))
    wd3 = add(add(wd2, scale(z2, qdd[2])), cross(w2, scale(z2, qd[2])))
    a1 = _point_acceleration(a0, w1, wd1, sub(o1, origin))
    a2 = _point_acceleration(a1, w2, wd2, sub(o2, o1))
    ac1 = _point_acceleration(a0, w1, wd1, sub(c1, origin))
    ac2 = _point_acceleration(a1, w2, wd2, sub(c2, o1))
    ac3 = _point_acceleration(a2, w3, wd3, sub(c3, o2))
    F1, N1 = _body_wrench(model[0, p.MASS], I1, w1, wd1, ac1)
    F2, N2 = _body_wrench(model[1, p.MASS], I2, w2, wd2, ac2)
    F3, N3 = _body_wrench(model[2, p.MASS], I3, w3, wd3, ac3)
    # Inward pass: forces and moments transmitted through each joint.
    f3 = F3
    n3 = add(N3, cross(sub(c3, o2), F3))
    f2 = add(F2, f3)
    n2 = add(add(N2, cross(sub(c2, o1), F2)), add(n3, cross(sub(o2, o1), f3)))
    n1 = add(add(N1, cross(sub(c1, origin), F1)), add(n2, cross(sub(o1, origin), f2)))
    return (
        dot(n1, z0) + model[0, p.ARMATURE_COL] * qdd[0],
        dot(n2, z1) + model[1, p.ARMATURE_COL] * qdd[1],
        dot(n3, z2) + model[2, p.ARMATURE_COL] * qdd[2],
    )


@njit(cache=True, inline="always")
def dynamics(q: Vec, qd: Vec, model: np.ndarray, gravity: float):
    """Mass matrix (Sym) and bias torque C(q, qd) qd + G(q) (Vec) at one state."""
    kin = _kinematics(q[0], q[1], q[2], model)
    return _mass_matrix(kin, model), _inverse_dynamics(kin, model, qd, ZERO, gravity)


@njit(cache=True, inline="always")
def _inverse_dynamics_at(q: Vec, qd: Vec, qdd: Vec, model: np.ndarray, gravity: float) -> Vec:
    return _inverse_dynamics(_kinematics(q[0], q[1], q[2], model), model, qd, qdd, gravity)


def _vec(x: np.ndarray, name: str) -> Vec:
    x = np.asarray(x, dtype=float)
    if x.shape != (3,):
        raise ValueError(f"{name} must have 3 entries (joints 1-3), got shape {x.shape}")
    return (float(x[0]), float(x[1]), float(x[2]))


def _sym_to_matrix(M: Sym) -> np.ndarray:
    return np.array([[M[0], M[3], M[4]], [M[3], M[1], M[5]], [M[4], M[5], M[2]]])


NOMINAL_MODEL = p.packed_model()


def mass_matrix(q: np.ndarray, model: np.ndarray = NOMINAL_MODEL) -> np.ndarray:
    """Joint-space inertia M(q) (3x3, kg m^2), motor armature included."""
    M, _ = dynamics(_vec(q, "q"), ZERO, model, p.GRAVITY)
    return _sym_to_matrix(M)


def coriolis_torque(q: np.ndarray, qd: np.ndarray, model: np.ndarray = NOMINAL_MODEL) -> np.ndarray:
    """Coriolis and centrifugal torque C(q, qd) qd (N m)."""
    return np.array(_inverse_dynamics_at(_vec(q, "q"), _vec(qd, "qd"), ZERO, model, 0.0))


def gravity_torque(q: np.ndarray, model: np.ndarray = NOMINAL_MODEL) -> np.ndarray:
    """Gravity torque G(q) (N m)."""
    return np.array(_inverse_dynamics_at(_vec(q, "q"), ZERO, ZERO, model, p.GRAVITY))


def inverse_dynamics(
    q: np.ndarray, qd: np.ndarray, qdd: np.ndarray, model: np.ndarray = NOMINAL_MODEL
) -> np.ndarray:
    """Joint torque M(q) qdd + C(q, qd) qd + G(q) (N m)."""
    return np.array(
        _inverse_dynamics_at(_vec(q, "q"), _vec(qd, "qd"), _vec(qdd, "qdd"), model, p.GRAVITY)
    )
