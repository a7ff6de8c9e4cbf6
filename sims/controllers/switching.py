"""The switching functions every law uses (the paper's two cases) and the fractional power.

Case 1 switches with sign(s), Case 2 with the saturation sat(s / eps*) of Eq. (44).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

SIGN, SAT = 0, 1  # kernel codes: the position of each case in CASES


@dataclass(frozen=True)
class Case:
    """One switching function.

    Attributes:
        name: the config's value ("sign").
        code: the kernel's code (its position in CASES).
        number: the paper's case number.
        function: the function as the paper writes it ("sign(s)").
    """

    name: str
    code: int
    number: int
    function: str

    @property
    def short_title(self) -> str:
        """ "Case 1 (sign)", as claims and reports say it."""
        return f"Case {self.number} ({self.name})"

    @property
    def title(self) -> str:
        """ "Case 1, sign(s)", as a figure's panel says it."""
        return f"Case {self.number}, {self.function}"

    @property
    def file_stem(self) -> str:
        """ "case1-sign", as a downloaded file's name says it."""
        return f"case{self.number}-{self.name}"


CASES: tuple[Case, ...] = (
    Case("sign", SIGN, 1, "sign(s)"),
    Case("sat", SAT, 2, "sat(s/ε*)"),
)
CASE_NAMES: tuple[str, ...] = tuple(case.name for case in CASES)
BY_NAME: dict[str, Case] = {case.name: case for case in CASES}


def case(name: str) -> Case:
    """Look a case up by name; an unknown name raises ValueError listing the known ones."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(f"unknown case {name!r}; known: {', '.join(CASE_NAMES)}") from None


# exp(a log x) stays as written: the kernel has no fast-math, whose 'afn' lets LLVM make it pow.
@njit(cache=True)
def sig(x: float, exponent: float) -> float:
    """sig(x)^a = |x|^a sign(x), as exp(a log|x|): two libm calls of ~7 ns each against
    ~20 ns for `pow`; relative error about |a log|x|| units in the last place."""
    return np.sign(x) * np.exp(exponent * np.log(np.abs(x)))


@njit(cache=True)
def switch(s: float, case: int, eps: float) -> float:
    """sign(s) (Case 1) or sat(s / eps*) (Case 2, Eq. 44)."""
    if case == SIGN:
        return np.sign(s)
    return min(1.0, max(-1.0, s / eps))
