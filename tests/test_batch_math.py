"""The batch kernel's vector math (`sims.batch.vector_math`): its accuracy in ulp against
NumPy's libm over a sweep of arguments, its special values, and that a loop over it
really is vector code."""

from __future__ import annotations

import re

import numpy as np
import pytest
from numba import njit

from sims.batch import vector_math as vm

MAX_ULP = 2.0  # what docs/batch.md and the module state


def _loop(function):
    @njit(fastmath=vm.MATH_FLAGS, error_model="numpy")
    def apply(x, out):
        for i in range(x.size):
            out[i] = function(x[i])

    return apply


_EXP, _LOG, _SIN, _COS = (_loop(f) for f in (vm.exp, vm.log, vm.sin, vm.cos))


def _ulp(values: np.ndarray, reference: np.ndarray) -> float:
    return float(np.max(np.abs(values - reference) / np.spacing(np.abs(reference))))


def _applied(loop, x: np.ndarray) -> np.ndarray:
    out = np.empty_like(x)
    loop(x, out)
    return out


RNG = np.random.default_rng(18)


@pytest.mark.parametrize(("loop", "reference", "arguments"), [
    (_EXP, np.exp, np.concatenate([RNG.uniform(-708, 709, 100_000), RNG.uniform(-1, 1, 50_000)])),
    (_LOG, np.log, np.concatenate([10.0 ** RNG.uniform(-323, 308, 100_000),
                                   RNG.uniform(0.5, 2.0, 50_000)])),
    (_SIN, np.sin, np.concatenate([RNG.uniform(-100, 100, 100_000), RNG.uniform(-1, 1, 50_000)])),
    (_COS, np.cos, np.concatenate([RNG.uniform(-100, 100, 100_000), RNG.uniform(-1, 1, 50_000)])),
], ids=["exp", "log", "sin", "cos"])  # fmt: skip
def test_within_two_ulp_of_libm(loop, reference, arguments):
    assert _ulp(_applied(loop, arguments), reference(arguments)) <= MAX_ULP


def test_sin_near_its_zeros_keeps_its_relative_accuracy():
    # Multiples of pi, where a one-part reduction by pi/2 loses every digit.
    x = np.pi * np.arange(1, 40) + RNG.uniform(-1e-6, 1e-6, 39)
    assert _ulp(_applied(_SIN, x), np.sin(x)) <= MAX_ULP


def test_special_values():
    exp_of = _applied(_EXP, np.array([0.0, -800.0, 800.0, np.nan, -np.inf, np.inf]))
    assert exp_of[0] == 1.0 and exp_of[1] == 0.0 and exp_of[2] == np.inf
    assert np.isnan(exp_of[3]) and exp_of[4] == 0.0 and exp_of[5] == np.inf
    log_of = _applied(_LOG, np.array([0.0, -1.0, np.inf, np.nan, 5e-324, 1.0]))
    assert log_of[0] == -np.inf and np.isnan(log_of[1]) and log_of[2] == np.inf
    assert np.isnan(log_of[3]) and log_of[4] == np.log(5e-324) and log_of[5] == 0.0


def test_fractional_powers_match_the_scalar_kernels():
    from sims.controllers.switching import sig

    for x, a in ((0.0, 0.2), (-8.0, 1.0 / 3.0), (1e-9, 0.4), (3.5, 5.0 / 3.0), (-2e-5, 0.9)):
        assert vm.sig(x, a) == pytest.approx(sig(x, a), rel=1e-14, abs=0.0)
    rate, reaching = vm.terminal_terms(-0.3, 5.0 / 3.0)
    assert rate == pytest.approx(-(0.3 ** (5.0 / 3.0)), rel=1e-14)
    assert reaching == pytest.approx(-(0.3 ** (1.0 / 3.0)), rel=1e-14)


def test_a_loop_of_fractional_powers_is_vector_code():
    @njit(fastmath=vm.MATH_FLAGS, error_model="numpy")
    def powers(x, exponent, out):
        for i in range(x.size):
            out[i] = vm.sig(x[i], exponent)

    out = np.empty(64)
    powers(np.linspace(-2.0, 2.0, 64), 0.2, out)
    assembly = powers.inspect_asm(powers.signatures[0])
    # Packed double arithmetic on ymm / zmm registers (the same loop on libm's sig has none).
    assert re.search(r"\bv(fmadd|fmsub|fnmadd|mul|add)[0-9a-z]*pd\s+%[yz]mm", assembly)
