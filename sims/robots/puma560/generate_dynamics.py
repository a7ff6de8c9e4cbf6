"""Generate `sims/robots/puma560/dynamics.py`: closed-form M(q), C(q, qd) qd and G(q) of the 3-DOF
PUMA560, from the same packed body parameters `sims.robots.puma560.model` reads.

Run `python -m sims.robots.puma560.generate_dynamics` after changing the link twists alpha (the
only geometry baked into the output); the output is deterministic, and
`tests/test_fast_dynamics.py` checks that the committed module equals a fresh generation
and agrees with `sims.robots.puma560.model`.

How. Joint 1 is vertical and gravity acts along it, so M, C and G do not depend on q0:
the derivation turns the base so that q0 = 0. The mass matrix (from the bodies'
Jacobians, as in `sims.robots.puma560.model`) and the potential energy are then polynomials in the
cosines and sines of q1 and q2, with coefficients polynomial in the masses, centres,
inertias, armatures and DH lengths a, d. Each entry is rewritten as a Fourier series
sum_k A_k cos(k1 q1 + k2 q2) + B_k sin(k1 q1 + k2 q2). G is the gradient of the
potential energy and C(q, qd) qd comes from the Christoffel symbols of M, both again
Fourier series in the same harmonics. `coefficients` evaluates every A_k, B_k of one
packed model (once per run); `dynamics` needs two sine-cosine pairs, the harmonics by
angle addition, and one multiply-add per coefficient.
"""

from __future__ import annotations

import argparse
import functools
import math
import re
import textwrap
from collections import defaultdict
from pathlib import Path

import sympy as sp

from sims.robots.puma560 import parameters as p

OUTPUT = Path(__file__).with_name("dynamics.py")

# Packed-model columns the closed form reads: per body, and the DH lengths per joint.
BODY_COLUMNS = {
    "mass": "MASS",
    "com_x": "COM_X",
    "com_y": "COM_Y",
    "com_z": "COM_Z",
    "i_xx": "I_XX",
    "i_yy": "I_YY",
    "i_zz": "I_ZZ",
    "i_xy": "I_XY",
    "i_xz": "I_XZ",
    "i_yz": "I_YZ",
    "armature": "ARMATURE_COL",
}
JOINT_COLUMNS = {"a": "A", "d": "D"}

COS_Q = (None, sp.Symbol("c1", real=True), sp.Symbol("c2", real=True))
SIN_Q = (None, sp.Symbol("s1", real=True), sp.Symbol("s2", real=True))
GRAVITY = sp.Symbol("gravity", real=True)
PAIRS = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))  # Sym order: xx, yy, zz, xy, xz, yz


def _parameter(name: str, row: int) -> sp.Symbol:
    return sp.Symbol(f"{name}_{row}", real=True)


def _exact_unit(value: float) -> sp.Integer:
    """cos or sin of a PUMA link twist: exactly -1, 0 or 1."""
    nearest = round(value)
    if abs(value - nearest) > 1e-12:
        raise ValueError(f"link twist trigonometry must be -1, 0 or 1, got {value}")
    return sp.Integer(nearest)


def _dh(ct, st, joint: int, twist: float):
    ca, sa = _exact_unit(math.cos(twist)), _exact_unit(math.sin(twist))
    a, d = _parameter("a", joint), _parameter("d", joint)
    rotation = sp.Matrix([[ct, -st * ca, st * sa], [st, ct * ca, -ct * sa], [0, sa, ca]])
    return rotation, sp.Matrix([a * ct, a * st, d])


def _inertia(body: int) -> sp.Matrix:
    xx, yy, zz, xy, xz, yz = (_parameter(n, body) for n in ("i_xx", "i_yy", "i_zz", "i_xy",
                                                            "i_xz", "i_yz"))  # fmt: skip
    return sp.Matrix([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])


