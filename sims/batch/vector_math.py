"""exp, log, sin and cos as branch-free polynomials that LLVM's loop vectoriser widens to
AVX-512 (zmm) or AVX2 (ymm) arithmetic, and the fractional powers built on them.

numba 0.62+ wheels have no SVML, and glibc's libmvec is not reached from numba's code
generation (docs/batch.md): a loop of `np.exp` stays a loop of scalar libm calls. These
functions are plain arithmetic, bit operations and selects, so a loop over a batch that
calls them vectorises as a whole.

Accuracy against np.exp / np.log / np.sin / np.cos, measured by tests/test_batch_math.py over
a sweep of arguments: at most 2 ulp for exp on [-708, 709], log on normal and subnormal
numbers, sin and cos on [-100, 100] rad (the kernel's angles are within 10 rad and its
rates far below 1e5). Below exp(-708) the result is flushed to zero (an absolute error
under 2.3e-308).

exp, log, sin and cos are numba intrinsics: their LLVM IR is written straight into the
caller, with no call and no numba-level inlining (which made a kernel of a few hundred
powers take minutes to compile). Each instruction carries its own flags, contraction (FMA)
and no reassociation, whatever the caller's fast-math: `reassoc` would fold the two-part
constants of the argument reductions into one and lose the low bits.
"""

from __future__ import annotations

import numpy as np
from llvmlite import ir
from numba import njit, types
from numba.extending import intrinsic

MATH_FLAGS = {"contract"}  # FMA in the polynomials; no reassociation (see above)

LOG2E = 1.4426950408889634
LN2_HI = 6.93147180369123816490e-01  # ln 2 split so that n * LN2_HI is exact
LN2_LO = 1.90821492927058770002e-10
EXP_HIGH = 709.782712893384  # exp overflows above
EXP_LOW = -708.3964185322641  # exp is subnormal below: flushed to zero
TWO_OVER_PI = 0.6366197723675814
PIO2_1 = 1.57079632673412561417e00  # pi / 2 as two 33-bit parts and a tail (fdlibm's)
PIO2_2 = 6.07710050630396597660e-11
PIO2_2T = 2.02226624879595063154e-21
SQRT2 = 1.4142135623730951
SMALLEST_NORMAL = 2.2250738585072014e-308
TWO_54 = 18014398509481984.0

# Polynomial coefficients, lowest degree first.
# e^r = 1 + r + r^2 g(r) on |r| <= ln2/2: g of degree 9, its Chebyshev interpolant (computed
# with mpmath at 50 digits, rounded to doubles), 1.6e-17 relative to e^r at worst.
_EXP = [1.0, 1.0, 0.5000000000000001, 0.16666666666666669, 0.041666666666624164,
        0.008333333333330065, 0.0013888888917196719, 0.00019841269863040545,
        2.4801521322368692e-05, 2.7557268480310024e-06, 2.7620075879983367e-07,
        2.5100375832561234e-08]  # fmt: skip
# (sin r - r) / r^3 and (cos r - 1 + r^2/2) / r^4 in z = r^2 on |r| <= pi/4: fdlibm's minimax
# S1..S6 and C1..C6 (k_sin.c, k_cos.c: within 2^-58 of sin and cos).
_SIN = [
    -1.66666666666666324348e-01,
    8.33333333332248946124e-03,
    -1.98412698298579493134e-04,
    2.75573137070700676789e-06,
    -2.50507602534068634195e-08,
    1.58969099521155010221e-10,
]
_COS = [
    4.16666666666666019037e-02,
    -1.38888888888741095749e-03,
    2.48015872894767294178e-05,
    -2.75573143513906633035e-07,
    2.08757232129817482790e-09,
    -1.13596475577881948265e-11,
]
# (atanh(s) / s - 1) / s^2 in z = s^2 on |s| <= 0.1716: fdlibm's minimax Lg1..Lg7 of e_log.c
# (its R(z) = 2 z q(z): within 2^-58.45), halved.
_LOG = [c / 2.0 for c in (6.666666666666735130e-01, 3.999999999940941908e-01,
                          2.857142874366239149e-01, 2.222219843214978396e-01,
                          1.818357216161805012e-01, 1.531383769920937332e-01,
                          1.479819860511658591e-01)]  # fmt: skip


_F64, _I64 = ir.DoubleType(), ir.IntType(64)
_CONTRACT = ("contract",)


def _c(value: float) -> ir.Constant:
    return ir.Constant(_F64, value)


