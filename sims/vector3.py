"""Tuple algebra for the compiled kernels.

Vectors are 3-tuples, rotations 9-tuples (row-major) and symmetric matrices 6-tuples
(xx, yy, zz, xy, xz, yz). Tuples live in registers, so the inner loop allocates nothing.
"""

from __future__ import annotations

from numba import njit

Vec = tuple[float, float, float]
Rot = tuple[float, float, float, float, float, float, float, float, float]
Sym = tuple[float, float, float, float, float, float]

ZERO: Vec = (0.0, 0.0, 0.0)


@njit(cache=True)
def add(a: Vec, b: Vec) -> Vec:
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@njit(cache=True)
def sub(a: Vec, b: Vec) -> Vec:
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@njit(cache=True)
def scale(a: Vec, k: float) -> Vec:
    return (a[0] * k, a[1] * k, a[2] * k)


@njit(cache=True)
def dot(a: Vec, b: Vec) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@njit(cache=True)
def cross(a: Vec, b: Vec) -> Vec:
    return (
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    )


@njit(cache=True)
def rotate(R: Rot, v: Vec) -> Vec:
    return (
        R[0] * v[0] + R[1] * v[1] + R[2] * v[2],
        R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
        R[6] * v[0] + R[7] * v[1] + R[8] * v[2],
    )


@njit(cache=True)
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


@njit(cache=True)
def sym_times(I: Sym, v: Vec) -> Vec:
    return (
        I[0] * v[0] + I[3] * v[1] + I[4] * v[2],
        I[3] * v[0] + I[1] * v[1] + I[5] * v[2],
        I[4] * v[0] + I[5] * v[1] + I[2] * v[2],
    )


@njit(cache=True)
def rotate_sym(R: Rot, I: Sym) -> Sym:
    """R I R^T for a symmetric I."""
    c0 = sym_times(I, (R[0], R[1], R[2]))
    c1 = sym_times(I, (R[3], R[4], R[5]))
    c2 = sym_times(I, (R[6], R[7], R[8]))
    r0 = (R[0], R[1], R[2])
    r1 = (R[3], R[4], R[5])
    r2 = (R[6], R[7], R[8])
    return (dot(r0, c0), dot(r1, c1), dot(r2, c2), dot(r0, c1), dot(r0, c2), dot(r1, c2))


@njit(cache=True)
def solve_spd(M: Sym, b: Vec) -> Vec:
    """Solve M x = b for a symmetric positive-definite 3x3 M (Cholesky)."""
    l00 = M[0] ** 0.5
    l10 = M[3] / l00
    l20 = M[4] / l00
    l11 = (M[1] - l10 * l10) ** 0.5
    l21 = (M[5] - l20 * l10) / l11
    l22 = (M[2] - l20 * l20 - l21 * l21) ** 0.5
    y0 = b[0] / l00
    y1 = (b[1] - l10 * y0) / l11
    y2 = (b[2] - l20 * y0 - l21 * y1) / l22
    x2 = y2 / l22
    x1 = (y1 - l21 * x2) / l11
    x0 = (y0 - l10 * x1 - l20 * x2) / l00
    return (x0, x1, x2)