def energy_terms(twists) -> tuple[sp.Matrix, sp.Expr]:
    """M(q) (armature included) and the potential energy, at q0 = 0, as polynomials in
    c1, s1, c2, s2 and the body parameters."""
    rotation, origin = sp.eye(3), sp.zeros(3, 1)
    axes, origins, centres, inertias = [], [], [], []
    for joint in range(3):
        ct, st = (1, 0) if joint == 0 else (COS_Q[joint], SIN_Q[joint])
        axes.append(rotation[:, 2])
        origins.append(origin)
        local_rotation, local_offset = _dh(ct, st, joint, twists[joint])
        origin = origin + rotation * local_offset
        rotation = rotation * local_rotation
        com = sp.Matrix([_parameter(n, joint) for n in ("com_x", "com_y", "com_z")])
        centres.append(origin + rotation * com)
        inertias.append(rotation * _inertia(joint) * rotation.T)
    M = sp.diag(*[_parameter("armature", body) for body in range(3)])
    for body in range(3):
        Jv, Jw = sp.zeros(3, 3), sp.zeros(3, 3)
        for joint in range(body + 1):
            Jv[:, joint] = axes[joint].cross(centres[body] - origins[joint])
            Jw[:, joint] = axes[joint]
        M += _parameter("mass", body) * Jv.T * Jv + Jw.T * inertias[body] * Jw
    potential = GRAVITY * sum(_parameter("mass", b) * centres[b][2] for b in range(3))
    return M.applyfunc(sp.expand), sp.expand(potential)


@functools.cache
def _monomial_series(powers: tuple[int, int, int, int]) -> dict:
    """c1^a s1^b c2^c s2^d as {("c" or "s", k1, k2): rational}: the coefficients of
    cos(k1 q1 + k2 q2) and sin(k1 q1 + k2 q2), with (k1, k2) > (0, 0) or (0, 0)."""
    z1, z2 = sp.symbols("z1 z2")
    c1, s1, c2, s2 = powers
    shift = sum(powers)
    expression = sp.expand(
        ((z1 + 1 / z1) / 2) ** c1
        * ((z1 - 1 / z1) / (2 * sp.I)) ** s1
        * ((z2 + 1 / z2) / 2) ** c2
        * ((z2 - 1 / z2) / (2 * sp.I)) ** s2
        * (z1 * z2) ** shift
    )
    series = defaultdict(lambda: sp.Integer(0))
    for (e1, e2), value in sp.Poly(expression, z1, z2).terms():
        k1, k2 = e1 - shift, e2 - shift
        if k1 < 0 or (k1 == 0 and k2 < 0):
            continue  # the complex conjugate of (-k1, -k2)
        real, imaginary = sp.re(value), sp.im(value)
        if (k1, k2) == (0, 0):
            series[("c", 0, 0)] += real
        else:
            series[("c", k1, k2)] += 2 * real
            series[("s", k1, k2)] += -2 * imaginary
    return {key: value for key, value in series.items() if value != 0}


def fourier(expression: sp.Expr) -> dict:
    """A polynomial in c1, s1, c2, s2 as a Fourier series in q1, q2 (see `_monomial_series`)."""
    series = defaultdict(lambda: sp.Integer(0))
    symbols = (COS_Q[1], SIN_Q[1], COS_Q[2], SIN_Q[2])
    for powers, coefficient in sp.Poly(expression, *symbols).terms():
        for key, rational in _monomial_series(powers).items():
            series[key] += rational * coefficient
    return _clean(series)


def _clean(series: dict) -> dict:
    expanded = {key: sp.expand(value) for key, value in series.items()}
    return {key: value for key, value in sorted(expanded.items()) if value != 0}


def derivative(series: dict, joint: int) -> dict:
    """d/dq_joint of a Fourier series (zero for joint 0)."""
    out = defaultdict(lambda: sp.Integer(0))
    for (kind, k1, k2), value in series.items():
        factor = (0, k1, k2)[joint]
        if factor == 0:
            continue
        if kind == "c":
            out[("s", k1, k2)] += -factor * value
        else:
            out[("c", k1, k2)] += factor * value
    return _clean(out)


def _combine(*weighted) -> dict:
    out = defaultdict(lambda: sp.Integer(0))
    for weight, series in weighted:
        for key, value in series.items():
            out[key] += weight * value
    return _clean(out)