class _Emit:
    """Scalar double arithmetic emitted as LLVM IR into the caller: FMA-contractable, no
    reassociation; LLVM widens it with the caller's loop."""

    def __init__(self, builder: ir.IRBuilder):
        self.b = builder

    def add(self, x, y):
        return self.b.fadd(x, y, flags=_CONTRACT)

    def sub(self, x, y):
        return self.b.fsub(x, y, flags=_CONTRACT)

    def mul(self, x, y):
        return self.b.fmul(x, y, flags=_CONTRACT)

    def floor(self, x):
        return self.b.call(self.b.module.declare_intrinsic("llvm.floor", [_F64]), [x])

    def less(self, x, y):
        return self.b.fcmp_ordered("<", x, y)

    def greater(self, x, y):
        return self.b.fcmp_ordered(">", x, y)

    def select(self, condition, x, y):
        return self.b.select(condition, x, y)

    def horner(self, z, coefficients):
        """c[0] + z (c[1] + z (c[2] + ...))."""
        p = _c(coefficients[-1])
        for coefficient in reversed(coefficients[:-1]):
            p = self.add(self.mul(p, z), _c(coefficient))
        return p


def _exp(e: _Emit, x):
    """e^x: x = n ln2 + r, |r| <= ln2/2, e^r by a polynomial, times 2^n."""
    clamped = e.select(e.less(x, _c(EXP_LOW)), _c(EXP_LOW), x)
    clamped = e.select(e.greater(clamped, _c(EXP_HIGH)), _c(EXP_HIGH), clamped)
    n = e.floor(e.add(e.mul(clamped, _c(LOG2E)), _c(0.5)))
    r = e.sub(e.sub(clamped, e.mul(n, _c(LN2_HI))), e.mul(n, _c(LN2_LO)))
    p = e.horner(r, _EXP)
    exponent = e.b.add(e.b.fptosi(n, _I64), ir.Constant(_I64, 1023))
    scaled = e.mul(p, e.b.bitcast(e.b.shl(exponent, ir.Constant(_I64, 52)), _F64))
    result = e.select(e.greater(x, _c(EXP_HIGH)), _c(np.inf), scaled)
    result = e.select(e.less(x, _c(EXP_LOW)), _c(0.0), result)
    return e.select(e.b.fcmp_unordered("uno", x, x), x, result)


def _log(e: _Emit, x):
    """ln x: x = m 2^k with m in [sqrt(1/2), sqrt(2)), ln m = 2 atanh(s), s = (m-1)/(m+1)."""
    b = e.b
    subnormal = e.less(x, _c(SMALLEST_NORMAL))
    scaled = e.select(subnormal, e.mul(x, _c(TWO_54)), x)
    bits = b.bitcast(scaled, _I64)
    k = b.sub(
        b.and_(b.lshr(bits, ir.Constant(_I64, 52)), ir.Constant(_I64, 0x7FF)),
        b.select(subnormal, ir.Constant(_I64, 1023 + 54), ir.Constant(_I64, 1023)),
    )
    m = b.bitcast(b.or_(b.and_(bits, ir.Constant(_I64, 0x000FFFFFFFFFFFFF)),
                        ir.Constant(_I64, 0x3FF0000000000000)), _F64)  # fmt: skip
    high = e.greater(m, _c(SQRT2))
    m = e.select(high, e.mul(m, _c(0.5)), m)
    k = b.select(high, b.add(k, ir.Constant(_I64, 1)), k)
    exponent = b.sitofp(k, _F64)
    f = e.sub(m, _c(1.0))
    s = b.fdiv(f, e.add(_c(2.0), f))
    z = e.mul(s, s)
    q = e.horner(z, _LOG)  # atanh(s) / s - 1 = z q(z)
    two_s = e.mul(_c(2.0), s)
    log_m = e.add(e.sub(f, e.sub(f, two_s)), e.mul(e.mul(two_s, z), q))
    result = e.add(e.mul(exponent, _c(LN2_HI)), e.add(e.mul(exponent, _c(LN2_LO)), log_m))
    result = e.select(b.fcmp_ordered("==", x, _c(np.inf)), _c(np.inf), result)
    result = e.select(b.fcmp_unordered("ult", x, _c(0.0)), _c(np.nan), result)  # x < 0, NaN
    return e.select(b.fcmp_ordered("==", x, _c(0.0)), _c(-np.inf), result)


def _sin_cos(e: _Emit, x):
    """sin and cos of the reduced r = x - n pi/2 (|r| <= pi/4), and n mod 4."""
    n = e.floor(e.add(e.mul(x, _c(TWO_OVER_PI)), _c(0.5)))
    r = e.sub(e.sub(e.sub(x, e.mul(n, _c(PIO2_1))), e.mul(n, _c(PIO2_2))), e.mul(n, _c(PIO2_2T)))
    z = e.mul(r, r)
    sin_r = e.add(r, e.mul(e.mul(r, z), e.horner(z, _SIN)))
    cos_r = e.add(e.sub(_c(1.0), e.mul(_c(0.5), z)), e.mul(e.mul(z, z), e.horner(z, _COS)))
    quadrant = e.b.and_(e.b.fptosi(n, _I64), ir.Constant(_I64, 3))
    return sin_r, cos_r, quadrant


