"""Tuple algebra for the compiled kernels.

Vectors are 3-tuples, rotations 9-tuples (row-major) and symmetric matrices 6-tuples
(xx, yy, zz, xy, xz, yz). Tuples live in registers, so the inner loop allocates nothing.

The scalar kernel is compiled without fast-math: each operation rounds as IEEE 754 says,
in the order written, wherever LLVM inlines it. So the batch kernel on the same functions
(`sims.batch.kernel_libm`) gives every run bit for bit, and a run compiled afresh equals one
loaded from numba's cache. (Fast-math bought no measurable speed here: docs/batch.md.)
"""

from __future__ import annotations

from numba import njit

Vec = tuple[float, float, float]
Rot = tuple[float, float, float, float, float, float, float, float, float]
Sym = tuple[float, float, float, float, float, float]

ZERO: Vec = (0.0, 0.0, 0.0)


@njit(cache=True, inline="always")
def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True, inline="always")
def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True, inline="always")
def scale(a: Vec, k: float) -> Vec:
    return (a[0] * k, a[1] * k, a[2] * k)


@njit(cache=True, inline="always")
def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True, inline="always")
def cross(a: Vec, b: Vec) -> Vec:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


@njit(cache=True, inline="always")
def rotate(R: Rot, v: Vec) -> Vec:
    return (
        R[0] * v[0] + R[1] * v[1] + R[2] * v[2],
        R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
        R[6] * v[0] + R[7] * v[1] + R[8] * v[2],
    )


@njit(cache=True, inline="always")
def compose(R: Rot, S: Rot) -> Rot:
    return (
        R[0] * S[0] + R[1] * S[3] + R[2] * S[6],
        R[0] * S[1] + R[1] * S[4] + R[2] * S[7],
        R[0] * S[2] + R[1] * S[5] + R[2] * S[8],
        R[3] * S[0] + R[4] * S[3] + R[5] * S[6],
        R[3] * S[1] + R[4] * S[4] + R[5] * S[7],
        R[3] * S[2] + R[4] * S[5] + R[5] * S[8],
        R[6] * S[0] + R[7] * S[3] + R[8] * S[6],
        R[6] * S[1] + R[7] * S[4] + R[8] * S[7],
        R[6] * S[2] + R[7] * S[5] + R[8] * S[8],
    )


@njit(cache=True, inline="always")
def sym_times(I: Sym, v: Vec) -> Vec:
    return (
        I[0] * v[0] + I[3] * v[1] + I[4] * v[2],
        I[3] * v[0] + I[1] * v[1] + I[5] * v[2],
        I[4] * v[0] + I[5] * v[1] + I[2] * v[2],
    )


@njit(cache=True, inline="always")
def rotate_sym(R: Rot, I: Sym) -> Sym:
    """R I R^T for a symmetric I."""
    c0 = sym_times(I, (R[0], R[1], R[2]))
    c1 = sym_times(I, (R[3], R[4], R[5]))
    c2 = sym_times(I, (R[6], R[7], R[8]))
    r0 = (R[0], R[1], R[2])
    r1 = (R[3], R[4], R[5])
    r2 = (R[6], R[7], R[8])
    return (dot(r0, c0), dot(r1, c1), dot(r2, c2), dot(r0, c1), dot(r0, c2), dot(r1, c2))


@njit(cache=True, inline="always")
def solve_spd(M: Sym, b: Vec) -> Vec:
    """Solve M x = b for a symmetric positive-definite 3x3 M (adjugate over determinant:
    independent products, no serial chain of square roots and divisions)."""
    a00 = M[1] * M[2] - M[5] * M[5]
    a01 = M[4] * M[5] - M[3] * M[2]
    a02 = M[3] * M[5] - M[4] * M[1]
    a11 = M[0] * M[2] - M[4] * M[4]
    a12 = M[3] * M[4] - M[0] * M[5]
    a22 = M[0] * M[1] - M[3] * M[3]
    inverse_det = 1.0 / (M[0] * a00 + M[3] * a01 + M[4] * a02)
    return (
        (a00 * b[0] + a01 * b[1] + a02 * b[2]) * inverse_det,
        (a01 * b[0] + a11 * b[1] + a12 * b[2]) * inverse_det,
        (a02 * b[0] + a12 * b[1] + a22 * b[2]) * inverse_det,
    )