def closed_form(twists) -> tuple[list[dict], list[dict], list[dict]]:
    """Fourier series of the six entries of M (in `PAIRS` order), of the coefficient of
    qd_j qd_k in C(q, qd) qd (per joint i, one per pair (j, k) of `PAIRS`) and of G."""
    M, potential = energy_terms(twists)
    mass = {(i, j): fourier(M[i, j]) for i in range(3) for j in range(i, 3)}

    def m(i, j):
        return mass[(min(i, j), max(i, j))]

    quadratic = []
    for i in range(3):
        row = []
        for j, k in PAIRS:
            if j == k:  # Christoffel symbol Gamma_ijj
                terms = _combine((1, derivative(m(i, j), j)), (sp.Rational(-1, 2),
                                 derivative(m(j, j), i)))  # fmt: skip
            else:  # Gamma_ijk + Gamma_ikj
                terms = _combine((1, derivative(m(i, j), k)), (1, derivative(m(i, k), j)),
                                 (-1, derivative(m(j, k), i)))  # fmt: skip
            row.append(terms)
        quadratic.append(row)
    gravity = [derivative(fourier(potential), joint) for joint in range(3)]
    return [m(i, j) for i, j in PAIRS], quadratic, gravity


def _harmonic_name(kind: str, k1: int, k2: int) -> str:
    def part(n):
        return f"m{-n}" if n < 0 else str(n)

    return f"{'cos' if kind == 'c' else 'sin'}_{part(k1)}_{part(k2)}"


def _harmonic_plan(harmonics: set) -> list[str]:
    """Lines computing cos/sin of every harmonic (k1, k2) from those of q1 and q2 by angle
    addition, each from two harmonics already known."""
    known = {(1, 0), (0, 1)}
    lines = []
    wanted = sorted(harmonics - {(0, 0)} - known, key=lambda h: (abs(h[0]) + abs(h[1]), h))
    for target in wanted:
        for u in sorted(known, key=lambda h: (-abs(h[0]) - abs(h[1]), h)):
            plus, minus = (target[0] - u[0], target[1] - u[1]), (u[0] - target[0], u[1] - target[1])
            if plus in known:
                lines.append(_angle_sum(target, u, plus, 1))
                break
            if minus in known:
                lines.append(_angle_sum(target, u, minus, -1))
                break
        else:
            raise ValueError(f"no angle-addition route to harmonic {target}")
        known.add(target)
    return lines


def _angle_sum(target, u, v, sign: int) -> str:
    cu, su = _harmonic_name("c", *u), _harmonic_name("s", *u)
    cv, sv = _harmonic_name("c", *v), _harmonic_name("s", *v)
    ct, st = _harmonic_name("c", *target), _harmonic_name("s", *target)
    if sign > 0:  # target = u + v
        return f"{ct}, {st} = {cu} * {cv} - {su} * {sv}, {su} * {cv} + {cu} * {sv}"
    return f"{ct}, {st} = {cu} * {cv} + {su} * {sv}, {su} * {cv} - {cu} * {sv}"  # u - v


class _Coefficients:
    """Distinct coefficient expressions, each given one slot of the coefficient array."""

    def __init__(self):
        self.slots: dict[sp.Expr, int] = {}

    def slot(self, expression: sp.Expr) -> int:
        return self.slots.setdefault(expression, len(self.slots))

    def series_sum(self, series: dict) -> str:
        terms = []
        for key, value in series.items():
            slot = f"k[{self.slot(value)}]"
            terms.append(slot if key == ("c", 0, 0) else f"{slot} * {_harmonic_name(*key)}")
        return " + ".join(terms) if terms else "0.0"


def _wrap(target: str, expression: str, indent: str = "    ") -> list[str]:
    """`target = expression`, split before a top-level + or - into lines of <= 100."""
    line = f"{indent}{target} = {expression}"
    if len(line) <= 100:
        return [line]
    pieces = re.split(r" (?=[+-] )", expression)
    lines, current = [], pieces[0]
    for piece in pieces[1:]:
        if len(indent) + 4 + len(current) + 1 + len(piece) > 100:
            lines.append(current)
            current = piece
        else:
            current = f"{current} {piece}"
    lines.append(current)
    return [f"{indent}{target} = (", *[f"{indent}    {part}" for part in lines], f"{indent})"]