def _by_quadrant(e: _Emit, quadrant, values):
    """values[quadrant] for quadrant 0..3, as selects."""
    chosen = values[3]
    for index in (2, 1, 0):
        chosen = e.select(e.b.icmp_signed("==", quadrant, ir.Constant(_I64, index)),
                          values[index], chosen)  # fmt: skip
    return chosen


def _sin(e: _Emit, x):
    s, c, quadrant = _sin_cos(e, x)
    return _by_quadrant(e, quadrant, (s, c, e.b.fneg(s), e.b.fneg(c)))


def _cos(e: _Emit, x):
    s, c, quadrant = _sin_cos(e, x)
    return _by_quadrant(e, quadrant, (c, e.b.fneg(s), e.b.fneg(c), s))


def _unary(emit):
    """An intrinsic float64 -> float64 whose body `emit` writes into the caller."""

    def typer(typingctx, x):
        def codegen(context, builder, signature, args):
            return emit(_Emit(builder), args[0])

        return types.float64(types.float64), codegen

    typer.__name__ = emit.__name__.lstrip("_")
    return intrinsic(typer)


exp = _unary(_exp)
exp.__doc__ = "e^x to 1 ulp; 0 below EXP_LOW, inf above EXP_HIGH."
log = _unary(_log)
log.__doc__ = "ln x to 2 ulp, subnormals included; -inf at 0, NaN below."
sin = _unary(_sin)
sin.__doc__ = "sin x to 2 ulp for |x| up to ~1e5 (two-part Cody-Waite reduction by pi/2)."
cos = _unary(_cos)
cos.__doc__ = "cos x to 2 ulp for |x| up to ~1e5."


@intrinsic
def wide_vectors(typingctx):
    """Let LLVM vectorise the calling function with the widest registers the CPU has.

    On CPUs with AVX-512 LLVM's tuning prefers 256-bit vectors (4 doubles, ymm); the
    function attribute `prefer-vector-width` overrides it for this function only, so its
    loops take 8 doubles a step (zmm). It emits no code; on a CPU without AVX-512 the
    widest vectors are 256 bits anyway. (llvmlite knows no string attributes, hence the
    set's own `add`.)"""

    def codegen(context, builder, signature, args):
        set.add(builder.function.attributes, '"prefer-vector-width"="512"')
        return context.get_dummy_value()

    return types.none(), codegen


@intrinsic
def select(typingctx, condition, if_true, if_false):
    """`if_true if condition else if_false` as one LLVM select: no branch in the caller's
    loop (a branch there keeps numba's reference counts of the loop's arrays in the loop,
    and a loop with calls does not vectorise)."""
    if not isinstance(condition, types.Boolean) or if_true != if_false:
        return None

    def codegen(context, builder, signature, args):
        return builder.select(args[0], args[1], args[2])

    return if_true(condition, if_true, if_false), codegen


@njit(cache=True, fastmath=MATH_FLAGS, error_model="numpy", inline="always")
def maximum(a: float, b: float) -> float:
    """max(a, b) as a select (the builtin's NaN branches stop the vectoriser)."""
    return select(a < b, b, a)


@njit(cache=True, fastmath=MATH_FLAGS, error_model="numpy", inline="always")
def minimum(a: float, b: float) -> float:
    """min(a, b) as a select."""
    return select(b < a, b, a)


@njit(cache=True, fastmath=MATH_FLAGS, error_model="numpy", inline="always")
def sign(x: float) -> float:
    """sign(x) as selects (1, -1, or 0 at 0 and for NaN)."""
    return select(x > 0.0, 1.0, select(x < 0.0, -1.0, 0.0))


@njit(cache=True, fastmath=MATH_FLAGS, error_model="numpy", inline="always")
def sig(x: float, exponent: float) -> float:
    """sig(x)^a = |x|^a sign(x) (0 at 0), as `sims.controllers.switching.sig`."""
    return sign(x) * exp(exponent * log(np.abs(x)))


@njit(cache=True, fastmath=MATH_FLAGS, error_model="numpy", inline="always")
def terminal_terms(ed: float, exponent: float) -> tuple[float, float]:
    """sig(e')^a and sig(e')^(2 - a), sharing log|e'|, as the NTSMC's."""
    sign_ed, log_magnitude = sign(ed), log(np.abs(ed))
    return (sign_ed * exp(exponent * log_magnitude),
            sign_ed * exp((2.0 - exponent) * log_magnitude))  # fmt: skip