def render(twists) -> str:
    """The source of `sims/robots/puma560/dynamics.py`."""
    mass, quadratic, gravity = closed_form(twists)
    coefficients = _Coefficients()
    harmonics = set()
    for series in [*mass, *gravity, *[s for row in quadratic for s in row]]:
        harmonics |= {(k1, k2) for _, k1, k2 in series}
    stage = [f"    {line}" for line in _harmonic_plan(harmonics)]
    for name, series in zip(("m_xx", "m_yy", "m_zz", "m_xy", "m_xz", "m_yz"), mass):
        stage += _wrap(name, coefficients.series_sum(series))
    for i in range(3):
        parts = []
        for pair, series in zip(PAIRS, quadratic[i]):
            if series:
                name = f"christoffel_{i}_{pair[0]}{pair[1]}"
                stage += _wrap(name, coefficients.series_sum(series))
                parts.append(f"{name} * qd[{pair[0]}] * qd[{pair[1]}]")
        if gravity[i]:
            stage += _wrap(f"gravity_{i}", coefficients.series_sum(gravity[i]))
            parts.append(f"gravity_{i}")
        stage += _wrap(f"bias_{i}", " + ".join(parts) if parts else "0.0")
    expressions = list(coefficients.slots)
    intermediates, reduced = sp.cse(expressions, symbols=sp.numbered_symbols("t"), order="none")
    used = {str(s) for e in expressions for s in e.free_symbols}
    setup = []
    for name, column in {**JOINT_COLUMNS, **BODY_COLUMNS}.items():
        for row in range(3):
            if f"{name}_{row}" in used:
                setup.append(f"    {name}_{row} = model[{row}, p.{column}]")
    for symbol, value in intermediates:
        setup += _wrap(str(symbol), sp.pycode(value, fully_qualified_modules=False))
    for slot, value in enumerate(reduced):
        setup += _wrap(f"k_{slot}", sp.pycode(value, fully_qualified_modules=False))
    names = [f"k_{slot}," for slot in range(len(reduced))]
    setup += ["    return (", *textwrap.wrap(" ".join(names), 92, initial_indent=" " * 8,
                                           subsequent_indent=" " * 8), "    )"]  # fmt: skip
    twist_text = ", ".join(repr(float(t)) for t in twists)
    return TEMPLATE.format(
        twists=twist_text,
        n_coefficients=len(expressions),
        setup="\n".join(setup),
        stage="\n".join(stage),
    )


TEMPLATE = '''# Generated by `python -m sims.robots.puma560.generate_dynamics`: do not edit.
"""Closed-form dynamics of the 3-DOF PUMA560: M(q), C(q, qd) qd + G(q) in one call.

The same dynamics as `sims.robots.puma560.model` (which stays the reference), at a
fraction of the cost: `coefficients` turns a packed model
(`sims.robots.puma560.parameters.packed_model`) and the gravity into the Fourier
coefficients of every entry once per run, `dynamics` evaluates them at
one state. Only the link twists are baked in (`TWISTS`); masses, centres, inertias,
armatures and the DH lengths a, d are read from the packed model.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sims.plumbing.vector3 import Sym, Vec
from sims.robots.puma560 import parameters as p

# Link twists alpha of joints 1-3 (rad) the closed form assumes.
TWISTS = ({twists})
N_COEFFICIENTS = {n_coefficients}


# Strict arithmetic: with fast-math, the copy LLVM inlines into a caller and the one
# numba's cache links at load time would round differently, and a run from the cache
# would differ from a freshly compiled one.
@njit(cache=True)
def coefficients(model: np.ndarray, gravity: float) -> tuple[float, ...]:
    """The N_COEFFICIENTS coefficients of a packed model, for `dynamics` (a tuple, so the
    kernels pass them in registers and without reference counting)."""
{setup}


@njit(cache=True, inline="always")
def dynamics(q: Vec, qd: Vec, k: tuple[float, ...]) -> tuple[Sym, Vec]:
    """Mass matrix (Sym, armature included) and bias torque C(q, qd) qd + G(q) (Vec) at
    one state, from the coefficients of one packed model."""
    cos_1_0, sin_1_0 = np.cos(q[1]), np.sin(q[1])
    cos_0_1, sin_0_1 = np.cos(q[2]), np.sin(q[2])
{stage}
    return (m_xx, m_yy, m_zz, m_xy, m_xz, m_yz), (bias_0, bias_1, bias_2)
'''


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=OUTPUT, help="where to write the module")
    args = parser.parse_args()
    args.out.write_text(render(tuple(float(t) for t in p.DH[:3, 2])))


if __name__ == "__main__":
    main()
